"""The viser front end of ``meshseq studio``: serving, the job worker, stopping.

The widgets are :class:`~meshseq.studio.view.StudioView`'s, one view per browser tab (viser
client), made when the tab connects and dropped when it leaves; every GUI and scene callback
only posts a job ``(action, kw)`` for its tab to one worker
(:class:`~meshseq.studio.throttle.LatestOnly`); the worker runs it through the table
:data:`~meshseq.studio.actions.ACTIONS` (session methods) with that tab bound (its frame,
selection, view; :class:`~meshseq.studio.state.Tabs`) and then refreshes the views: the tab's
own after a change of its view, every tab after a change of the edit they share.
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
import shutil
import socket
import threading
import time
from pathlib import Path

import numpy as np
import viser

from ..core.errors import MeshseqError, UsageError
from .actions import ACTIONS
from .guard import Guard, guarded, is_loopback, new_token
from .progress import ProgressLine
from .safety import resolve_in
from .session import EditSession
from .throttle import LatestOnly
from .state import TabState
from .view import GizmoOwner, StudioView, configure_server, ground_plane

__all__ = ["Stopped", "Studio"]

log = logging.getLogger(__name__)

#: jobs that change only their tab's view: only that tab is redrawn (unless a keyframe got solved)
TAB_ONLY = frozenset({"show", "frame", "step", "step_keyframe", "goto_keyframe", "select", "view", "play", "fps",
                      "region", "frame_selection"})

#: jobs whose outcome the other tabs are told on their status line (besides every undo step)
TOLD = frozenset({"undo", "redo", "propagate", "save_spec", "export"})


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
    options : dict, optional
        ``[solver]`` options over those of ``spec`` (:meth:`EditSession.set_option`; the panel's
        *Solver options* change them too).

    Examples
    --------
    >>> from meshseq.studio import Studio                      # doctest: +SKIP
    >>> st = Studio(seq, port=0).start(); print(st.url)        # doctest: +SKIP
    >>> st.stop()                                              # doctest: +SKIP
    """

    def __init__(self, seq, spec=None, host: str = "127.0.0.1", port: int = 8080, workdir=None,
                 input_name: str | None = None, token: str | None | bool = None, options: dict | None = None):
        self.session = seq if isinstance(seq, EditSession) else EditSession(seq, spec=spec, options=options)
        if isinstance(seq, EditSession):
            if spec is not None:
                self.session.load_spec(spec)
            for key, value in dict(options or {}).items():
                self.session.set_option(key, value)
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
        self.errors: list[str] = []
        self.guard: Guard | None = None
        self.views: dict = {}  # client id -> StudioView, one per open tab (made on the worker)
        self.owner = GizmoOwner()  # one drag owns the gizmo, across the tabs
        self.ground = ground_plane(self.session)
        self.drag_checkpoint = False  # the gizmo drag in progress has its undo step
        self._job_tab: TabState | None = None  # the tab of the job the worker runs
        self.progress_line: ProgressLine | None = None  # the last Propagate's (its texts, for tests)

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
        configure_server(self.server, self.session)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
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
            target = self.path(job[1]["path"])
        except Exception:  # noqa: BLE001 -- an invalid path wrote nothing
            return
        for tmp in target.parent.glob(f".{target.stem}.*.tmp*"):
            with contextlib.suppress(OSError):
                if tmp.is_dir():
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

    # -- tabs ----------------------------------------------------------------
    @property
    def tabs(self):
        """The views (:class:`~meshseq.studio.state.Tabs`): the script tab and one per open browser tab."""
        return self.session.state.tabs

    @property
    def view(self) -> StudioView | None:
        """The widgets of the default tab (the oldest open one), None while no tab is open."""
        return self.views.get(self.tabs.default.key) if len(self.tabs) else None

    def view_of(self, tab: TabState | None) -> StudioView | None:
        v = None if tab is None or tab.key is None else self.views.get(tab.key)
        return v if v is not None and v.tab is tab and not v.closed and self.tabs.get(tab.key) is tab else None

    def current_view(self) -> StudioView | None:
        """The view of the tab whose job runs (None for the script tab)."""
        return self.view_of(self.tabs.current)

    async def _on_connect(self, client) -> None:
        # the tab's state exists from now on (a job posted for it finds it); its widgets are made
        # on the worker, in order with every other job
        tab = self.tabs.open(client.client_id)
        self.post("connect", tab=tab, client=client)

    async def _on_disconnect(self, client) -> None:
        tab = self.tabs.close(client.client_id)
        self.post("disconnect", tab=tab, client_id=client.client_id)

    def open_tab(self, client, timeout: float = 60.0) -> StudioView:
        """Open a tab for ``client`` (a :class:`viser.ClientHandle`; the server does this for every
        browser tab) and wait for its view.  For scripts and tests (a client of their own)."""
        tab = self.tabs.open(client.client_id)
        self.post("connect", tab=tab, client=client)
        t_end = time.monotonic() + timeout
        # the worker makes the view, then fills its panel (a solver may be building meanwhile): wait for both,
        # or a caller could read a handle list the first refresh has not sent yet
        while (v := self.view_of(tab)) is None or not v.opened:
            if time.monotonic() > t_end:
                raise UsageError(f"studio: the tab of client {client.client_id} did not open in {timeout:g} s")
            time.sleep(0.01)
        return self.views[client.client_id]

    def close_tab(self, client_id: int, timeout: float = 60.0) -> None:
        """Close the tab of ``client_id`` (the server does this when a browser tab leaves)."""
        tab = self.tabs.close(client_id)
        self.post("disconnect", tab=tab, client_id=client_id)
        t_end = time.monotonic() + timeout
        while client_id in self.views and time.monotonic() < t_end:
            time.sleep(0.01)

    def _open_view(self, client, tab: TabState) -> None:
        """The connect job: the tab's widgets and meshes (sent to that client only, once)."""
        if self.tabs.get(client.client_id) is not tab:  # it left before its view was made
            return
        old = self.views.pop(client.client_id, None)
        if old is not None:
            old.close()
        view = StudioView(client, self.session, self.post, self.input_name, tab=tab, owner=self.owner)
        self.views[client.client_id] = view
        view.refresh(full=True)
        view.opened = True

    def _close_view(self, client_id: int, tab: TabState | None) -> None:
        """The disconnect job: forget the tab's widgets (the client and its scene are gone)."""
        view = self.views.get(client_id)
        if view is not None and (tab is None or view.tab is tab):
            del self.views[client_id]
            view.close()

    # -- jobs ----------------------------------------------------------------
    def post(self, action: str, key=None, tab: TabState | None = None, **kw) -> None:
        """Post a job ``action`` for the worker; keyed jobs coalesce (latest wins, per tab).

        ``tab``: the tab it acts for (its frame, selection, view when the job runs); the
        default tab (the oldest open one, else the script tab) without it."""
        if self._worker is not None:
            tab = tab if tab is not None else self.tabs.default
            kw["_tab"] = tab
            self._worker.submit((action, kw), key=None if key is None else (tab.serial, key))

    def _report_error(self, e: BaseException) -> None:
        if isinstance(e, MeshseqError):
            msg = f"error: {e}"
        else:
            log.exception("studio job failed", exc_info=e)
            msg = f"internal error: {type(e).__name__}: {e}"
        self.errors.append(msg)
        tab = self._job_tab
        with self.tabs.bind(tab):  # the error is the tab's whose job failed
            self.session.state.status = msg
            try:
                v = self.view_of(self.tabs.current)
                if v is not None and self.server is not None:
                    v.refresh()
            except Exception:  # the scene may be gone while stopping; nothing more to show
                log.debug("refresh after error failed", exc_info=True)

    def _run_job(self, job) -> None:
        self._running = job
        try:
            self._run_edit(job)
        finally:
            self._running = None

    def _run_edit(self, job) -> None:
        """Run one job from :data:`~meshseq.studio.actions.ACTIONS` with its tab bound; a job with an
        undo label is one undo step (a gizmo drag, many pose jobs then its release, is one), and
        if it fails it changes nothing and leaves no step."""
        action, kw = job
        tab = kw.get("_tab") or self.tabs.default
        self._job_tab = tab
        with self.tabs.bind(tab):
            self._run_bound(action, kw, tab)

    def _run_bound(self, action: str, kw: dict, tab: TabState) -> None:
        if action == "connect":
            self._open_view(kw["client"], tab)
            return
        if action == "disconnect":
            self._close_view(kw["client_id"], tab)
            return
        act = ACTIONS.get(action)
        if act is None:
            raise UsageError(f"studio: unknown action {action!r}")
        label = act.label
        if action == "pick" and kw.get("mode", "create handle") != "create handle":
            label = None
        solves = self.session.solves
        if label is not None:
            s = self.session
            new_step = not (action == "drag" and self.drag_checkpoint)
            self.drag_checkpoint = action == "drag" and not kw.get("final", False)
            if new_step:
                s.checkpoint(label)
                before = s.snapshot(full=True)
            try:
                act.run(self, tab, kw)
            except BaseException:
                if new_step:
                    s.drop_checkpoint()
                    s.restore(before)
                    self.drag_checkpoint = False
                raise
        else:
            act.run(self, tab, kw)
        st = self.session.state
        pose = action == "drag" and not kw.get("final", False)
        if action == "solver_ready":  # every tab is waiting for it
            for t in self.tabs.all():
                t.status = st.status
        elif (label is not None and not pose) or action in TOLD:
            st.tell_others(f"another tab: {st.status}")  # an edit they share: they see it, and are told
        me = self.view_of(tab)
        if act.refresh == "text":
            self._refresh(text=True)
        elif pose:
            frame = tab.frame if kw.get("frame") is None else int(kw["frame"])
            for v in self._live_views():
                with self.tabs.bind(v.tab):
                    v.refresh_drag() if v is me else v.refresh_follow(frame)  # only tabs showing that frame
        elif (action in TAB_ONLY or label is None and action == "pick") and self.session.solves == solves:
            if me is not None and self.server is not None:
                me.refresh(full=act.refresh == "full")  # this tab's view changed, nobody else's
        else:
            self._refresh(full=act.refresh == "full")

    def show_keyframe(self, tab: TabState | None = None) -> None:
        """At a keyframe without a solve on screen (after undo, or moved while the solver was
        building), solve it when the solver is ready, so ``tab``'s frame shows the edit (the
        current tab's without it)."""
        s = self.session
        k = (tab if tab is not None else self.tabs.current).frame
        if k in s.state.keyframes and k not in s.previews and s.solver_ready and (s.edited is None or s.state.result_stale):
            s.drag_preview(k)

    def shown(self, p: Path) -> str:
        """A path as the user typed it: relative to the work folder."""
        return p.relative_to(self.workdir).as_posix()

    def writable(self, kw, what: str, button: str) -> Path:
        """The target of a Save / Export: inside the work folder, and not an existing file
        unless "Replace existing" is ticked."""
        p = self.path(kw["path"], what)
        if p.is_dir():
            raise UsageError(f"{what}: {self.shown(p)} is a folder; type a file name")
        if p.exists() and not kw.get("force"):
            raise UsageError(f"{what}: {self.shown(p)} exists; tick \u201cReplace existing\u201d and click "
                             f"{button} again to replace it")
        return p

    def replaced(self, kw, tab: TabState | None = None) -> None:
        """An overwrite is confirmed once: "Replace existing" is unticked (in the tab that wrote,
        ``tab``; the current one without it) after a write that used it."""
        v = self.view_of(tab) if tab is not None else self.current_view()
        if kw.get("force") and v is not None:
            v.g_force.value = False

    def path(self, p, what: str = "path") -> Path:
        """A path typed in the panel, inside the work folder (see :func:`.safety.resolve_in`)."""
        return resolve_in(self.workdir, p, what)

    def propagate(self, tab: TabState | None = None) -> None:
        """The Propagate button (pressed in ``tab``; the current tab without it): the library's
        propagate, its stages and steps on every tab's status line and bar as they happen, written
        by one thread (:class:`.progress.ProgressLine`); then ``tab`` plays the result."""
        s = self.session
        st = s.state
        me = tab if tab is not None else self.tabs.current

        def bars(value: float, animated: bool | None = None) -> None:  # every tab's: the edit is theirs too
            for v in self._live_views():
                v.g_progress.value = value
                if animated is not None:
                    v.g_progress.animated = animated

        def check_stop():
            if self._stop.is_set():
                raise Stopped("propagate: stopped, the studio is shutting down")

        def show(text: str, value: float) -> None:
            # every tab's status line (the others are told it is another tab's), then the texts sent
            for t in self.tabs.all():
                t.status = text if t is me else f"another tab: {text}"
            bars(float(np.clip(value, 0, 100)))
            self._refresh(text=True)

        bars(0.0, True)
        line = None
        try:
            while st.handles and not s.solver_ready and s.build_status() is not None:
                check_stop()
                show(f"propagate: waiting — {s.build_status()}", 0.0)
                self._stop.wait(0.25)
            # from here until the library returns, the line's thread is the only writer
            line = self.progress_line = ProgressLine(show, len(st.keyframes), check=check_stop).start()
            s.propagate(progress=line)
        finally:
            if line is not None:
                line.close()
            bars(100.0, False)
        show(s.propagated_status, 100.0)
        me.set_view("edited")
        me.play(True)

    def _live_views(self) -> list[StudioView]:
        """The views of the open tabs (a tab that left is closed at once; its view goes with the
        disconnect job: nothing is sent to it meanwhile)."""
        if self.server is None:
            return []
        return [v for v in list(self.views.values()) if not v.closed and self.tabs.get(v.client_id) is v.tab]

    def _refresh(self, full: bool = False, text: bool = False) -> None:
        """Redraw every open tab, each at its own frame with its own selection (``text``: the texts only)."""
        for v in self._live_views():
            with self.tabs.bind(v.tab):
                v.refresh_text() if text else v.refresh(full=full)

    # -- playback --------------------------------------------------------------
    def _play_loop(self) -> None:
        last = time.perf_counter()
        last_status = 0.0
        while not self._stop.wait(1 / 60):
            now = time.perf_counter()
            dt, last = now - last, now
            for tab in self.tabs.all():  # each tab plays on its own (the script tab has nothing to draw)
                if tab.tick(dt) and tab.key is not None:
                    self.post("show", key="show", tab=tab)
            if now - last_status > 0.25:  # a background build's progress, four times a second
                last_status = now
                b = self.session.build_status()
                if b is not None or self._build_shown:
                    self._build_shown = b is not None
                    self.post("status", key="status")


def _describe(job) -> str:
    action, kw = job
    what = action.replace("_", " ")
    return f"{what} ({kw['path']})" if "path" in kw else what


def _free_port(host: str) -> int:
    fam = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(fam, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])
