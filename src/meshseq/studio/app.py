"""The viser front end of ``meshseq studio``.

Every GUI and scene callback here only posts a job to one worker
(:class:`~meshseq.studio.throttle.LatestOnly`); the worker runs the job on the
:class:`~meshseq.studio.session.EditSession` and then refreshes the scene.
Gizmo drags and frame scrubs are keyed jobs, so a burst of events costs one
solve for the latest pose; a release, a propagate or a button press is a
barrier job that always runs.  Jobs run in the order they were posted, and
callbacks read no session state: "the current frame" and "the selected
handle" of a button press are resolved when its job runs, after the scrubs and
selections posted before it.  Mesh updates send new vertex positions only
(the existing mesh handle's ``vertices``), never a new mesh.
"""

from __future__ import annotations

import contextlib
import io
import logging
import threading
import time
from pathlib import Path

import numpy as np

from ..core.errors import MeshseqError, UsageError
from ..core.sequence import MeshSequence
from ..rotations.quaternion import matrix_to_quat_wxyz, quat_wxyz_to_matrix
from .guard import Guard, guarded, is_loopback, new_token
from .safety import md_escape, resolve_in
from .session import EditSession

__all__ = ["Stopped", "Studio"]

log = logging.getLogger(__name__)

EDITED_COLOR = (160, 190, 220)
ORIGINAL_COLOR = (200, 200, 200)
GROUND_COLOR = (225, 225, 215)
FOOTPRINT_COLOR = (40, 40, 40)
FOOTPRINT_SELECTED = (255, 200, 0)
PATH_COLOR = (0, 200, 220)


class Stopped(UsageError):
    """A long job given up because the studio is stopping (Ctrl-C)."""


