"""The studio's state model: plain Python, no viewer and no solver.

UI callbacks only change this state (or post a job that does); the work
(solving, propagating, saving) happens in :mod:`meshseq.studio.session`.
Everything here is testable without a browser.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ..core.errors import UsageError
from .safety import md_escape

__all__ = ["PALETTE", "Handle", "HandleEdit", "RegionMode", "StudioState", "ViewMode"]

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


class StudioState:
    """Handles, selection, keyframes, current frame, view mode and playback.

    Parameters
    ----------
    n_frames : int
        Frames of the sequence being edited.
    n_vertices : int
    fps : float
        Playback rate (the sequence's own by default).

    Notes
    -----
    ``version`` increases on every change that alters the edit (handles,
    keyframes); :attr:`result_stale` compares it with the version the last
    propagated result was computed at.
    """

    def __init__(self, n_frames: int, n_vertices: int, fps: float = 30.0):
        self.n_frames = int(n_frames)
        self.n_vertices = int(n_vertices)
        self.frame = 0
        self.playing = False
        self.fps = float(fps)
        self.view: ViewMode = "edited"
        self.region_mode: RegionMode = "sphere"
        self.radius = 0.05
        self.rings = 2
        self.pin_others = True
        self.handles: dict[str, Handle] = {}
        self.selected: str | None = None
        self.keyframes: dict[int, dict[str, HandleEdit]] = {}
        self.influence: dict[int, tuple[int, int]] = {}  # keyframe -> (first, last) frames it acts on
        self.footprints: list = []
        self.selected_footprint: int | None = None
        self.path_points: list[np.ndarray] = []
        self.sketching = False
        self.status = "ready"
        self.progress = 0.0
        self.version = 0
        self.result_version: int | None = None
        self._play_clock = 0.0
        self._color_next = 0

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
        if self.selected == name:
            self.selected = next(iter(self.handles), None)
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
        if self.selected == old:
            self.selected = new
        self.version += 1

    def set_color(self, name: str, color) -> None:
        """Give handle ``name`` an RGB colour (three integers 0-255)."""
        h = self._need_handle(name)
        c = tuple(int(x) for x in color)
        if len(c) != 3 or not all(0 <= x <= 255 for x in c):
            raise UsageError(f"colour: expected 3 integers 0..255, got {color!r}")
        h.color = c  # type: ignore[assignment]

    def select(self, name: str | None) -> None:
        if name is not None:
            self._need_handle(name)
        self.selected = name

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
