"""The studio's widgets: the viser scene and panel, what their events post, and how they mirror the state.

One :class:`StudioView` per browser tab (viser client), made when the tab connects, on that
client's own ``client.gui`` and ``client.scene``: each tab has its own panel (what it types
stays in it until applied), its own frame, selection and view mode (its
:class:`~meshseq.studio.state.TabState`) and its own copy of the meshes, sent once when it
connects.  Every widget is an attribute set in the constructor.  Its event callbacks read the
widgets (never the session's state) and *post* a job for their tab (``post(action, key=None,
tab=..., **kw)``, see :mod:`meshseq.studio.actions`); :meth:`refresh` and :meth:`refresh_text`,
run on the studio's worker with the tab bound, copy the session's state into the widgets.  Mesh
updates send vertex positions only (the mesh handles' ``vertices``).  :func:`configure_server`
sets what all tabs share (lights, up direction, initial camera, panel label).
"""

from __future__ import annotations

import logging
import threading
import typing
from collections.abc import Callable

import numpy as np

from ..io import supported_extensions
from ..rotations.quaternion import matrix_to_quat_wxyz, quat_wxyz_to_matrix
from ..spec.models import SolverSpec
from .safety import md_escape
from .session import EditSession
from .state import TabState

try:  # keyframe marks on the slider: a private prop of viser's slider (the button group remains)
    from viser._gui_api import _build_slider_marks
except ImportError:  # pragma: no cover -- another viser
    _build_slider_marks = None

__all__ = ["DEFAULT_CHOICE", "GizmoOwner", "StudioView", "configure_server", "ground_plane", "option_choices"]

#: the dropdown entry of an option whose default depends on others (``keyframe_init``)
DEFAULT_CHOICE = "(default)"

#: ``[solver]`` options edited in the spec only (a file named relative to the spec)
SPEC_ONLY_OPTIONS = ("control_mesh",)


def option_choices(key: str) -> tuple[str, ...] | None:
    """The choices of a ``[solver]`` option with a fixed set (a dropdown), None for a number."""
    ann = SolverSpec.model_fields[key].annotation
    args = typing.get_args(ann) if typing.get_origin(ann) is typing.Union else (ann,)
    for a in args:
        if typing.get_origin(a) is typing.Literal:
            return ((DEFAULT_CHOICE,) if type(None) in args else ()) + typing.get_args(a)
    return None


def option_text(value) -> str:
    return DEFAULT_CHOICE if value is None else f"{value:g}" if isinstance(value, float) else str(value)

log = logging.getLogger(__name__)

EDITED_COLOR = (160, 190, 220)
ORIGINAL_COLOR = (200, 200, 200)
GROUND_COLOR = (225, 225, 215)
FOOTPRINT_COLOR = (40, 40, 40)
FOOTPRINT_SELECTED = (255, 200, 0)
PATH_COLOR = (0, 200, 220)


def _in_order(fn):
    """An ``async`` wrapper: viser awaits it on its event loop, so events keep their order
    (plain callbacks run in a thread pool, where a drag's release could overtake its last pose)."""

    async def cb(event):
        fn(event)

    return cb


def _user(fn):
    """An in-order callback for events of a browser tab; server-side assignments (client None) post nothing."""

    async def cb(event):
        if event.client is None:
            return
        fn(event)

    return cb


def configure_server(server, session: EditSession) -> None:
    """What every tab shares, set once on the server: lights, up direction, initial camera, the
    panel's label and theme."""
    seq = session.seq
    # no image-based lighting: with software WebGL (no GPU, a loaded machine) the environment
    # map made each frame 4x slower in Chromium (13 vs 54 frames/s idle on the horse)
    server.scene.configure_environment_map(None)
    up = session.up_vector
    server.scene.set_up_direction(tuple(up))
    lo, hi = seq.bbox
    centre = (lo + hi) / 2
    diag = seq.diagonal
    server.initial_camera.look_at = tuple(centre)
    # look from the side (perpendicular to the longest ground extent) and a little above
    ext_ground = (hi - lo) * (1 - np.abs(up))
    side = np.cross(up, np.eye(3)[int(np.argmax(ext_ground))])
    server.initial_camera.position = tuple(centre + 1.0 * diag * side + 0.3 * diag * up)
    server.initial_camera.up = tuple(up)
    add_lights(server, up, side)