class Studio:
    """A browser editor for one sequence, served by viser.

    Parameters
    ----------
    seq : MeshSequence or EditSession
    spec : path-like, dict or str, optional
        Edit spec to start from.
    host : str
        Interface to bind; ``127.0.0.1`` (this machine only) by default.
    port : int
        TCP port; 0 picks a free one.
    workdir : path-like, optional
        The work folder: paths typed in the panel (spec, export) are resolved inside it and may
        not lead out (default: the current directory).
    token : str, None or False
        The access token the page and its websocket must present (``?token=`` in :attr:`url`);
        ``None`` makes an unguessable one, ``False`` switches it off (loopback hosts only).
        Host and Origin are checked in every case (:mod:`meshseq.studio.guard`).

    Examples
    --------
    >>> from meshseq.studio import Studio                      # doctest: +SKIP
    >>> st = Studio(seq, port=0).start(); print(st.url)        # doctest: +SKIP
    >>> st.stop()                                              # doctest: +SKIP
    """

    def __init__(self, seq, spec=None, host: str = "127.0.0.1", port: int = 8080, workdir=None,
                 input_name: str | None = None, token: str | None | bool = None):
        self.session = seq if isinstance(seq, EditSession) else EditSession(seq, spec=spec)
        if isinstance(seq, EditSession) and spec is not None:
            self.session.load_spec(spec)
        self.session.background = True  # the solver is built off the worker: the panel never freezes
        self.session.on_solver_ready = lambda b: self.post("solver_ready", seconds=b.seconds)
        if not isinstance(port, int) or isinstance(port, bool) or not 0 <= port <= 65535:
            raise UsageError(f"--port: expected 0..65535, got {port!r}")
        if token is False:
            if not is_loopback(host):
                raise UsageError(f"--host {host}: serving beyond this machine requires the access token")
            token = None
        elif token is None or token is True:
            token = new_token()
        elif not isinstance(token, str) or len(token) < 16 or not token.isascii() or not token.isprintable() \
                or any(c in token for c in " ;&#%?/"):
            raise UsageError("token: expected at least 16 URL-safe characters")
        self.token: str | None = token
        self.host = host
        self.port = port
        self.workdir = (Path(workdir) if workdir is not None else Path.cwd()).resolve()
        if not self.workdir.is_dir():
            raise UsageError(f"--workdir: {self.workdir} is not a folder")
        self.input_name = input_name or (self.session.seq.name or "sequence")
        self.server = None
        self._worker = None
        self._play_thread = None
        self._stop = threading.Event()
        self._build_shown = False
        self._running = None  # the job the worker is running
        self.stop_report: list[str] = []
        self._marks_shown: tuple = ()
        self.errors: list[str] = []
        self._scene_ready = False

    # -- lifecycle -----------------------------------------------------------
    @property
    def url(self) -> str:
        host = self.host if self.host not in ("0.0.0.0", "::", "") else "127.0.0.1"
        if ":" in host:
            host = f"[{host}]"
        base = f"http://{host}:{self.port}/"
        return base + (f"?token={self.token}" if self.token else "")

    def start(self) -> Studio:
        """Start serving (returns at once; the server runs on background threads)."""
        import viser

        from .throttle import LatestOnly

        if self.port == 0:
            self.port = _free_port(self.host)
        self.guard = Guard(self.token, self.host)
        try:
            # viser prints its own banner with a URL that lacks the token: not shown (the CLI prints ours)
            with guarded(self.guard), contextlib.redirect_stdout(io.StringIO()):
                self.server = viser.ViserServer(host=self.host, port=self.port, label="meshseq studio", verbose=False)
        except OSError as e:
            raise UsageError(f"--port: cannot serve on {self.host}:{self.port} ({e.strerror or e})") from None
        self.port = self.server.get_port()
        self._worker = LatestOnly(self._run_job, on_error=self._report_error)
        self._build_scene()
        self._build_gui()
        self._scene_ready = True
        self._refresh(full=True)
        self.session.prepare()  # the solver (or, without handles, the sequence's share of it) in the background
        self._stop.clear()
        self._play_thread = threading.Thread(target=self._play_loop, name="meshseq-studio-play", daemon=True)
        self._play_thread.start()
        return self

    def stop(self, drain_timeout: float = 10.0) -> list[str]:
        """Stop: finish the jobs already posted, within ``drain_timeout`` seconds, then stop the
        worker and the server.  Returns what was not done (also in :attr:`stop_report`).

        A running propagate gives up at its next step (:class:`Stopped`).  Save spec jobs still
        queued behind a job that does not end in a second are run here (they only read the edit),
        so a Save clicked just before Ctrl-C is written.  A KeyboardInterrupt while waiting (a
        second Ctrl-C) stops waiting; the write in progress, if any, has its temporary removed.
        """
        self._stop.set()
        if self._play_thread is not None:
            self._play_thread.join(2.0)
            self._play_thread = None
        report: list[str] = []
        if self._worker is not None:
            t_end = time.monotonic() + drain_timeout
            try:
                if not self._worker.wait_idle(min(1.0, drain_timeout)):
                    for job in self._worker.take(lambda j: j[0] == "save_spec"):
                        try:
                            self._run_edit(job)
                        except Exception as e:  # noqa: BLE001 -- reported below, the stop goes on
                            report.append(f"not saved: {job[1].get('path')!r} ({e})")
                self._worker.wait_idle(max(t_end - time.monotonic(), 0.0))
            except KeyboardInterrupt:
                report.append("stopped waiting (a second Ctrl-C)")
            left = self._worker.take()
            running = self._running
            self._worker.close(timeout=0.5)
            if running is not None:
                report.append(f"not finished: {_describe(running)}")
                self._remove_temporaries(running)
            report += [f"not done: {_describe(j)}" for j in left if j[0] not in ("show", "status", "frame")]
            self._worker = None
        self.stop_report = report
        if self.session._builder is not None:
            self.session._builder.close(timeout=0.5)
        if self.server is not None:
            with contextlib.redirect_stdout(io.StringIO()):  # viser's "Server stopped"
                self.server.stop()
            self.server = None
        return report

    def _remove_temporaries(self, job) -> None:
        """The temporary of a write cut short (``atomic_path`` names it ``.<stem>.*.tmp*`` beside it)."""
        if job[0] not in ("save_spec", "export"):
            return
        try:
            target = self._path(job[1]["path"])
        except Exception:  # noqa: BLE001 -- an invalid path wrote nothing
            return
        for tmp in target.parent.glob(f".{target.stem}.*.tmp*"):
            with contextlib.suppress(OSError):
                if tmp.is_dir():
                    import shutil

                    shutil.rmtree(tmp, ignore_errors=True)
                else:
                    tmp.unlink()

    def serve_forever(self) -> None:
        """Block until Ctrl-C, then stop cleanly."""
        try:
            while not self._stop.is_set():
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
        finally:
            self.stop()

    def __enter__(self) -> Studio:  # noqa: PYI034 -- start() returns self
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def wait_idle(self, timeout: float = 60.0) -> bool:
        """Wait until every posted job has run and no solver is being built (for tests and scripts)."""
        t_end = time.monotonic() + timeout
        while True:
            left = max(t_end - time.monotonic(), 0.0)
            if self._worker is None:
                return True
            if not self._worker.wait_idle(left):
                return False
            builder = self.session._builder
            if builder is not None and not builder.idle():
                if not builder.wait_idle(max(t_end - time.monotonic(), 0.0)):
                    return False
                continue  # its "solver ready" job is posted now
            if self._worker.idle():
                return True

    # -- jobs ----------------------------------------------------------------
    def post(self, action: str, key=None, **kw) -> None:
        """Post a job ``action`` for the worker; keyed jobs coalesce (latest wins)."""
        if self._worker is not None:
            self._worker.submit((action, kw), key=key)

    def _report_error(self, e: BaseException) -> None:
        if isinstance(e, MeshseqError):
            msg = f"error: {e}"
        else:
            log.exception("studio job failed", exc_info=e)
            msg = f"internal error: {type(e).__name__}: {e}"
        self.errors.append(msg)
        self.session.state.status = msg
        try:
            self._refresh()
        except Exception:  # the scene may be gone while stopping; nothing more to show
            log.debug("refresh after error failed", exc_info=True)

    #: jobs that change the edit: each is one undo step, and a failed one changes nothing
    EDIT_ACTIONS = {
        "create_handle": "create handle", "delete_handle": "delete handle", "rename_handle": "rename handle",
        "color": "colour", "drag": "move handle", "remove_keyframe": "remove keyframe", "influence": "influence",
        "detect": "detect footprints", "move_footprint": "move footprint", "apply_path": "apply path",
        "clear_path": "clear path", "load_spec": "load spec", "pick": "create handle",
    }

    def _run_job(self, job) -> None:
        self._running = job
        try:
            self._run_edit(job)
        finally:
            self._running = None

    def _run_edit(self, job) -> None:
        action, kw = job
        s = self.session
        label = self.EDIT_ACTIONS.get(action)
        if action == "pick" and kw.get("mode", "create handle") != "create handle":
            label = None
        if label is None:
            self._do(action, kw)
            return
        # one undo step per action; a gizmo drag (many pose jobs, then its release) is one step
        dragging = action == "drag" and not kw.get("final", False)
        if action == "drag" and self._drag_checkpoint:
            new_step = False
        else:
            s.checkpoint(label)
            new_step = True
        self._drag_checkpoint = dragging
        before = s.snapshot(full=True) if new_step else None
        try:
            self._do(action, kw)
        except BaseException:
            if new_step:  # the failed action changes nothing and leaves no undo step
                s.drop_checkpoint()
                s.restore(before)
                self._drag_checkpoint = False
            raise

    def _do(self, action: str, kw: dict) -> None:
        from .safety import parse_number, parse_vector

        s = self.session
        st = s.state
        T = s.seq.n_frames
        full = False
        text_only = False
        if action == "show":
            pass
        elif action == "status":
            text_only = True
        elif action == "solver_ready":
            done = s.solve_unsolved()
            if st.frame in st.keyframes and st.frame not in s.previews and s.solver_ready:
                s.drag_preview(st.frame)
            secs = kw.get("seconds")
            st.status = ("solver ready" + (f" in {secs:.1f} s" if secs is not None else "")
                         + (f"; solved keyframe(s) {', '.join(map(str, done))}" if done else ""))
        elif action == "frame":
            st.set_frame(kw["frame"])
            self._show_keyframe()
        elif action == "step":
            st.set_frame(int(np.clip(st.frame + int(kw["delta"]), 0, T - 1)))
            self._show_keyframe()
        elif action == "step_keyframe":
            ks = st.keyframe_frames()
            nxt = [k for k in ks if k > st.frame] if kw["delta"] > 0 else [k for k in ks if k < st.frame]
            if not nxt:
                st.status = "no keyframe " + ("after" if kw["delta"] > 0 else "before") + f" frame {st.frame}"
            else:
                st.set_frame(nxt[0] if kw["delta"] > 0 else nxt[-1])
                self._show_keyframe()
        elif action == "goto_keyframe":
            lab = str(kw.get("label") or "")
            if lab.split(" ")[0].isdigit():
                st.set_frame(int(lab.split(" ")[0]))
                self._show_keyframe()
        elif action == "create_handle":
            v = parse_number(kw["vertex"], "vertex id", 0, s.seq.n_vertices - 1, integer=True)
            s.create_handle(v, name=kw.get("name") or None)
            full = True
        elif action == "delete_handle":
            s.delete_handle(self._handle_name(kw.get("name"), "delete handle"))
            full = True
        elif action == "rename_handle":
            s.rename_handle(self._handle_name(kw.get("old"), "rename handle"), kw["new"])
            full = True
        elif action == "select":
            st.select(kw["name"])
            if kw["name"] is None:
                st.status = "no handle selected"
        elif action == "color":
            name = kw.get("name") or st.selected
            if name is not None:  # a colour picked with no handle selected changes nothing
                st.set_color(name, kw["color"])
                full = True
        elif action == "region":
            st.set_region(mode=kw.get("mode"),
                          radius=None if kw.get("radius") is None else parse_number(kw["radius"], "radius", 1e-12),
                          rings=None if kw.get("rings") is None else parse_number(kw["rings"], "rings", 0, 1000,
                                                                                  integer=True))
        elif action == "drag":
            frame = st.frame if kw.get("frame") is None else kw["frame"]
            t, R = kw["translate"], kw.get("rotation")
            if isinstance(t, str):  # typed in the panel
                t = np.asarray(parse_vector(t, "offset", bound=1e3 * s.seq.diagonal))
            if isinstance(R, str):
                from scipy.spatial.transform import Rotation

                R = Rotation.from_euler("xyz", parse_vector(R, "rotate (degrees)", bound=1e6), degrees=True).as_matrix()
            s.drag(self._handle_name(kw.get("name"), "apply offset"), frame, t, R,
                   final=kw.get("final", False), wait=False)
        elif action == "remove_keyframe":
            s.remove_keyframe(st.frame if kw.get("frame") is None else kw["frame"])
        elif action == "influence":
            frame = st.frame if kw.get("frame") is None else kw["frame"]
            text = str(kw.get("text") or "").strip()
            iv = None if not text else parse_vector(text, "influence (first last)", n=2)
            st.set_influence(frame, None if iv is None else (int(iv[0]), int(iv[1])))
            st.status = f"keyframe {frame}: " + (f"acts on frames {int(iv[0])}–{int(iv[1])}" if iv else "no influence limit")
        elif action == "undo":
            s.undo()
            self._drag_checkpoint = False
            self._show_keyframe()
            full = True
        elif action == "redo":
            s.redo()
            self._drag_checkpoint = False
            self._show_keyframe()
            full = True
        elif action == "propagate":
            self._propagate()
        elif action == "detect":
            s.detect_footprints()
            full = True
        elif action == "move_footprint":
            t = kw["translate"]
            if isinstance(t, str):
                t = np.asarray(parse_vector(t, "footprint offset", bound=1e3 * s.seq.diagonal))
            s.move_footprint(kw["handle"], kw["index"], t)
        elif action == "pick":
            v = s.pick(kw["origin"], kw["direction"], which=kw.get("which", "edited"))
            if v is None:
                st.status = "the click missed the mesh"
            elif kw.get("mode", "create handle") == "create handle":
                s.create_handle(v, name=kw.get("name") or None)
                full = True
            else:
                owner = next((h.name for h in st.handles.values() if v in h.ids), None)
                st.select(owner)
                st.status = f"vertex {v}" + (f" (handle {owner!r})" if owner else " (in no handle; nothing selected)")
        elif action == "ground_click":
            from .regions import ray_plane

            p = ray_plane(kw["origin"], kw["direction"], *self._ground)
            if p is None:
                st.status = "the click missed the ground"
            else:
                st.add_path_point(p)
                st.status = f"path: {len(st.path_points)} point(s) sketched"
        elif action == "apply_path":
            s.set_path(st.path_points)
        elif action == "clear_path":
            s.clear_path()
        elif action == "save_spec":
            p = self._writable(kw, "spec file", "Save spec")
            s.save_spec(p, force=True)
            st.status = f"saved spec {self._shown(p)}"
            self._replaced(kw)
        elif action == "load_spec":
            p = self._path(kw["path"], "spec file")
            if not p.is_file():
                raise UsageError(f"spec file: {self._shown(p)} does not exist in the work folder")
            s.load_spec(p)
            st = s.state
            st.status = f"loaded spec {self._shown(p)}: {len(st.handles)} handle(s), {len(st.keyframes)} keyframe(s)"
            full = True
        elif action == "export":
            p = self._writable(kw, "export file", "Export")
            s.export(p, force=True)
            st.status = f"exported {self._shown(p)}"
            self._replaced(kw)
        elif action == "play":
            on = not st.playing if kw.get("on") is None else bool(kw["on"])
            st.play(on)
            if on and kw.get("view"):
                st.set_view(kw["view"])
        elif action == "view":
            st.set_view(kw["view"])
        elif action == "fps":
            st.set_fps(parse_number(kw["fps"], "FPS", 0.5, 240))
        elif action == "frame_selection":
            self._point_camera(kw.get("client"))
        else:
            raise UsageError(f"studio: unknown action {action!r}")
        if text_only:
            self._refresh_text()
        else:
            self._refresh(full=full)

    def _show_keyframe(self) -> None:
        """At a keyframe without a solve on screen (after undo, or moved while the solver was
        building), solve it when the solver is ready, so the frame shows the edit."""
        s = self.session
        k = s.state.frame
        if k in s.state.keyframes and k not in s.previews and s.solver_ready and (s.edited is None or s.state.result_stale):
            s.drag_preview(k)

    def _point_camera(self, client) -> None:
        """Aim one tab's camera at the selected handle, keeping its viewing direction."""
        s = self.session
        st = s.state
        if client is None:
            return
        if st.selected is None:
            st.status = "frame the selection: no handle selected"
            return
        ids = st.handles[st.selected].ids
        V = s.display_vertices(st.frame, "original" if st.view == "original" else "edited")[ids]
        c = V.mean(axis=0)
        radius = max(float(np.linalg.norm(V - c, axis=1).max()), 0.05 * s.seq.diagonal)
        cam = client.camera
        d = np.asarray(cam.position, float) - np.asarray(cam.look_at, float)
        d = d / (np.linalg.norm(d) or 1.0)
        dist = radius / np.tan(max(float(cam.fov), 0.2) / 2) * 1.6
        with client.atomic():  # position first: viser's look_at setter turns the camera, keeping its position
            cam.position = tuple(c + dist * d)
            cam.look_at = tuple(c)
        st.status = f"framed handle {st.selected!r}"

    def _shown(self, p: Path) -> str:
        """A path as the user typed it: relative to the work folder."""
        return p.relative_to(self.workdir).as_posix()

    def _writable(self, kw, what: str, button: str) -> Path:
        """The target of a Save / Export: inside the work folder, and not an existing file
        unless "Replace existing" is ticked."""
        p = self._path(kw["path"], what)
        if p.is_dir():
            raise UsageError(f"{what}: {self._shown(p)} is a folder; type a file name")
        if p.exists() and not kw.get("force"):
            raise UsageError(f"{what}: {self._shown(p)} exists; tick \u201cReplace existing\u201d and click "
                             f"{button} again to replace it")
        return p

    def _replaced(self, kw) -> None:
        """An overwrite is confirmed once: "Replace existing" is unticked after a write that used it."""
        if kw.get("force") and self.server is not None:
            self.g_force.value = False

    def _handle_name(self, name: str | None, what: str) -> str:
        """``name``, or the handle selected when the job runs."""
        name = name or self.session.state.selected
        if name is None:
            raise UsageError(f"{what}: no handle selected (create or select a handle first)")
        return name

    def _path(self, p, what: str = "path") -> Path:
        """A path typed in the panel, inside the work folder (see :func:`.safety.resolve_in`)."""
        return resolve_in(self.workdir, p, what)

    def _propagate(self) -> None:
        s = self.session
        st = s.state
        self.g_progress.value = 0.0
        self.g_progress.animated = True
        done = {"n": 0, "total": s.seq.n_frames}

        def check_stop():
            if self._stop.is_set():
                raise Stopped("propagate: stopped, the studio is shutting down")

        def show(text: str, value: float) -> None:
            st.status = text
            self.g_progress.value = float(np.clip(value, 0, 100))
            self._refresh_text()

        phase = {"keyframes": True}

        def tick_keyframes():
            # the keyframes are solved inside the library's propagate, which reports only frames:
            # meanwhile the status counts the seconds and the bar creeps towards its first third
            t0 = time.perf_counter()
            n = len(st.keyframes)
            while phase["keyframes"] and not self._stop.wait(0.25):
                dt = time.perf_counter() - t0
                if phase["keyframes"]:
                    show(f"propagate: solving {n} keyframe(s) ({dt:.1f} s)", 33.0 * (1 - np.exp(-dt / 5.0)))

        def progress(n_now: int = 1, total: int | None = None):
            # the library's progress protocol: progress(n_done_now, total=None); the last two thirds
            phase["keyframes"] = False
            check_stop()
            if total is not None:
                done["total"] = max(int(total), 1)
            done["n"] += int(n_now)
            show(f"propagate: {done['n']} of {done['total']} frames", 33.0 + 67.0 * done["n"] / done["total"])

        try:
            while st.handles and not s.solver_ready and s.build_status() is not None:
                check_stop()
                show(f"propagate: waiting — {s.build_status()}", 0.0)
                self._stop.wait(0.25)
            show("propagate: starting", 0.0)
            ticker = threading.Thread(target=tick_keyframes, name="meshseq-studio-progress", daemon=True)
            ticker.start()
            s.propagate(progress=progress)
        finally:
            phase["keyframes"] = False
            if "ticker" in locals():
                ticker.join(1.0)
            self.g_progress.animated = False
        self.g_progress.value = 100.0
        st.set_view("edited")
        st.play(True)

    # -- playback --------------------------------------------------------------
    def _play_loop(self) -> None:
        last = time.perf_counter()
        last_status = 0.0
        while not self._stop.wait(1 / 60):
            now = time.perf_counter()
            dt, last = now - last, now
            if self.session.state.tick(dt):
                self.post("show", key="show")
            if now - last_status > 0.25:  # a background build's progress, four times a second
                last_status = now
                b = self.session.build_status()
                if b is not None or self._build_shown:
                    self._build_shown = b is not None
                    self.post("status", key="status")

    # -- scene ---------------------------------------------------------------
    def _build_scene(self) -> None:
        srv = self.server
        s = self.session
        seq = s.seq
        srv.scene.configure_default_lights(cast_shadow=False)  # shadows off: cheaper software rendering
        # no image-based lighting: with software WebGL (no GPU, a loaded machine) the environment
        # map made each frame 4x slower in Chromium (13 vs 54 frames/s idle on the horse)
        srv.scene.configure_environment_map(None)
        up = s.up_vector
        srv.scene.set_up_direction(tuple(up))
        lo, hi = seq.bbox
        centre = (lo + hi) / 2
        diag = seq.diagonal
        self._point_size = 0.012 * diag
        srv.initial_camera.look_at = tuple(centre)
        # look from the side (perpendicular to the longest ground extent) and a little above
        ext = hi - lo
        ext_ground = ext * (1 - np.abs(up))
        side = np.cross(up, np.eye(3)[int(np.argmax(ext_ground))])
        srv.initial_camera.position = tuple(centre + 1.0 * diag * side + 0.3 * diag * up)
        srv.initial_camera.up = tuple(up)
        V0 = s.display_vertices()
        F = seq.faces
        self.m_edited = srv.scene.add_mesh_simple(
            "/edited", V0, F, color=EDITED_COLOR, side="double", cast_shadow=False, receive_shadow=False)
        self.m_original = srv.scene.add_mesh_simple(
            "/original", seq.vertices[0], F, color=ORIGINAL_COLOR, opacity=0.35, side="double",
            cast_shadow=False, receive_shadow=False, visible=False)
        self.m_edited.on_click(_in_order(self._on_mesh_click))
        self.m_original.on_click(_in_order(self._on_mesh_click))
        # ground: a clickable quad at the lowest point, for sketching paths
        g = s.ground_height()
        a, b = [np.eye(3)[i] for i in range(3) if abs(up[i]) < 0.5]
        half = 0.9 * diag
        c0 = centre - (centre @ up) * up + g * up
        quad = np.array([c0 - half * a - half * b, c0 + half * a - half * b, c0 + half * a + half * b,
                         c0 - half * a + half * b])
        self.m_ground = srv.scene.add_mesh_simple(
            "/ground", quad, np.array([[0, 1, 2], [0, 2, 3]]), color=GROUND_COLOR, opacity=0.5, side="double",
            cast_shadow=False, receive_shadow=False)
        self.m_ground.on_click(_in_order(self._on_ground_click))
        self._ground = (c0, up)
        self.h_points = None
        self.gizmo = srv.scene.add_transform_controls(
            "/gizmo", scale=0.12 * diag, depth_test=False, visible=False, disable_sliders=False)
        self.gizmo.on_update(_in_order(self._on_gizmo))
        self._gizmo_for: tuple[str, int] | None = None
        self._drag_checkpoint = False  # the gizmo drag in progress has its undo step
        self._drag_client: int | None = None  # the tab whose drag owns the gizmo
        self._drag: tuple[str, int] | None = None  # (handle, frame) of the gizmo drag in progress
        self._drag_pose: tuple[np.ndarray, np.ndarray] | None = None  # its last client pose (position, wxyz)
        self.fp_points = None
        self.fp_gizmo = srv.scene.add_transform_controls(
            "/footprint_gizmo", scale=0.08 * diag, depth_test=False, visible=False, disable_rotations=True)
        self.fp_gizmo.on_update(_in_order(self._on_footprint_gizmo))
        self._fp_drag: tuple[str, int] | None = None  # (handle, index) of the footprint drag in progress
        self._fp_drag_position: np.ndarray | None = None  # its last client position
        self.path_line = None

    # -- GUI -----------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        s = self.session
        st = s.state
        T = s.seq.n_frames
        gui.set_panel_label("meshseq studio")
        gui.configure_theme(show_share_button=False)  # no public tunnel to an editor that writes files
        # Status and timeline live in a panel of their own (docked at the bottom), so they stay
        # in view whatever the main panel is scrolled to.
        self.timeline_panel = gui.add_panel()
        with self.timeline_panel.add_tab("Timeline"):
            self.g_status = gui.add_markdown("*starting …*")
            self.g_progress = gui.add_progress_bar(0.0)
            self.g_frame = gui.add_slider("Frame", min=0, max=max(T - 1, 1), step=1, initial_value=0,
                                          disabled=T < 2)
            self.g_keyframes = gui.add_button_group("Keyframes", ("(none)",),
                                                    hint="click a keyframe to go to it (\u2191 / \u2193)")
            self.g_timeline = gui.add_markdown(st.timeline_markdown())
            self.g_play = gui.add_button("Play / pause", hint="space")
        try:
            self.timeline_panel.dock_below(gui.main_panel)
        except Exception:  # an older viser: the panel floats
            log.debug("timeline panel not docked", exc_info=True)
        gui.add_markdown(f"**{md_escape(self.input_name)}** · {T} frames · {s.seq.n_vertices} vertices")
        with gui.add_folder("View"):
            self.g_fps = gui.add_text("FPS", initial_value=f"{st.fps:g}")
            self.g_view = gui.add_dropdown("View", ("edited", "original", "overlay"), initial_value=st.view)
        with gui.add_folder("Handles"):
            self.g_click = gui.add_dropdown("Click on mesh", ("create handle", "select handle", "nothing"),
                                            initial_value="create handle")
            self.g_mode = gui.add_dropdown("Region", ("sphere", "rings"), initial_value=st.region_mode)
            self.g_radius = gui.add_text("Radius", initial_value=f"{float(st.radius):.6g}",
                                         hint="model units; 1e-3 style numbers are fine")
            self.g_rings = gui.add_text("Rings", initial_value=str(st.rings))
            self.g_vertex = gui.add_text("Vertex id", initial_value="0", hint=f"0..{s.seq.n_vertices - 1}")
            self.g_name = gui.add_text("Name", initial_value="")
            self.g_create = gui.add_button("Create handle")
            self.g_handle = gui.add_dropdown("Handle", ("(none)",), initial_value="(none)")
            self.g_color = gui.add_rgb("Colour", initial_value=(230, 60, 60))
            self.g_rename = gui.add_button("Rename handle")
            self.g_deselect = gui.add_button("Deselect", hint="Esc")
            self.g_delete = gui.add_button("Delete handle", color="red")
            self.g_handles = gui.add_markdown(st.handles_markdown())
        with gui.add_folder("Keyframe"):
            gui.add_markdown("Drag the gizmo on the selected handle, or type an offset:")
            self.g_offset = gui.add_text("Offset", initial_value="0 0 0", hint="x y z, e.g. 0.1 0 -5e-3")
            self.g_rotate = gui.add_text("Rotate (deg xyz)", initial_value="0 0 0")
            self.g_apply = gui.add_button("Apply offset")
            self.g_remove_kf = gui.add_button("Remove keyframe")
            self.g_influence = gui.add_text("Influence", initial_value="",
                                            hint="first last: the frames this keyframe acts on (empty: to its neighbours)")
            self.g_set_influence = gui.add_button("Set influence")
            with gui.add_folder("Undo", expand_by_default=True):
                self.g_undo = gui.add_button("Undo", hint="Ctrl-Z")
                self.g_redo = gui.add_button("Redo", hint="Ctrl-Shift-Z")
        with gui.add_folder("Propagate"):
            self.g_propagate = gui.add_button("Propagate", color="green")
        with gui.add_folder("Footprints & path", expand_by_default=False):
            self.g_detect = gui.add_button("Detect footprints (selected handle)")
            self.g_footprint = gui.add_dropdown("Footprint", ("(none)",), initial_value="(none)")
            self.g_fp_offset = gui.add_text("Footprint offset", initial_value="0 0 0")
            self.g_fp_apply = gui.add_button("Move footprint")
            self.g_sketch = gui.add_checkbox("Sketch path (click the ground)", initial_value=False)
            self.g_path_apply = gui.add_button("Apply path")
            self.g_path_clear = gui.add_button("Clear path")
        with gui.add_folder("File"):
            stem = (self.input_name or "edit").replace("/", "_")
            gui.add_markdown("Files are in the work folder (`--workdir`).")
            self.g_spec_path = gui.add_text("Spec file", initial_value=f"{stem}.edit.toml")
            self.g_export_path = gui.add_text("Export file", initial_value=f"{stem}.edited.npz",
                                              hint="format by extension: " + " ".join(_export_extensions()))
            self.g_force = gui.add_checkbox("Replace existing", initial_value=False,
                                            hint="allow the next Save spec / Export to replace an existing file")
            self.g_save = gui.add_button("Save spec")
            self.g_load = gui.add_button("Load spec")
            self.g_export = gui.add_button("Export")

        # Callbacks: only post jobs.  Server-side assignments (client None) are ignored.  They are
        # async (run on viser's event loop, in the order the browser sent them; posting never blocks).
        def user(fn):
            async def cb(event):
                if event.client is None:
                    return
                fn(event)
            return cb

        self.g_frame.on_update(user(lambda e: self.post("frame", key="frame", frame=int(self.g_frame.value))))
        self.g_keyframes.on_click(user(lambda e: self.post("goto_keyframe", label=self.g_keyframes.value)))
        self.g_play.on_click(user(lambda e: self.post("play", on=None)))  # None: toggle when the job runs
        self.g_fps.on_update(user(lambda e: self.post("fps", fps=self.g_fps.value)))
        self.g_view.on_update(user(lambda e: self.post("view", view=self.g_view.value)))
        self.g_mode.on_update(user(lambda e: self.post("region", mode=self.g_mode.value)))
        self.g_radius.on_update(user(lambda e: self.post("region", radius=self.g_radius.value)))
        self.g_rings.on_update(user(lambda e: self.post("region", rings=self.g_rings.value)))
        self.g_create.on_click(user(lambda e: self.post(
            "create_handle", vertex=self.g_vertex.value, name=self.g_name.value.strip())))
        self.g_handle.on_update(user(lambda e: self.post(
            "select", name=None if self.g_handle.value == "(none)" else self.g_handle.value)))
        self.g_rename.on_click(user(lambda e: self.post("rename_handle", old=None, new=self.g_name.value)))
        self.g_color.on_update(user(lambda e: self.post(
            "color", name=None, color=tuple(int(c) for c in self.g_color.value))))
        self.g_deselect.on_click(user(lambda e: self.post("select", name=None)))
        self.g_delete.on_click(user(lambda e: self.post("delete_handle", name=None)))
        self.g_apply.on_click(user(self._on_apply_offset))
        self.g_remove_kf.on_click(user(lambda e: self.post("remove_keyframe", frame=None)))
        self.g_set_influence.on_click(user(lambda e: self.post("influence", frame=None, text=self.g_influence.value)))
        self.g_undo.on_click(user(lambda e: self.post("undo")))
        self.g_redo.on_click(user(lambda e: self.post("redo")))
        self.g_propagate.on_click(user(lambda e: self.post("propagate")))
        self.g_detect.on_click(user(lambda e: self.post("detect")))
        self.g_footprint.on_update(user(lambda e: self._select_footprint()))
        self.g_fp_apply.on_click(user(self._on_footprint_offset))
        self.g_path_apply.on_click(user(lambda e: self.post("apply_path")))
        self.g_path_clear.on_click(user(lambda e: self.post("clear_path")))
        self.g_save.on_click(user(lambda e: self.post(
            "save_spec", path=self.g_spec_path.value, force=bool(self.g_force.value))))
        self.g_load.on_click(user(lambda e: self.post("load_spec", path=self.g_spec_path.value)))
        self.g_export.on_click(user(lambda e: self.post(
            "export", path=self.g_export_path.value, force=bool(self.g_force.value))))
        self._build_hotkeys(user)

    def _build_hotkeys(self, user) -> None:
        """Keyboard shortcuts (viser's command palette; they do not fire while typing in a field)."""
        gui = self.server.gui
        keys = [
            ("Play / pause", "space", None, lambda e: self.post("play", on=None)),
            ("Previous frame", "arrowleft", None, lambda e: self.post("step", key="frame", delta=-1)),
            ("Next frame", "arrowright", None, lambda e: self.post("step", key="frame", delta=1)),
            ("Previous keyframe", "arrowdown", None, lambda e: self.post("step_keyframe", delta=-1)),
            ("Next keyframe", "arrowup", None, lambda e: self.post("step_keyframe", delta=1)),
            ("Frame the selection", "F", None, self._frame_selection),
            ("Deselect", "escape", None, lambda e: self.post("select", name=None)),
            ("Undo", "Z", "cmd/ctrl", lambda e: self.post("undo")),
            ("Redo", "Z", "cmd/ctrl+shift", lambda e: self.post("redo")),
        ]
        self.commands = {}
        for label, key, mod, fn in keys:
            try:
                c = gui.add_command(label, hotkey=key, modifier=mod)
            except Exception:  # an older viser without commands: the buttons remain
                log.debug("no command palette", exc_info=True)
                return
            c.on_trigger(user(fn))
            self.commands[label] = c

    def _frame_selection(self, event) -> None:
        """F: point this tab's camera at the selected handle (other tabs keep their view)."""
        self.post("frame_selection", client=event.client)

    # -- scene callbacks -------------------------------------------------------
    def _on_mesh_click(self, event) -> None:
        mode = self.g_click.value
        if mode == "nothing":
            return
        which = "original" if event.target is self.m_original and self.session.state.view == "original" else "edited"
        self.post("pick", origin=tuple(event.ray_origin), direction=tuple(event.ray_direction), which=which,
                  mode=mode, name=self.g_name.value.strip())

    def _on_ground_click(self, event) -> None:
        if self.g_sketch.value:
            self.post("ground_click", origin=tuple(event.ray_origin), direction=tuple(event.ray_direction))

    def _on_gizmo(self, event) -> None:
        # A drag is start -> updates -> end from one client; poses outside a drag are ignored.
        # The handle and frame are those the drag started on.  The release uses the last pose
        # the client sent: viser's "end" event carries the handle's stored pose, which a
        # server-side assignment could have replaced (the refresh leaves the gizmo alone
        # during a drag, see _refresh, but a refresh already running when the drag starts may
        # still assign it once).
        # One drag owns the gizmo: while one tab drags, another tab's gizmo events are ignored
        # (that tab is told so), and its pose is put back by the refresh after the release.
        if event.client is None:
            return
        if event.phase == "start":
            if self._gizmo_for is None:
                return
            if self._drag is not None and self._drag_client != event.client_id:
                self._tell(event.client, "The gizmo is being dragged in another tab; try again when it is released.")
                return
            self._drag = self._gizmo_for
            self._drag_client = event.client_id
            self._drag_pose = None
            if self.session.state.playing:
                self.post("play", on=False)  # a drag edits the frame it started on
            return
        if self._drag is None or event.client_id != self._drag_client:
            return
        name, frame = self._drag
        final = event.phase == "end"
        if final:
            self._drag = None
            self._drag_client = None
            position, wxyz = self._drag_pose or (event.target.position, event.target.wxyz)
            self._drag_pose = None
        else:
            position = np.array(event.target.position, float)
            wxyz = np.array(event.target.wxyz, float)
            self._drag_pose = (position, wxyz)
        c = self.session.original_centroid(name, frame)
        t = np.asarray(position, float) - c
        R = quat_wxyz_to_matrix(wxyz)
        self.post("drag", key=None if final else "drag", name=name, frame=frame, translate=t, rotation=R,
                  final=final)

    def _on_apply_offset(self, event) -> None:
        # the texts as typed (parsed by the job: a bad number is refused on the status line);
        # the selected handle and the current frame when the job runs (after the jobs posted before)
        self.post("drag", name=None, frame=None, translate=self.g_offset.value, rotation=self.g_rotate.value,
                  final=True)

    def _tell(self, client, text: str) -> None:
        try:
            client.add_notification("meshseq studio", text, auto_close_seconds=4.0, with_close_button=True)
        except Exception:  # a client gone meanwhile
            log.debug("notification failed", exc_info=True)

    def _footprint_choice(self):
        v = self.g_footprint.value
        if v == "(none)" or "#" not in v:
            return None
        h, i = v.rsplit("#", 1)
        return h, int(i.split()[0])

    def _select_footprint(self) -> None:
        self.post("show")

    def _on_footprint_offset(self, event) -> None:
        ch = self._footprint_choice()
        if ch is None:
            return
        self.post("move_footprint", handle=ch[0], index=ch[1], translate=self.g_fp_offset.value)

    def _on_footprint_gizmo(self, event) -> None:
        # Only the release moves the footprint, to the last pose the client sent (as for the
        # handle gizmo: the stored pose of the "end" event may have been assigned server-side).
        if event.client is None:
            return
        if event.phase == "start":
            self._fp_drag = self._footprint_choice()
            self._fp_drag_position = None
            return
        if self._fp_drag is None:
            return
        if event.phase != "end":
            self._fp_drag_position = np.array(event.target.position, float)
            return
        ch, self._fp_drag = self._fp_drag, None
        position = self._fp_drag_position if self._fp_drag_position is not None else event.target.position
        self._fp_drag_position = None
        fp = self.session.footprints[ch[0]][ch[1]]
        t = np.asarray(position, float) - fp.position
        self.post("move_footprint", handle=ch[0], index=ch[1], translate=t)

    # -- refresh (runs on the worker) ------------------------------------------
    def _refresh_text(self) -> None:
        st = self.session.state
        build = self.session.build_status()
        text = f"*{md_escape(st.status)}*"
        if build is not None:
            text += f"  \n⏳ {md_escape(build)}"
        if self.g_status.content != text:
            self.g_status.content = text
        tl = st.timeline_markdown()
        if self.g_timeline.content != tl:
            self.g_timeline.content = tl
        hm = st.handles_markdown()
        if self.g_handles.content != hm:
            self.g_handles.content = hm
        ks = st.keyframe_frames()
        opts = tuple(f"{k} ●" if k == st.frame else str(k) for k in ks) or ("(none)",)
        if tuple(self.g_keyframes.options) != opts:
            self.g_keyframes.options = opts
        marks = tuple(ks)
        if marks != self._marks_shown:
            self._marks_shown = marks
            try:
                from viser._gui_api import _build_slider_marks

                self.g_frame._marks = _build_slider_marks(marks or None)
            except Exception:  # marks are a private prop of viser's slider; the button group remains
                log.debug("slider marks not set", exc_info=True)

    def _refresh(self, full: bool = False) -> None:
        if not self._scene_ready or self.server is None:
            return
        s = self.session
        st = s.state
        srv = self.server
        k = st.frame
        with srv.atomic():
            # meshes: positions only
            if st.view == "original":
                self.m_edited.visible = False
                self.m_original.vertices = s.display_vertices(k, "original")
                self.m_original.opacity = None
                self.m_original.visible = True
            else:
                self.m_edited.vertices = s.display_vertices(k, "edited")
                self.m_edited.visible = True
                if st.view == "overlay":
                    self.m_original.vertices = s.display_vertices(k, "original")
                    self.m_original.opacity = 0.35
                    self.m_original.visible = True
                else:
                    self.m_original.visible = False
            V = s.display_vertices(k, "original" if st.view == "original" else "edited")
            # handle markers, one colour per handle
            if st.handles:
                ids = np.concatenate([h.ids for h in st.handles.values()])
                cols = np.concatenate([np.tile(h.color, (h.ids.size, 1)) for h in st.handles.values()])
                if full or self.h_points is None or self.h_points.points.shape[0] != ids.size:
                    if self.h_points is not None:
                        self.h_points.remove()
                    self.h_points = srv.scene.add_point_cloud(
                        "/handles", points=V[ids].astype(np.float32), colors=cols.astype(np.uint8),
                        point_size=self._point_size, point_shape="circle", precision="float32")
                else:
                    self.h_points.points = V[ids].astype(np.float32)
            elif self.h_points is not None:
                self.h_points.remove()
                self.h_points = None
            # gizmo on the selected handle
            if st.selected is not None and st.selected in st.handles:
                self._gizmo_for = (st.selected, k)
                if self._drag is None:  # during a drag the client owns the gizmo's pose
                    self.gizmo.position = tuple(s.handle_centroid(st.selected, k))
                    e = st.edit_at(k, st.selected)
                    self.gizmo.wxyz = tuple(matrix_to_quat_wxyz(e.rotation)) \
                        if e is not None and e.rotation is not None else (1.0, 0.0, 0.0, 0.0)
                self.gizmo.visible = True
            else:
                self._gizmo_for = None
                self.gizmo.visible = False
            self._refresh_footprints(full)
            self._refresh_path()
            # GUI mirrors of the state (server-side assignments do not post jobs)
            if self.g_frame.value != k:
                self.g_frame.value = k
            if self.g_view.value != st.view:
                self.g_view.value = st.view
            names = tuple(st.handles) or ("(none)",)
            if tuple(self.g_handle.options) != names:
                self.g_handle.options = names
            want = st.selected or "(none)"
            if self.g_handle.value != want:
                self.g_handle.value = want
            if st.selected is not None and tuple(self.g_color.value) != tuple(st.handles[st.selected].color):
                self.g_color.value = tuple(st.handles[st.selected].color)
            self._refresh_text()

    def _refresh_footprints(self, full: bool) -> None:
        s = self.session
        srv = self.server
        fps = [(h, i) for h in s.foot_handles for i in range(len(s.footprints.get(h, [])))]
        labels = tuple(f"{h}#{i} (frames {s.footprints[h][i].start}-{s.footprints[h][i].end})" for h, i in fps)
        opts = labels or ("(none)",)
        if tuple(self.g_footprint.options) != opts:
            self.g_footprint.options = opts
        if not fps:
            if self.fp_points is not None:
                self.fp_points.remove()
                self.fp_points = None
            self.fp_gizmo.visible = False
            return
        P = np.array([s.footprint_position(h, i) for h, i in fps], np.float32)
        ch = self._footprint_choice()
        cols = np.array([FOOTPRINT_SELECTED if (h, i) == ch else FOOTPRINT_COLOR for h, i in fps], np.uint8)
        if full or self.fp_points is None or self.fp_points.points.shape[0] != len(P):
            if self.fp_points is not None:
                self.fp_points.remove()
            self.fp_points = srv.scene.add_point_cloud("/footprints", points=P, colors=cols,
                                                       point_size=2 * self._point_size, point_shape="square",
                                                       precision="float32")
        else:
            self.fp_points.points = P
            self.fp_points.colors = cols
        if ch is not None and ch[0] in s.footprints:
            if self._fp_drag is None:  # during a drag the client owns the gizmo's pose
                self.fp_gizmo.position = tuple(s.footprint_position(*ch))
            self.fp_gizmo.visible = True
        else:
            self.fp_gizmo.visible = False

    def _refresh_path(self) -> None:
        st = self.session.state
        pts = [p for p in (self.session.path or st.path_points)]
        if len(pts) >= 2:
            P = np.asarray(pts, np.float32)
            seg = np.stack([P[:-1], P[1:]], axis=1)
            if self.path_line is not None:
                self.path_line.remove()
            self.path_line = self.server.scene.add_line_segments("/path", seg, colors=PATH_COLOR, thickness=3.0,
                                                              thickness_units="screen")
        elif self.path_line is not None:
            self.path_line.remove()
            self.path_line = None


