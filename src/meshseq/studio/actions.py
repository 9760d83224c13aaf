"""The studio's actions: one table from a job's name to what it does.

A job is ``(action, kw)``, posted by a widget of :class:`~meshseq.studio.view.StudioView` and
run on the studio's worker.  Each entry of :data:`ACTIONS` names the function that runs it
(``run(app, kw)``: it calls :class:`~meshseq.studio.session.EditSession` methods; texts typed in
the panel are parsed here, so a bad number is refused on the status line), the undo step it
makes (``label``; ``None``: it does not change the edit) and what the view redraws afterwards
(``refresh``: ``"scene"``, ``"full"`` = the markers rebuilt as well, or ``"text"`` = the panel's
texts only).  ``run`` gets the job's tab (:class:`~meshseq.studio.state.TabState`) as an
argument: "the current frame", "the selected handle" and the status line an action reads or
writes are that tab's, read when the job runs.  (The session's own methods, a handle created
becoming the selection say, act on the tab the worker binds for the job: the same one.)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from scipy.spatial.transform import Rotation

from ..core.errors import UsageError
from ..spec.models import SolverSpec
from .regions import ray_plane
from .safety import parse_number, parse_vector
from .view import DEFAULT_CHOICE, option_choices

if TYPE_CHECKING:  # pragma: no cover
    from .app import Studio
    from .state import TabState

__all__ = ["ACTIONS", "Action"]

Refresh = Literal["scene", "full", "text"]


@dataclass(frozen=True)
class Action:
    """What one job name does: ``run(app, tab, kw)``, its undo step's ``label`` and the ``refresh`` after it."""

    run: Callable[[Studio, TabState, dict], None]
    label: str | None = None
    refresh: Refresh = "scene"


def _handle_name(tab: TabState, name: str | None, what: str) -> str:
    """``name``, or the handle the tab has selected when the job runs."""
    name = name or tab.selected
    if name is None:
        raise UsageError(f"{what}: no handle selected (create or select a handle first)")
    return name


def _frame_of(tab: TabState, kw: dict) -> int:
    return tab.frame if kw.get("frame") is None else int(kw["frame"])


def _nothing(app: Studio, tab: TabState, kw: dict) -> None:
    """A redraw only (a tick of playback, a footprint chosen in the dropdown)."""


def _solver_ready(app: Studio, tab: TabState, kw: dict) -> None:
    s = app.session
    done = s.solve_unsolved()
    for t in app.tabs.all():  # every tab standing at a keyframe gets its solve
        with app.tabs.bind(t):
            app.show_keyframe(t)
    secs = kw.get("seconds")
    tab.status = ("solver ready" + (f" in {secs:.1f} s" if secs is not None else "")
                      + (f"; solved keyframe(s) {', '.join(map(str, done))}" if done else ""))


def _frame(app: Studio, tab: TabState, kw: dict) -> None:
    tab.set_frame(kw["frame"])
    app.show_keyframe(tab)


def _step(app: Studio, tab: TabState, kw: dict) -> None:
    tab.set_frame(int(np.clip(tab.frame + int(kw["delta"]), 0, tab.n_frames - 1)))
    app.show_keyframe(tab)


def _step_keyframe(app: Studio, tab: TabState, kw: dict) -> None:
    forward = kw["delta"] > 0
    nxt = [k for k in app.session.state.keyframe_frames() if (k > tab.frame if forward else k < tab.frame)]
    if not nxt:
        tab.status = f"no keyframe {'after' if forward else 'before'} frame {tab.frame}"
        return
    tab.set_frame(nxt[0] if forward else nxt[-1])
    app.show_keyframe(tab)


def _goto_keyframe(app: Studio, tab: TabState, kw: dict) -> None:
    first = str(kw.get("label") or "").split(" ")[0]
    if first.isdigit():
        tab.set_frame(int(first))
        app.show_keyframe(tab)


def _create_handle(app: Studio, tab: TabState, kw: dict) -> None:
    s = app.session
    v = parse_number(kw["vertex"], "vertex id", 0, s.seq.n_vertices - 1, integer=True)
    s.create_handle(v, name=kw.get("name") or None)


def _delete_handle(app: Studio, tab: TabState, kw: dict) -> None:
    app.session.delete_handle(_handle_name(tab, kw.get("name"), "delete handle"))