def add_lights(server, up: np.ndarray, side: np.ndarray) -> None:
    """The studio's lights, in the sequence's own frame: a sky/ground light (every face gets some
    light, by how much it faces up) and a key light from above the camera's side, no shadows.

    viser's default lights are two directional lights from straight above and below, and without
    its environment map (turned off: it made software-rendered frames 4x slower) nothing lit a
    vertical face: the edited mesh, seen from the side, drew almost black."""
    server.scene.configure_default_lights(enabled=False, cast_shadow=False)
    # a hemisphere light's direction is its position (from the origin)
    server.scene.add_light_hemisphere("/lights/sky", sky_color=(255, 255, 255), ground_color=(120, 115, 105),
                                      intensity=1.8, position=tuple(float(x) for x in up))
    across = np.cross(up, side)
    key = side + 0.9 * up + 0.35 * across
    server.scene.add_light_directional("/lights/key", intensity=2.2, cast_shadow=False,
                                       position=tuple(float(x) for x in key / np.linalg.norm(key)))
    server.gui.set_panel_label("meshseq studio")
    server.gui.configure_theme(show_share_button=False)  # no public tunnel to an editor that writes files


def ground_plane(session: EditSession) -> tuple[np.ndarray, np.ndarray]:
    """``(point, up)``: the ground plane (at the lowest point along the up axis, below the centre)."""
    lo, hi = session.seq.bbox
    up = session.up_vector
    centre = (lo + hi) / 2
    return centre - (centre @ up) * up + session.ground_height() * up, up


class GizmoOwner:
    """Which tab's drag owns the handle gizmo (one drag at a time across the tabs of a studio)."""

    def __init__(self):
        self._lock = threading.Lock()
        self.view: StudioView | None = None

    def take(self, view: StudioView) -> bool:
        """True when ``view`` may drag now (nobody else does); it then owns the gizmo."""
        with self._lock:
            if self.view is not None and self.view is not view:
                return False
            self.view = view
            return True

    def release(self, view: StudioView) -> None:
        with self._lock:
            if self.view is view:
                self.view = None


