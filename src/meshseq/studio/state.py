"""The studio's state model: plain Python, no viewer and no solver.

UI callbacks only change this state (or post a job that does); the work
(solving, propagating, saving) happens in :mod:`meshseq.studio.session`.
Everything here is testable without a browser.

Two kinds of state live here.  The *document* (:class:`StudioState`: handles, keyframes,
influence intervals, footprints, the sketched path, the version) is one per studio and shared
by every browser tab.  The *view* (:class:`TabState`: current frame, playback, view mode,
selected handle, region settings, status line) is one per tab; :class:`Tabs` holds them, and
:class:`StudioState`'s ``frame``, ``selected``, ``status`` … read and write the tab *bound* on
the calling thread (:meth:`Tabs.bind`; the studio's worker binds the tab whose job it runs),
else the default tab (the oldest open one; the script tab when none is open).
"""

from __future__ import annotations

import contextlib
import itertools
import threading
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..core.errors import UsageError
from .safety import md_escape

__all__ = ["PALETTE", "Handle", "HandleEdit", "RegionMode", "StudioState", "TabState", "Tabs", "ViewMode"]

ViewMode = Literal["original", "edited", "overlay"]
RegionMode = Literal["sphere", "rings"]
VIEW_MODES = ("original", "edited", "overlay")
REGION_MODES = ("sphere", "rings")

#: handle colours, cycled (RGB 0-255)
PALETTE = [
    (230, 60, 60),
    (60, 170, 75),
    (245, 160, 30),
    (145, 80, 200),
    (30, 160, 200),
    (210, 80, 160),
    (120, 120, 40),
    (0, 110, 110),
]


@dataclass
class Handle:
    """A named set of vertices moved together.

    Attributes
    ----------
    name : str
    ids : (k,) int64
        Sorted vertex indices.
    color : tuple of 3 int
        RGB, 0-255.
    """

    name: str
    ids: np.ndarray
    color: tuple[int, int, int]


@dataclass
class HandleEdit:
    """What one handle does at one keyframe.

    Attributes
    ----------
    translate : (3,) float64
        Offset of the handle's centroid from where the original has it at that frame.
    rotation : (3, 3) float64 or None
        Rotation about the centroid; ``None`` lets the solver find it.
    """

    translate: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray | None = None

    def is_identity(self) -> bool:
        return not np.any(self.translate) and self.rotation is None


def _check_name(name) -> str:
    if not isinstance(name, str) or not name.strip():
        raise UsageError(f"handle name: expected a non-empty string, got {name!r}")
    name = name.strip()
    if any(c in name for c in '"\n\r\t'):
        raise UsageError(f"handle name: expected no quotes or line breaks, got {name!r}")
    return name