def _describe(job) -> str:
    action, kw = job
    what = action.replace("_", " ")
    return f"{what} ({kw['path']})" if "path" in kw else what


def _export_extensions() -> list[str]:
    from .. import io

    return list(io.supported_extensions()) if hasattr(io, "supported_extensions") else [".npz"]


def _in_order(fn):
    """An ``async`` wrapper: viser awaits it on its event loop, so events keep their order
    (plain callbacks run in a thread pool, where a drag's release could overtake its last pose)."""

    async def cb(event):
        fn(event)

    return cb


def _free_port(host: str) -> int:
    import socket

    fam = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(fam, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def load_input(name_or_path, faces=None, fps: float | None = None) -> MeshSequence:
    """A sequence from a file (any supported format, a folder or glob of OBJs) or a built-in name.

    A built-in name (``walker``, ``twist_bar``, ``cloth``: :func:`meshseq.datasets.names`)
    is used only where no file of that name exists.
    """
    text = str(name_or_path)
    if not Path(text).exists():
        try:
            from .. import datasets
        except ImportError:
            datasets = None
        names = list(datasets.names()) if datasets is not None and hasattr(datasets, "names") else []
        if text in names:
            seq = datasets.load(text)
            return seq.replace(fps=float(fps)) if fps else seq
    from .. import load

    return load(text, faces=faces, fps=fps)