class StudioView:
    """The scene and panel of one browser tab.

    Parameters
    ----------
    client : viser.ClientHandle
        The tab: widgets and scene nodes are made on its ``gui`` and ``scene`` (only it sees them).
    session : EditSession
    post : callable
        ``post(action, key=None, tab=None, **kw)``: queue a job for the studio's worker; the view
        posts with its own ``tab``.
    input_name : str
        Shown at the top of the panel and used for the default file names.
    tab : TabState, optional
        This tab's view state (frame, selection, …); a fresh one without it.
    owner : GizmoOwner, optional
        Shared by the studio's views: one drag owns the gizmo at a time.
    """

    def __init__(self, client, session: EditSession, post: Callable, input_name: str,
                 tab: TabState | None = None, owner: GizmoOwner | None = None):
        self.client = client
        self.client_id = getattr(client, "client_id", None)
        self.session = session
        self.tab = tab if tab is not None else session.state.tabs.script.fresh(self.client_id)
        self._post = post
        self.input_name = input_name
        # gizmo ownership: one drag at a time, from one tab
        self.owner = owner if owner is not None else GizmoOwner()
        self.gizmo_for: tuple[str, int] | None = None  # (handle, frame) the gizmo stands for
        self.drag: tuple[str, int] | None = None  # (handle, frame) of this tab's gizmo drag in progress
        self.drag_client: int | None = None  # the client of that drag (this tab's)
        self.drag_pose: tuple[np.ndarray, np.ndarray] | None = None  # its last client pose (position, wxyz)
        self.fp_drag: tuple[str, int] | None = None  # (handle, index) of the footprint drag in progress
        self.fp_drag_position: np.ndarray | None = None  # its last client position
        self.marks_shown: tuple = ()
        self.h_points = None
        self.fp_points = None
        self.path_line = None
        self.commands: dict = {}
        self.closed = False
        self.opened = False  # set by the connect job once the first full refresh has sent the panel
        self._build_scene()
        self._build_panel()
        self._connect()

    def post(self, action: str, key=None, **kw) -> None:
        """Post a job for this tab (its frame, selection and texts when the job runs)."""
        self._post(action, key=key, tab=self.tab, **kw)

    # -- scene ---------------------------------------------------------------
    def _build_scene(self) -> None:
        srv = self.client  # the tab's own scene: its meshes are sent to it once, here
        s = self.session
        seq = s.seq
        up = s.up_vector
        lo, hi = seq.bbox
        centre = (lo + hi) / 2
        diag = seq.diagonal
        self.point_size = 0.012 * diag
        F = seq.faces
        self.m_edited = srv.scene.add_mesh_simple(
            "/edited", s.display_vertices(), F, color=EDITED_COLOR, side="double", cast_shadow=False,
            receive_shadow=False)
        self.m_original = srv.scene.add_mesh_simple(
            "/original", seq.vertices[0], F, color=ORIGINAL_COLOR, opacity=0.35, side="double",
            cast_shadow=False, receive_shadow=False, visible=False)
        # ground: a clickable quad at the lowest point along the up axis, for sketching paths
        a, b = [np.eye(3)[i] for i in range(3) if abs(up[i]) < 0.5]
        half = 0.9 * diag
        c0, _ = ground_plane(s)
        quad = np.array([c0 - half * a - half * b, c0 + half * a - half * b, c0 + half * a + half * b,
                         c0 - half * a + half * b])
        self.m_ground = srv.scene.add_mesh_simple(
            "/ground", quad, np.array([[0, 1, 2], [0, 2, 3]]), color=GROUND_COLOR, opacity=0.5, side="double",
            cast_shadow=False, receive_shadow=False)
        self.ground = (c0, up)
        self.gizmo = srv.scene.add_transform_controls(
            "/gizmo", scale=0.12 * diag, depth_test=False, visible=False, disable_sliders=False)
        self.fp_gizmo = srv.scene.add_transform_controls(
            "/footprint_gizmo", scale=0.08 * diag, depth_test=False, visible=False, disable_rotations=True)

    # -- panel ---------------------------------------------------------------
    def _build_panel(self) -> None:
        gui = self.client.gui
        s = self.session
        st = s.state  # the studio binds this tab while it builds the view
        T = s.seq.n_frames
        # Status and timeline live in a panel of their own (docked at the bottom), so they stay
        # in view whatever the main panel is scrolled to.
        self.timeline_panel = gui.add_panel()
        with self.timeline_panel.add_tab("Timeline"):
            self.g_status = gui.add_markdown("*starting …*")
            self.g_progress = gui.add_progress_bar(0.0)
            self.g_frame = gui.add_slider("Frame", min=0, max=max(T - 1, 1), step=1, initial_value=st.frame,
                                          disabled=T < 2)
            self.g_keyframes = gui.add_button_group("Keyframes", ("(none)",),
                                                    hint="click a keyframe to go to it (\u2191 / \u2193)")
            self.g_timeline = gui.add_markdown(st.timeline_markdown())
            self.g_play = gui.add_button("Play / pause", hint="space")
        try:
            self.timeline_panel.dock_below(gui.main_panel)
        except Exception:  # an older viser: the panel floats
            log.debug("timeline panel not docked", exc_info=True)
        gui.add_markdown(f"**{md_escape(self.input_name)}** · {T} frames · {s.seq.n_vertices} vertices"
                         f" · up {md_escape(s.up)}")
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
            # one widget per [solver] option of the spec model, so the panel has every option a spec has
            self.g_options = {}
            with gui.add_folder("Solver options", expand_by_default=False):
                for key, value in s.options.items():
                    if key in SPEC_ONLY_OPTIONS:
                        continue
                    hint = SolverSpec.model_fields[key].description
                    choices = option_choices(key)
                    if choices is not None:
                        self.g_options[key] = gui.add_dropdown(key, choices, initial_value=option_text(value), hint=hint)
                    else:
                        self.g_options[key] = gui.add_text(key, initial_value=option_text(value), hint=hint)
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
                                              hint="format by extension: " + " ".join(supported_extensions()))
            self.g_force = gui.add_checkbox("Replace existing", initial_value=False,
                                            hint="allow the next Save spec / Export to replace an existing file")
            self.g_save = gui.add_button("Save spec")
            self.g_load = gui.add_button("Load spec")
            self.g_export = gui.add_button("Export")

    # -- events: each posts one job --------------------------------------------
    def _connect(self) -> None:
        post = self.post  # this tab's
        force = lambda: bool(self.g_force.value)  # noqa: E731
        handle = lambda: None if self.g_handle.value == "(none)" else self.g_handle.value  # noqa: E731
        # widget -> (event, the job it posts); the lambdas read widgets, never the session
        events = [
            (self.g_frame, "update", lambda e: post("frame", key="frame", frame=int(self.g_frame.value))),
            (self.g_keyframes, "click", lambda e: post("goto_keyframe", label=self.g_keyframes.value)),
            (self.g_play, "click", lambda e: post("play", on=None)),  # None: toggle when the job runs
            (self.g_fps, "update", lambda e: post("fps", fps=self.g_fps.value)),
            (self.g_view, "update", lambda e: post("view", view=self.g_view.value)),
            (self.g_mode, "update", lambda e: post("region", mode=self.g_mode.value)),
            (self.g_radius, "update", lambda e: post("region", radius=self.g_radius.value)),
            (self.g_rings, "update", lambda e: post("region", rings=self.g_rings.value)),
            (self.g_create, "click", lambda e: post("create_handle", vertex=self.g_vertex.value,
                                                    name=self.g_name.value.strip())),
            (self.g_handle, "update", lambda e: post("select", name=handle())),
            (self.g_rename, "click", lambda e: post("rename_handle", old=None, new=self.g_name.value)),
            (self.g_color, "update", lambda e: post("color", name=None, color=tuple(int(c) for c in self.g_color.value))),
            (self.g_deselect, "click", lambda e: post("select", name=None)),
            (self.g_delete, "click", lambda e: post("delete_handle", name=None)),
            (self.g_apply, "click", self.on_apply_offset),
            (self.g_remove_kf, "click", lambda e: post("remove_keyframe", frame=None)),
            (self.g_set_influence, "click", lambda e: post("influence", frame=None, text=self.g_influence.value)),
            (self.g_undo, "click", lambda e: post("undo")),
            (self.g_redo, "click", lambda e: post("redo")),
            (self.g_propagate, "click", lambda e: post("propagate")),
            (self.g_detect, "click", lambda e: post("detect")),
            (self.g_footprint, "update", lambda e: post("show")),
            (self.g_fp_apply, "click", self.on_footprint_offset),
            (self.g_path_apply, "click", lambda e: post("apply_path")),
            (self.g_path_clear, "click", lambda e: post("clear_path")),
            (self.g_save, "click", lambda e: post("save_spec", path=self.g_spec_path.value, force=force())),
            (self.g_load, "click", lambda e: post("load_spec", path=self.g_spec_path.value)),
            (self.g_export, "click", lambda e: post("export", path=self.g_export_path.value, force=force())),
        ]
        for key, w in self.g_options.items():
            events.append((w, "update", lambda e, key=key, w=w: post("option", option=key, value=w.value)))
        for widget, kind, fn in events:
            getattr(widget, f"on_{kind}")(_user(fn))
        self.m_edited.on_click(_in_order(self.on_mesh_click))
        self.m_original.on_click(_in_order(self.on_mesh_click))
        self.m_ground.on_click(_in_order(self.on_ground_click))
        self.gizmo.on_update(_in_order(self.on_gizmo))
        self.fp_gizmo.on_update(_in_order(self.on_footprint_gizmo))
        self._build_hotkeys()

    def _build_hotkeys(self) -> None:
        """Keyboard shortcuts (viser's command palette; they do not fire while typing in a field)."""
        post = self.post  # this tab's
        keys = [
            ("Play / pause", "space", None, lambda e: post("play", on=None)),
            ("Previous frame", "arrowleft", None, lambda e: post("step", key="frame", delta=-1)),
            ("Next frame", "arrowright", None, lambda e: post("step", key="frame", delta=1)),
            ("Previous keyframe", "arrowdown", None, lambda e: post("step_keyframe", delta=-1)),
            ("Next keyframe", "arrowup", None, lambda e: post("step_keyframe", delta=1)),
            ("Frame the selection", "F", None, lambda e: post("frame_selection", client=e.client)),
            ("Deselect", "escape", None, lambda e: post("select", name=None)),
            ("Undo", "Z", "cmd/ctrl", lambda e: post("undo")),
            ("Redo", "Z", "cmd/ctrl+shift", lambda e: post("redo")),
        ]
        for label, key, mod, fn in keys:
            try:
                c = self.client.gui.add_command(label, hotkey=key, modifier=mod)
            except Exception:  # an older viser without commands: the buttons remain
                log.debug("no command palette", exc_info=True)
                return
            c.on_trigger(_user(fn))
            self.commands[label] = c

    def on_mesh_click(self, event) -> None:
        mode = self.g_click.value
        if mode == "nothing":
            return
        which = "original" if event.target is self.m_original and self.tab.view == "original" else "edited"
        self.post("pick", origin=tuple(event.ray_origin), direction=tuple(event.ray_direction), which=which,
                  mode=mode, name=self.g_name.value.strip())

    def on_ground_click(self, event) -> None:
        if self.g_sketch.value:
            self.post("ground_click", origin=tuple(event.ray_origin), direction=tuple(event.ray_direction))

    def on_gizmo(self, event) -> None:
        """A drag is start -> updates -> end from one client; poses outside a drag are ignored.

        The handle and frame are those the drag started on.  The release uses the last pose the
        client sent: viser's "end" event carries the handle's stored pose, which a server-side
        assignment could have replaced (the refresh leaves the gizmo alone during a drag, but a
        refresh already running when the drag starts may still assign it once).  One drag owns
        the gizmo: while one tab drags, another tab's gizmo events are ignored (that tab is told
        so), and its pose is put back by the refresh after the release.
        """
        if event.client is None:
            return
        if event.phase == "start":
            if self.gizmo_for is None:
                return
            if self.drag is not None and self.drag_client != event.client_id:
                return  # one drag per tab (a second pointer of the same tab)
            if not self.owner.take(self):
                self.tell(event.client, "The gizmo is being dragged in another tab; try again when it is released.")
                return
            self.drag, self.drag_client, self.drag_pose = self.gizmo_for, event.client_id, None
            if self.tab.playing:
                self.post("play", on=False)  # a drag edits the frame it started on
            return
        if self.drag is None or event.client_id != self.drag_client:
            return
        name, frame = self.drag
        final = event.phase == "end"
        if final:
            position, wxyz = self.drag_pose or (event.target.position, event.target.wxyz)
            self.drag, self.drag_client, self.drag_pose = None, None, None
            self.owner.release(self)
        else:
            position = np.array(event.target.position, float)
            wxyz = np.array(event.target.wxyz, float)
            self.drag_pose = (position, wxyz)
        t = np.asarray(position, float) - self.session.original_centroid(name, frame)
        self.post("drag", key=None if final else "drag", name=name, frame=frame, translate=t,
                  rotation=quat_wxyz_to_matrix(wxyz), final=final)

    def close(self) -> None:
        """The tab left: a drag it had in progress is released at its last pose (so the keyframe
        and its undo step are whole) and the gizmo is free for the other tabs."""
        self.closed = True
        if self.drag is not None:
            name, frame = self.drag
            pose = self.drag_pose
            self.drag, self.drag_client, self.drag_pose = None, None, None
            if pose is not None:
                t = np.asarray(pose[0], float) - self.session.original_centroid(name, frame)
                self.post("drag", name=name, frame=frame, translate=t, rotation=quat_wxyz_to_matrix(pose[1]),
                          final=True)
        self.owner.release(self)

    def on_apply_offset(self, event) -> None:
        # the texts as typed (parsed by the job: a bad number is refused on the status line);
        # the selected handle and the current frame when the job runs (after the jobs posted before)
        self.post("drag", name=None, frame=None, translate=self.g_offset.value, rotation=self.g_rotate.value,
                  final=True)

    def tell(self, client, text: str) -> None:
        try:
            client.add_notification("meshseq studio", text, auto_close_seconds=4.0, with_close_button=True)
        except Exception:  # a client gone meanwhile
            log.debug("notification failed", exc_info=True)

    def footprint_choice(self) -> tuple[str, int] | None:
        v = self.g_footprint.value
        if v == "(none)" or "#" not in v:
            return None
        h, i = v.rsplit("#", 1)
        return h, int(i.split()[0])

    def on_footprint_offset(self, event) -> None:
        ch = self.footprint_choice()
        if ch is not None:
            self.post("move_footprint", handle=ch[0], index=ch[1], translate=self.g_fp_offset.value)

    def on_footprint_gizmo(self, event) -> None:
        # Only the release moves the footprint, to the last pose the client sent (as for the
        # handle gizmo: the stored pose of the "end" event may have been assigned server-side).
        if event.client is None:
            return
        if event.phase == "start":
            self.fp_drag, self.fp_drag_position = self.footprint_choice(), None
            return
        if self.fp_drag is None:
            return
        if event.phase != "end":
            self.fp_drag_position = np.array(event.target.position, float)
            return
        ch, self.fp_drag = self.fp_drag, None
        position = self.fp_drag_position if self.fp_drag_position is not None else event.target.position
        self.fp_drag_position = None
        t = np.asarray(position, float) - self.session.footprints[ch[0]][ch[1]].position
        self.post("move_footprint", handle=ch[0], index=ch[1], translate=t)

    # -- refresh (runs on the worker) ------------------------------------------
    def refresh_text(self) -> None:
        """The status line, timeline, handle list and keyframe marks."""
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
        if marks != self.marks_shown and _build_slider_marks is not None:
            self.marks_shown = marks
            self.g_frame._marks = _build_slider_marks(marks or None)

    def refresh(self, full: bool = False) -> None:
        """Everything: meshes (positions only), markers, gizmos, path, and the panel's mirrors of the state."""
        s = self.session
        st = s.state
        k = st.frame
        with self.client.atomic():
            self._refresh_meshes(k)
            self._refresh_handles(k, full)
            self._refresh_footprints(full)
            self._refresh_path()
            # GUI mirrors of the state (server-side assignments do not post jobs)
            if self.g_frame.value != k:
                self.g_frame.value = k
            if self.g_view.value != st.view:
                self.g_view.value = st.view
            names = ("(none)", *st.handles)  # "(none)" stays a choice: a tab with nothing selected shows it
            if tuple(self.g_handle.options) != names:
                self.g_handle.options = names
            want = st.selected or "(none)"
            if self.g_handle.value != want:
                self.g_handle.value = want
            if st.selected is not None and tuple(self.g_color.value) != tuple(st.handles[st.selected].color):
                self.g_color.value = tuple(st.handles[st.selected].color)
            if self.g_options:
                for key, value in s.options.items():
                    w = self.g_options.get(key)
                    if w is not None and w.value != option_text(value):
                        w.value = option_text(value)
            self.refresh_text()

    def refresh_drag(self) -> None:
        """After a pose of a gizmo drag: the edited mesh's positions and the handle markers only
        (the gizmo belongs to the dragging tab, nothing else changed), plus the status line
        when its text changed (the first pose of a keyframe, a deferred solve)."""
        s = self.session
        st = s.state
        if st.view == "original" or self.h_points is None or self.drag is None:
            self.refresh()
            return
        V = s.display_vertices(st.frame, "edited")
        ids = np.concatenate([h.ids for h in st.handles.values()])
        with self.client.atomic():
            self.m_edited.vertices = V
            if self.h_points.points.shape[0] == ids.size:
                self.h_points.points = V[ids].astype(np.float32)
            self.refresh_text()

    def refresh_follow(self, frame: int) -> None:
        """After a pose of another tab's gizmo drag at ``frame``: when this tab shows that frame
        edited (or overlaid), its edited mesh, handle markers and gizmo follow; otherwise only its
        texts change (nothing is sent for a frame it does not show)."""
        s = self.session
        st = s.state
        if st.frame != int(frame) or st.view == "original" or self.h_points is None or not st.handles:
            self.refresh_text()
            return
        V = s.display_vertices(st.frame, "edited")
        ids = np.concatenate([h.ids for h in st.handles.values()])
        with self.client.atomic():
            self.m_edited.vertices = V
            if self.h_points.points.shape[0] == ids.size:
                self.h_points.points = V[ids].astype(np.float32)
            if self.drag is None and st.selected in st.handles:
                self.gizmo.position = tuple(s.handle_centroid(st.selected, st.frame))
            self.refresh_text()

    def _refresh_meshes(self, k: int) -> None:
        s = self.session
        view = s.state.view
        if view == "original":
            self.m_edited.visible = False
            self.m_original.vertices = s.display_vertices(k, "original")
            self.m_original.opacity = None
            self.m_original.visible = True
            return
        self.m_edited.vertices = s.display_vertices(k, "edited")
        self.m_edited.visible = True
        if view == "overlay":
            self.m_original.vertices = s.display_vertices(k, "original")
            self.m_original.opacity = 0.35
            self.m_original.visible = True
        else:
            self.m_original.visible = False

    def _refresh_handles(self, k: int, full: bool) -> None:
        """Handle markers (one colour per handle) and the gizmo on the selected handle."""
        s = self.session
        st = s.state
        V = s.display_vertices(k, "original" if st.view == "original" else "edited")
        if st.handles:
            ids = np.concatenate([h.ids for h in st.handles.values()])
            if full or self.h_points is None or self.h_points.points.shape[0] != ids.size:
                cols = np.concatenate([np.tile(h.color, (h.ids.size, 1)) for h in st.handles.values()])
                if self.h_points is not None:
                    self.h_points.remove()
                self.h_points = self.client.scene.add_point_cloud(
                    "/handles", points=V[ids].astype(np.float32), colors=cols.astype(np.uint8),
                    point_size=self.point_size, point_shape="circle", precision="float32")
            else:
                self.h_points.points = V[ids].astype(np.float32)
        elif self.h_points is not None:
            self.h_points.remove()
            self.h_points = None
        if st.selected is not None and st.selected in st.handles:
            self.gizmo_for = (st.selected, k)
            if self.drag is None:  # during a drag the client owns the gizmo's pose
                self.gizmo.position = tuple(s.handle_centroid(st.selected, k))
                e = st.edit_at(k, st.selected)
                self.gizmo.wxyz = tuple(matrix_to_quat_wxyz(e.rotation)) \
                    if e is not None and e.rotation is not None else (1.0, 0.0, 0.0, 0.0)
            self.gizmo.visible = True
        else:
            self.gizmo_for = None
            self.gizmo.visible = False

    def _refresh_footprints(self, full: bool) -> None:
        s = self.session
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
        ch = self.footprint_choice()
        cols = np.array([FOOTPRINT_SELECTED if (h, i) == ch else FOOTPRINT_COLOR for h, i in fps], np.uint8)
        if full or self.fp_points is None or self.fp_points.points.shape[0] != len(P):
            if self.fp_points is not None:
                self.fp_points.remove()
            self.fp_points = self.client.scene.add_point_cloud(
                "/footprints", points=P, colors=cols, point_size=2 * self.point_size, point_shape="square",
                precision="float32")
        else:
            self.fp_points.points = P
            self.fp_points.colors = cols
        if ch is not None and ch[0] in s.footprints:
            if self.fp_drag is None:  # during a drag the client owns the gizmo's pose
                self.fp_gizmo.position = tuple(s.footprint_position(*ch))
            self.fp_gizmo.visible = True
        else:
            self.fp_gizmo.visible = False

    def _refresh_path(self) -> None:
        pts = list(self.session.path or self.session.state.path_points)
        if len(pts) >= 2:
            P = np.asarray(pts, np.float32)
            seg = np.stack([P[:-1], P[1:]], axis=1)
            if self.path_line is not None:
                self.path_line.remove()
            self.path_line = self.client.scene.add_line_segments("/path", seg, colors=PATH_COLOR, thickness=3.0,
                                                                 thickness_units="screen")
        elif self.path_line is not None:
            self.path_line.remove()
            self.path_line = None

    def point_camera(self, client) -> None:
        """Aim one tab's camera at the selected handle, keeping its viewing direction (F)."""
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