class TabState:
    """What one browser tab looks at: not part of the edit, never saved, never undone.

    Parameters
    ----------
    n_frames : int
    fps : float
    key : hashable, optional
        The tab's id (viser's client id); None for the script tab.

    Attributes
    ----------
    frame, playing, fps, view, selected, region_mode, radius, rings, status
        The current frame, playback (and its rate), view mode, selected handle, how a
        click grows a handle, and the status line of this tab.
    """

    _serial = itertools.count(1)

    def __init__(self, n_frames: int, fps: float = 30.0, key=None):
        self.key = key
        self.serial = next(TabState._serial)  # distinct even when viser reuses a client id
        self.n_frames = int(n_frames)
        self.frame = 0
        self.playing = False
        self.fps = float(fps)
        self.view: ViewMode = "edited"
        self.selected: str | None = None
        self.region_mode: RegionMode = "sphere"
        self.radius = 0.05
        self.rings = 2
        self.status = "ready"
        self._play_clock = 0.0

    def fresh(self, key) -> TabState:
        """A new tab's view: frame 0, edited, nothing selected, playback stopped, this tab's
        rate and region settings (the studio's defaults)."""
        t = TabState(self.n_frames, self.fps, key)
        t.region_mode, t.radius, t.rings = self.region_mode, self.radius, self.rings
        return t

    def copy(self, key) -> TabState:
        """Another tab's view, the same as this one (the first tab takes over the script's)."""
        t = TabState(self.n_frames, self.fps, key)
        for a in ("frame", "playing", "view", "selected", "region_mode", "radius", "rings", "status"):
            setattr(t, a, getattr(self, a))
        return t

    # -- frames and playback ----------------------------------------------
    def set_frame(self, k) -> int:
        """Go to frame ``k`` (an integer in ``0..n_frames-1``)."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer, float)) or k != int(k):
            raise UsageError(f"frame: expected an integer, got {k!r}")
        k = int(k)
        if not 0 <= k < self.n_frames:
            raise UsageError(f"frame: expected 0..{self.n_frames - 1}, got {k}")
        self.frame = k
        return k

    def set_fps(self, fps) -> None:
        fps = float(fps)
        if not np.isfinite(fps) or fps <= 0:
            raise UsageError(f"fps: expected a positive number, got {fps!r}")
        self.fps = fps

    def play(self, on: bool = True) -> None:
        self.playing = bool(on)
        self._play_clock = 0.0

    def tick(self, dt: float) -> bool:
        """Advance playback by ``dt`` seconds (looping); True when the frame changed."""
        if not self.playing or self.n_frames < 2:
            return False
        self._play_clock += float(dt)
        steps = int(self._play_clock * self.fps)
        if steps <= 0:
            return False
        self._play_clock -= steps / self.fps
        self.frame = (self.frame + steps) % self.n_frames
        return True

    def set_view(self, view: str) -> None:
        if view not in VIEW_MODES:
            raise UsageError(f"view: expected one of {', '.join(VIEW_MODES)}, got {view!r}")
        self.view = view  # type: ignore[assignment]

    def set_region(self, mode: str | None = None, radius: float | None = None, rings: int | None = None) -> None:
        if mode is not None:
            if mode not in REGION_MODES:
                raise UsageError(f"region mode: expected 'sphere' or 'rings', got {mode!r}")
            self.region_mode = mode  # type: ignore[assignment]
        if radius is not None:
            radius = float(radius)
            if not np.isfinite(radius) or radius <= 0:
                raise UsageError(f"radius: expected a positive number, got {radius!r}")
            self.radius = radius
        if rings is not None:
            if int(rings) != rings or rings < 0:
                raise UsageError(f"rings: expected a non-negative integer, got {rings!r}")
            self.rings = int(rings)


class Tabs:
    """The views of one studio: the script tab (scripts, tests, the command line) and one
    :class:`TabState` per open browser tab.

    The *current* tab of a thread is the one :meth:`bind` set on it, else :attr:`default`:
    the oldest open tab, or the script tab when no tab is open.
    """

    def __init__(self, n_frames: int, fps: float = 30.0):
        self.script = TabState(n_frames, fps, None)
        self._open: dict = {}  # key -> TabState, oldest first
        self._lock = threading.Lock()
        self._local = threading.local()

    def open(self, key) -> TabState:
        """A tab for a new client: the first one takes over the script tab's view (what the command
        line or a script set up before the browser came), later ones start fresh."""
        with self._lock:
            if key in self._open:
                return self._open[key]
            t = self.script.copy(key) if not self._open else self.script.fresh(key)
            self._open[key] = t
            return t

    def close(self, key) -> TabState | None:
        """Forget the tab of a client that left (its state goes with it)."""
        with self._lock:
            return self._open.pop(key, None)

    def get(self, key) -> TabState | None:
        with self._lock:
            return self._open.get(key)

    def open_tabs(self) -> list[TabState]:
        with self._lock:
            return list(self._open.values())

    def all(self) -> list[TabState]:
        """The script tab and every open tab."""
        return [self.script, *self.open_tabs()]

    def __len__(self) -> int:
        with self._lock:
            return len(self._open)

    @property
    def default(self) -> TabState:
        with self._lock:
            return next(iter(self._open.values()), self.script)

    @property
    def current(self) -> TabState:
        t = getattr(self._local, "tab", None)
        return t if t is not None else self.default

    @contextlib.contextmanager
    def bind(self, tab: TabState | None):
        """Make ``tab`` the current tab of this thread for the block (None: keep the current one)."""
        prev = getattr(self._local, "tab", None)
        if tab is not None:
            self._local.tab = tab
        try:
            yield self.current
        finally:
            self._local.tab = prev


def _tab_attr(name: str, doc: str):
    """A :class:`StudioState` attribute that is the current tab's (see :class:`Tabs`)."""
    return property(lambda self: getattr(self.tabs.current, name),
                    lambda self, v: setattr(self.tabs.current, name, v), doc=doc)