def _rename_handle(app: Studio, tab: TabState, kw: dict) -> None:
    app.session.rename_handle(_handle_name(tab, kw.get("old"), "rename handle"), kw["new"])


def _select(app: Studio, tab: TabState, kw: dict) -> None:
    app.session.state.select(kw["name"], tab=tab)
    if kw["name"] is None:
        tab.status = "no handle selected"


def _color(app: Studio, tab: TabState, kw: dict) -> None:
    name = kw.get("name") or tab.selected
    if name is not None:  # a colour picked with no handle selected changes nothing
        app.session.state.set_color(name, kw["color"])


def _region(app: Studio, tab: TabState, kw: dict) -> None:
    radius = None if kw.get("radius") is None else parse_number(kw["radius"], "radius", 1e-12)
    rings = None if kw.get("rings") is None else parse_number(kw["rings"], "rings", 0, 1000, integer=True)
    tab.set_region(mode=kw.get("mode"), radius=radius, rings=rings)


def _drag(app: Studio, tab: TabState, kw: dict) -> None:
    s = app.session
    t, R = kw["translate"], kw.get("rotation")
    if isinstance(t, str):  # typed in the panel
        t = np.asarray(parse_vector(t, "offset", bound=1e3 * s.seq.diagonal))
    if isinstance(R, str):
        R = Rotation.from_euler("xyz", parse_vector(R, "rotate (degrees)", bound=1e6), degrees=True).as_matrix()
    s.drag(_handle_name(tab, kw.get("name"), "apply offset"), _frame_of(tab, kw), t, R,
           final=kw.get("final", False), wait=False)


def _remove_keyframe(app: Studio, tab: TabState, kw: dict) -> None:
    app.session.remove_keyframe(_frame_of(tab, kw))


def _influence(app: Studio, tab: TabState, kw: dict) -> None:
    st = app.session.state
    frame = _frame_of(tab, kw)
    text = str(kw.get("text") or "").strip()
    iv = None if not text else parse_vector(text, "influence (first last)", n=2)
    st.set_influence(frame, None if iv is None else (int(iv[0]), int(iv[1])))
    tab.status = f"keyframe {frame}: " + (f"acts on frames {int(iv[0])}–{int(iv[1])}" if iv else "no influence limit")


def _option(app: Studio, tab: TabState, kw: dict) -> None:
    """A ``[solver]`` option from its panel widget: a choice, or a number typed in."""
    key, value = kw["option"], kw["value"]
    if option_choices(key) is not None:
        value = None if value == DEFAULT_CHOICE else value
    elif isinstance(value, str):
        integer = SolverSpec.model_fields[key].annotation is int
        value = parse_number(value, key, 0, None, integer=integer)
    app.session.set_option(key, value)
    app.show_keyframe(tab)


def _undo(app: Studio, tab: TabState, kw: dict) -> None:
    label = app.session.undo()
    app.drag_checkpoint = False
    app.show_keyframe(tab)
    tab.status = f"undid {label}"  # what every tab is told (not the keyframe's re-solve)


def _redo(app: Studio, tab: TabState, kw: dict) -> None:
    label = app.session.redo()
    app.drag_checkpoint = False
    app.show_keyframe(tab)
    tab.status = f"redid {label}"


def _propagate(app: Studio, tab: TabState, kw: dict) -> None:
    app.propagate(tab)


def _detect(app: Studio, tab: TabState, kw: dict) -> None:
    app.session.detect_footprints()


def _move_footprint(app: Studio, tab: TabState, kw: dict) -> None:
    s = app.session
    t = kw["translate"]
    if isinstance(t, str):
        t = np.asarray(parse_vector(t, "footprint offset", bound=1e3 * s.seq.diagonal))
    s.move_footprint(kw["handle"], kw["index"], t)


def _pick(app: Studio, tab: TabState, kw: dict) -> None:
    s = app.session
    st = s.state
    v = s.pick(kw["origin"], kw["direction"], which=kw.get("which", "edited"))
    if v is None:
        tab.status = "the click missed the mesh"
    elif kw.get("mode", "create handle") == "create handle":
        s.create_handle(v, name=kw.get("name") or None)
    else:
        owner = next((h.name for h in st.handles.values() if v in h.ids), None)
        st.select(owner, tab=tab)
        tab.status = f"vertex {v}" + (f" (handle {owner!r})" if owner else " (in no handle; nothing selected)")