class StudioState:
    """The edit (handles, keyframes, influence, footprints, sketched path) and, through
    :attr:`tabs`, the view of the current tab.

    Parameters
    ----------
    n_frames : int
        Frames of the sequence being edited.
    n_vertices : int
    fps : float
        Playback rate (the sequence's own by default).
    tabs : Tabs, optional
        The views to share (a state rebuilt by Load spec keeps the tabs of the one it replaces).

    Notes
    -----
    ``version`` increases on every change that alters the edit (handles,
    keyframes); :attr:`result_stale` compares it with the version the last
    propagated result was computed at.  ``frame``, ``playing``, ``fps``, ``view``,
    ``selected``, ``region_mode``, ``radius``, ``rings`` and ``status`` are the current
    tab's (:class:`TabState`).
    """

    frame = _tab_attr("frame", "The current tab's frame.")
    playing = _tab_attr("playing", "Whether the current tab plays.")
    fps = _tab_attr("fps", "The current tab's playback rate.")
    view = _tab_attr("view", "The current tab's view mode.")
    selected = _tab_attr("selected", "The current tab's selected handle (None: none).")
    region_mode = _tab_attr("region_mode", "How a click in the current tab grows a handle.")
    radius = _tab_attr("radius", "The current tab's sphere radius.")
    rings = _tab_attr("rings", "The current tab's ring count.")
    status = _tab_attr("status", "The current tab's status line.")
    _play_clock = _tab_attr("_play_clock", "The current tab's playback clock.")

    def __init__(self, n_frames: int, n_vertices: int, fps: float = 30.0, tabs: Tabs | None = None):
        self.n_frames = int(n_frames)
        self.n_vertices = int(n_vertices)
        self.tabs = tabs if tabs is not None else Tabs(n_frames, fps)
        self.pin_others = True
        self.handles: dict[str, Handle] = {}
        self.keyframes: dict[int, dict[str, HandleEdit]] = {}
        self.influence: dict[int, tuple[int, int]] = {}  # keyframe -> (first, last) frames it acts on
        self.footprints: list = []
        self.selected_footprint: int | None = None
        self.path_points: list[np.ndarray] = []
        self.sketching = False
        self.progress = 0.0
        self.version = 0
        self.result_version: int | None = None
        self._color_next = 0

    @property
    def tab(self) -> TabState:
        """The current tab (see :class:`Tabs`)."""
        return self.tabs.current

    # -- frames and playback (the current tab's) -----------------------------
    def set_frame(self, k) -> int:
        """Go to frame ``k`` (an integer in ``0..n_frames-1``)."""
        return self.tab.set_frame(k)

    def set_fps(self, fps) -> None:
        self.tab.set_fps(fps)

    def play(self, on: bool = True) -> None:
        self.tab.play(on)

    def tick(self, dt: float) -> bool:
        """Advance the current tab's playback by ``dt`` seconds (looping); True when the frame changed."""
        return self.tab.tick(dt)

    def set_view(self, view: str) -> None:
        self.tab.set_view(view)

    def set_region(self, mode: str | None = None, radius: float | None = None, rings: int | None = None) -> None:
        self.tab.set_region(mode=mode, radius=radius, rings=rings)

    def tell_others(self, text: str) -> None:
        """Put ``text`` on the status line of every tab but the current one (an edit they share)."""
        me = self.tab
        for t in self.tabs.all():
            if t is not me:
                t.status = text

    def fix_selections(self, before: dict[str, np.ndarray]) -> None:
        """After the handles changed wholesale (undo, redo): a tab whose selected handle is gone
        selects the handle with the same vertices (a rename undone), else nothing.

        ``before`` maps the handle names before the change to their vertex ids."""
        for t in self.tabs.all():
            if t.selected is None or t.selected in self.handles:
                continue
            ids = before.get(t.selected)
            t.selected = next((h.name for h in self.handles.values()
                               if ids is not None and np.array_equal(h.ids, ids)), None)

    # -- handles -----------------------------------------------------------
    def next_name(self) -> str:
        i = 1
        while f"handle_{i}" in self.handles:
            i += 1
        return f"handle_{i}"

    def next_color(self) -> tuple[int, int, int]:
        c = PALETTE[self._color_next % len(PALETTE)]
        self._color_next += 1
        return c

    def add_handle(self, ids, name: str | None = None, color=None) -> Handle:
        """Add a handle over vertices ``ids``; it becomes the selection.

        Raises
        ------
        UsageError
            Empty or out-of-range ids, or a name already used.
        """
        name = self.next_name() if name is None else _check_name(name)
        if name in self.handles:
            raise UsageError(f"handle name: {name!r} is already used")
        a = np.unique(np.asarray(ids).ravel())
        if a.size == 0:
            raise UsageError(f"handle {name!r}: expected at least one vertex, got none")
        if a.dtype.kind not in "iu":
            raise UsageError(f"handle {name!r}: expected integer vertex ids, got dtype {a.dtype}")
        a = a.astype(np.int64)
        if a[0] < 0 or a[-1] >= self.n_vertices:
            raise UsageError(f"handle {name!r}: vertex ids must be in 0..{self.n_vertices - 1}")
        for other in self.handles.values():
            shared = np.intersect1d(other.ids, a)
            if shared.size:
                raise UsageError(
                    f"handle {name!r}: overlaps handle {other.name!r} in {shared.size} vertices "
                    f"(vertex {int(shared[0])}); handles must be disjoint"
                )
        color = self.next_color() if color is None else tuple(int(c) for c in color)
        h = Handle(name, a, color)  # type: ignore[arg-type]
        self.handles[name] = h
        self.selected = name
        self.version += 1
        return h

    def remove_handle(self, name: str) -> None:
        """Delete a handle and its edits at every keyframe (keyframes left empty go too)."""
        self._need_handle(name)
        del self.handles[name]
        for k in list(self.keyframes):
            self.keyframes[k].pop(name, None)
            if not self.keyframes[k]:
                del self.keyframes[k]
                self.influence.pop(k, None)
        for t in self.tabs.all():  # every tab that had it selected moves on
            if t.selected == name:
                t.selected = next(iter(self.handles), None)
        self.version += 1

    def rename_handle(self, old: str, new: str) -> None:
        self._need_handle(old)
        new = _check_name(new)
        if new == old:
            return
        if new in self.handles:
            raise UsageError(f"handle name: {new!r} is already used")
        h = self.handles.pop(old)
        h.name = new
        self.handles[new] = h
        for edits in self.keyframes.values():
            if old in edits:
                edits[new] = edits.pop(old)
        for t in self.tabs.all():
            if t.selected == old:
                t.selected = new
        self.version += 1

    def set_color(self, name: str, color) -> None:
        """Give handle ``name`` an RGB colour (three integers 0-255)."""
        h = self._need_handle(name)
        c = tuple(int(x) for x in color)
        if len(c) != 3 or not all(0 <= x <= 255 for x in c):
            raise UsageError(f"colour: expected 3 integers 0..255, got {color!r}")
        h.color = c  # type: ignore[assignment]

    def select(self, name: str | None, tab: TabState | None = None) -> None:
        """Select handle ``name`` (None: nothing) in ``tab`` (the current tab without it)."""
        if name is not None:
            self._need_handle(name)
        (tab if tab is not None else self.tab).selected = name

    def _need_handle(self, name) -> Handle:
        if name not in self.handles:
            have = ", ".join(self.handles) or "none"
            raise UsageError(f"handle: no handle named {name!r} (have: {have})")
        return self.handles[name]

    # -- keyframes ---------------------------------------------------------
    def set_target(self, frame: int, name: str, translate, rotation=None) -> dict[str, HandleEdit]:
        """Set what handle ``name`` does at ``frame``, making it a keyframe.

        When the frame becomes a keyframe and :attr:`pin_others` is on, the
        other handles are pinned where the original has them (zero offset).

        Returns
        -------
        dict of str to HandleEdit
            All edits at that keyframe.
        """
        self._need_handle(name)
        frame = int(frame)
        if not 0 <= frame < self.n_frames:
            raise UsageError(f"keyframe: expected a frame in 0..{self.n_frames - 1}, got {frame}")
        t = np.asarray(translate, float).reshape(-1)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise UsageError(f"translate: expected 3 finite numbers, got {translate!r}")
        R = None
        if rotation is not None:
            R = np.asarray(rotation, float)
            if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
                raise UsageError("rotation: expected a proper 3x3 rotation matrix")
        if frame not in self.keyframes:
            edits: dict[str, HandleEdit] = {}
            if self.pin_others:
                for other in self.handles:
                    if other != name:
                        edits[other] = HandleEdit()
            self.keyframes[frame] = edits
        self.keyframes[frame][name] = HandleEdit(t.copy(), R)
        self.version += 1
        return self.keyframes[frame]

    def _require_keyframe(self, frame: int, what: str) -> int:
        """``frame`` as an int; a :class:`UsageError` naming the keyframes when it is not one."""
        frame = int(frame)
        if frame not in self.keyframes:
            have = ", ".join(map(str, sorted(self.keyframes))) or "none"
            raise UsageError(f"{what}: frame {frame} is not a keyframe (keyframes: {have})")
        return frame

    def remove_keyframe(self, frame: int) -> None:
        frame = self._require_keyframe(frame, "keyframe")
        del self.keyframes[frame]
        self.influence.pop(frame, None)
        self.version += 1

    def set_influence(self, frame: int, interval) -> None:
        """Limit keyframe ``frame`` to the frames ``(first, last)`` (inclusive); None: no limit."""
        frame = self._require_keyframe(frame, "influence")
        if interval is None:
            self.influence.pop(frame, None)
        else:
            a, b = (int(x) for x in interval)
            if not 0 <= a <= frame <= b < self.n_frames:
                raise UsageError(f"influence: expected first <= {frame} <= last within 0..{self.n_frames - 1}, "
                                 f"got {a} {b}")
            self.influence[frame] = (a, b)
        self.version += 1

    def keyframe_frames(self) -> list[int]:
        return sorted(self.keyframes)

    def edit_at(self, frame: int, name: str) -> HandleEdit | None:
        return self.keyframes.get(int(frame), {}).get(name)

    # -- result ------------------------------------------------------------
    def mark_propagated(self) -> None:
        self.result_version = self.version

    @property
    def result_stale(self) -> bool:
        return self.result_version != self.version

    # -- path sketch -------------------------------------------------------
    def add_path_point(self, p) -> None:
        p = np.asarray(p, float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise UsageError(f"path point: expected 3 finite numbers, got {p!r}")
        self.path_points.append(p)

    def clear_path(self) -> None:
        self.path_points = []

    # -- text for the panel ------------------------------------------------
    def timeline_markdown(self) -> str:
        """A strip of the keyframe numbers, the current one in bold."""
        ks = self.keyframe_frames()
        if not ks:
            return f"**frame {self.frame}** / {self.n_frames - 1} · keyframes: none"
        def mark(k):
            iv = self.influence.get(k)
            text = f"[{k}]" if iv is None else f"[{k}: {iv[0]}–{iv[1]}]"
            return f"**{text}**" if k == self.frame else text
        marks = " ".join(mark(k) for k in ks)
        return f"**frame {self.frame}** / {self.n_frames - 1} · keyframes: {marks}"

    def handles_markdown(self) -> str:
        if not self.handles:
            return "handles: none"
        rows = []
        for h in self.handles.values():
            sel = " ◀" if h.name == self.selected else ""
            hexc = "#{:02x}{:02x}{:02x}".format(*h.color)
            rows.append(f"- <span style='color:{hexc}'>■</span> **{md_escape(h.name)}** ({h.ids.size} vertices){sel}")
        return "\n".join(rows)