def _ground_click(app: Studio, tab: TabState, kw: dict) -> None:
    st = app.session.state
    p = ray_plane(kw["origin"], kw["direction"], *app.ground)
    if p is None:
        tab.status = "the click missed the ground"
    else:
        st.add_path_point(p)
        tab.status = f"path: {len(st.path_points)} point(s) sketched"


def _apply_path(app: Studio, tab: TabState, kw: dict) -> None:
    app.session.set_path(app.session.state.path_points)


def _clear_path(app: Studio, tab: TabState, kw: dict) -> None:
    app.session.clear_path()


def _write(app: Studio, tab: TabState, kw: dict, what: str, button: str, write) -> None:
    """Save spec / Export: a file in the work folder, replaced only when "Replace existing" is ticked."""
    p = app.writable(kw, what, button)
    write(p, force=True)
    tab.status = f"{'saved spec' if button == 'Save spec' else 'exported'} {app.shown(p)}"
    app.replaced(kw, tab)


def _save_spec(app: Studio, tab: TabState, kw: dict) -> None:
    _write(app, tab, kw, "spec file", "Save spec", app.session.save_spec)


def _load_spec(app: Studio, tab: TabState, kw: dict) -> None:
    s = app.session
    p = app.path(kw["path"], "spec file")
    if not p.is_file():
        raise UsageError(f"spec file: {app.shown(p)} does not exist in the work folder")
    s.load_spec(p)
    tab.status = (f"loaded spec {app.shown(p)}: {len(s.state.handles)} handle(s), "
                      f"{len(s.state.keyframes)} keyframe(s)")


def _export(app: Studio, tab: TabState, kw: dict) -> None:
    _write(app, tab, kw, "export file", "Export", app.session.export)


def _play(app: Studio, tab: TabState, kw: dict) -> None:
    on = not tab.playing if kw.get("on") is None else bool(kw["on"])
    tab.play(on)
    if on and kw.get("view"):
        tab.set_view(kw["view"])


def _view(app: Studio, tab: TabState, kw: dict) -> None:
    tab.set_view(kw["view"])


def _fps(app: Studio, tab: TabState, kw: dict) -> None:
    tab.set_fps(parse_number(kw["fps"], "FPS", 0.5, 240))


def _frame_selection(app: Studio, tab: TabState, kw: dict) -> None:
    v = app.view_of(tab)
    if v is not None:
        v.point_camera(kw.get("client"))


#: job name -> what it does; a job with a ``label`` is one undo step, and a failed one changes nothing
ACTIONS: dict[str, Action] = {
    "show": Action(_nothing),
    "status": Action(_nothing, refresh="text"),
    "solver_ready": Action(_solver_ready),
    "frame": Action(_frame),
    "step": Action(_step),
    "step_keyframe": Action(_step_keyframe),
    "goto_keyframe": Action(_goto_keyframe),
    "create_handle": Action(_create_handle, "create handle", "full"),
    "delete_handle": Action(_delete_handle, "delete handle", "full"),
    "rename_handle": Action(_rename_handle, "rename handle", "full"),
    "select": Action(_select),
    "color": Action(_color, "colour", "full"),
    "region": Action(_region),
    "drag": Action(_drag, "move handle"),
    "remove_keyframe": Action(_remove_keyframe, "remove keyframe"),
    "influence": Action(_influence, "influence"),
    "option": Action(_option, "solver option", "full"),
    "undo": Action(_undo, refresh="full"),
    "redo": Action(_redo, refresh="full"),
    "propagate": Action(_propagate),
    "detect": Action(_detect, "detect footprints", "full"),
    "move_footprint": Action(_move_footprint, "move footprint"),
    "pick": Action(_pick, "create handle", "full"),  # an undo step only when the click creates a handle
    "ground_click": Action(_ground_click),
    "apply_path": Action(_apply_path, "apply path"),
    "clear_path": Action(_clear_path, "clear path"),
    "save_spec": Action(_save_spec),
    "load_spec": Action(_load_spec, "load spec", "full"),
    "export": Action(_export),
    "play": Action(_play),
    "view": Action(_view),
    "fps": Action(_fps),
    "frame_selection": Action(_frame_selection),
}
