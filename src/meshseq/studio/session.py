"""The one place where the studio does work: it turns state into library calls.

:class:`EditSession` owns the sequence, the :class:`~meshseq.studio.state.StudioState`
and a :class:`meshseq.spacetime.Editor`.  It grows handle regions, re-solves a
keyframe while a handle is dragged (few warm-started iterations) and on release
(full ALS), propagates, detects footprints, builds and reads the edit spec, and
exports.  It holds no algorithm of its own.

The spec it writes (:meth:`EditSession.to_spec`) lists every handle by its
vertices and every keyframe target by its translation (and rotation when one
was given), so ``meshseq edit IN SPEC -o OUT`` replays the studio's propagate
(:meth:`EditSession.propagate` computes what :func:`meshseq.spacetime.edit_with_report`
computes from that spec).
"""

from __future__ import annotations

import copy
import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..modes.footprints import detect_footprints
from ..core._fileutil import check_output
from ..core.errors import SpecError, UsageError
from ..core.sequence import UP_AXES, MeshSequence
from ..geometry.control import cached_control_mesh
from ..io import save
from ..pipeline import edit_with_report
from ..spacetime import Editor, HandleTarget
from ..spacetime.handles import keyframe_targets, select_handle
from ..spacetime.options import EditorOptions
from ..spacetime.roots import sequence_root_frames
from ..spacetime.warmup import warm_up
from ..spec.lowering import solver_options
from ..spec.models import ADVANCED_SECTIONS, SolverSpec, load_spec, save_spec
from .regions import grow_region, pick_vertex, vertex_graph
from .state import Handle, HandleEdit, StudioState
from .throttle import LatestOnly

__all__ = ["UP_VECTORS", "EditSession"]

log = logging.getLogger(__name__)


class _Build:
    """One background build of the solver for a set of handles (``key`` None: shared pieces only)."""

    def __init__(self, key, handles: dict, options):
        self.key, self.handles, self.options = key, handles, options
        self.done = threading.Event()
        self.editor = None
        self.error: BaseException | None = None
        self.stage = "queued"
        self.t0 = time.perf_counter()
        self.seconds: float | None = None


def _copy_keyframes(keyframes: dict) -> dict:
    """A deep copy of ``StudioState.keyframes`` (frame -> handle -> :class:`HandleEdit`), for undo."""
    return {k: {n: HandleEdit(e.translate.copy(), None if e.rotation is None else e.rotation.copy())
                for n, e in eds.items()} for k, eds in keyframes.items()}


#: up axis name (:data:`meshseq.core.sequence.UP_AXES`) -> unit vector
UP_VECTORS = {
    "+X": (1.0, 0.0, 0.0), "-X": (-1.0, 0.0, 0.0),
    "+Y": (0.0, 1.0, 0.0), "-Y": (0.0, -1.0, 0.0),
    "+Z": (0.0, 0.0, 1.0), "-Z": (0.0, 0.0, -1.0),
}
assert tuple(UP_VECTORS) == UP_AXES

#: seconds of keyframe solve per gizmo pose (:class:`EditSession` ``drag_budget``)
DRAG_BUDGET = 0.04

#: undo steps kept
UNDO_DEPTH = 200

#: a gizmo rotation closer to the identity than this (radians) counts as "no rotation"
ROTATION_EPS = 1e-6


class EditSession:
    """An interactive edit of one sequence.

    Parameters
    ----------
    seq : MeshSequence
    spec : path-like, dict, str or EditSpec, optional
        An edit spec to start from (handles, keyframes, advanced sections).
    drag_iterations : int
        At most this many ALS iterations per pose while dragging (warm-started from the last pose).
    drag_budget : float
        Seconds of solve per pose: after the first iteration, another runs only while it fits
        (a 42k-vertex mesh gets one iteration per pose, a 10k one two).  The release solves the
        keyframe as :meth:`propagate` does.
    up : {"+X", "-X", "+Y", "-Y", "+Z", "-Z"}, optional
        Up axis, for the view, the ground plane (path sketching) and footprint specs; the
        sequence's own (``seq.up``, from its file) when not given.
    background : bool
        Build the solver on a background thread (:meth:`prepare`); the studio turns it on.
    options : dict, optional
        ``[solver]`` options (:meth:`set_option`), over those of ``spec``.

    Examples
    --------
    >>> import numpy as np
    >>> from meshseq import MeshSequence
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> F = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
    >>> s = EditSession(MeshSequence(np.stack([V, V]), F))
    >>> s.create_handle(3, mode="rings", rings=0).ids.tolist()
    [3]
    >>> s.to_spec()["handles"]
    {'handle_1': {'vertices': [3]}}
    """

    def __init__(self, seq: MeshSequence, spec=None, drag_iterations: int = 2, up: str | None = None,
                 background: bool = False, options: dict | None = None, drag_budget: float = DRAG_BUDGET):
        if not isinstance(seq, MeshSequence):
            raise UsageError(f"seq: expected a MeshSequence, got {type(seq).__name__}")
        up = seq.up if up is None else up
        if up not in UP_VECTORS:
            raise UsageError(f"up: expected one of {', '.join(UP_VECTORS)}, got {up!r}")
        self.seq = seq
        self.state = StudioState(seq.n_frames, seq.n_vertices, seq.fps)
        self.state.radius = 0.03 * seq.diagonal
        self.drag_iterations = int(drag_iterations)
        self.drag_budget = float(drag_budget)
        self.up = up
        self.spec_dir: Path | None = None  # the folder of the spec last loaded from a file
        #: the ``[solver]`` table as the spec says it (the keys that differ from the default) and its lowering
        #: by the spec's one lowering, the options every editor of this session runs with
        self.solver: dict = {}
        self.editor_options: EditorOptions = self._lower_solver({})[1]
        self.extra_sections: dict = {}  # advanced sections the studio does not edit (mixing, filter, morph)
        self.foot_handles: list[str] = []
        self.footprints: dict[str, list] = {}
        self.footprint_edits: dict[tuple[str, int], np.ndarray] = {}
        self.detect_params: dict = {}
        self.path: list[np.ndarray] | None = None
        self.previews: dict[int, np.ndarray] = {}
        self.solves = 0  # keyframe solves shown so far (the studio redraws every tab after one)
        self.edited: MeshSequence | None = None
        self.report: dict | None = None
        self.propagated_status: str | None = None  # the status line of the last propagate
        self.last_solve_seconds: float | None = None
        self._graph = None
        self._editor = None
        self._editor_key = None
        self._pushed: dict[int, dict] = {}  # keyframe targets last given to the editor
        self.background = background
        self.on_solver_ready: Callable | None = None  # called on the builder thread when a build ends
        self._builds: dict = {}
        self._building: _Build | None = None
        self._builder = None
        self._shared_lock = threading.Lock()
        self._root = None
        self._control = False
        self._warm = False
        self.unsolved: set[int] = set()  # keyframes moved while the solver was being built
        self._undo: list[tuple[str, dict]] = []
        self._redo: list[tuple[str, dict]] = []
        if spec is not None:
            self.load_spec(spec)
        for key, value in dict(options or {}).items():  # over the spec's [solver] table
            self.set_option(key, value)

    # -- geometry helpers --------------------------------------------------
    @property
    def graph(self):
        if self._graph is None:
            self._graph = vertex_graph(self.seq.faces, self.seq.n_vertices)
        return self._graph

    @property
    def up_vector(self) -> np.ndarray:
        return np.asarray(UP_VECTORS[self.up])

    def ground_height(self) -> float:
        """Lowest point of the original sequence along the up axis."""
        return float((self.seq.vertices.reshape(-1, 3) @ self.up_vector).min())

    def original_centroid(self, name: str, frame: int) -> np.ndarray:
        h = self.state._need_handle(name)
        return self.seq.vertices[int(frame), h.ids].mean(axis=0)

    def handle_centroid(self, name: str, frame: int) -> np.ndarray:
        """Where the gizmo of handle ``name`` sits at ``frame``, ``(3,)``.

        At a keyframe that edits the handle: the original centroid plus the
        edit's offset (the target).  Elsewhere: the centroid as displayed in
        the edited view (the propagated result, once there is one).
        """
        e = self.state.edit_at(frame, name)
        if e is not None:
            return self.original_centroid(name, frame) + e.translate
        ids = self.state.handles[name].ids
        return self.display_vertices(frame, "edited")[ids].mean(axis=0)

    def display_vertices(self, frame: int | None = None, which: str = "edited") -> np.ndarray:
        """Positions to show at ``frame``: ``"original"`` or ``"edited"``, ``(n, 3)``.

        The edited view shows the keyframe's latest solve while the propagated
        result is out of date, the propagated result otherwise, and the
        original where neither exists.
        """
        k = self.state.frame if frame is None else int(frame)
        if which == "original":
            return self.seq.vertices[k]
        stale = self.edited is None or self.state.result_stale
        if stale and k in self.previews:
            return self.previews[k]
        if self.edited is not None:
            return self.edited.vertices[k]
        return self.seq.vertices[k]

    def pick(self, origin, direction, which: str = "edited") -> int | None:
        """The vertex under a click ray on the displayed mesh of the current frame."""
        return pick_vertex(self.display_vertices(which=which), self.seq.faces, origin, direction)

    # -- handles -----------------------------------------------------------
    def create_handle(self, vertex: int, name: str | None = None, mode: str | None = None,
                      radius: float | None = None, rings: int | None = None, color=None):
        """Grow a region from ``vertex`` on the current frame and add it as a handle.

        Returns
        -------
        Handle
        """
        st = self.state
        st.set_region(mode=mode, radius=radius, rings=rings)
        ids = grow_region(self.seq.vertices[st.frame], self.graph, vertex, st.region_mode, st.radius, st.rings)
        taken = np.concatenate([h.ids for h in st.handles.values()]) if st.handles else np.empty(0, np.int64)
        ids = np.setdiff1d(ids, taken)  # a grown region stops at existing handles
        if ids.size == 0:
            raise UsageError(f"vertex id: vertex {vertex} already belongs to a handle")
        h = st.add_handle(ids, name=name, color=color)
        self.previews.clear()
        st.status = f"handle {h.name!r}: {h.ids.size} vertices"
        self.prepare()
        return h

    def delete_handle(self, name: str) -> None:
        self.state.remove_handle(name)
        if name in self.foot_handles:
            self.foot_handles.remove(name)
            self.footprints.pop(name, None)
            self.footprint_edits = {k: v for k, v in self.footprint_edits.items() if k[0] != name}
        self.previews.clear()
        self.state.status = f"deleted handle {name!r}"
        self.prepare()

    def rename_handle(self, old: str, new: str) -> None:
        self.state.rename_handle(old, new)
        self.foot_handles = [new if n == old else n for n in self.foot_handles]
        if old in self.footprints:
            self.footprints[new] = self.footprints.pop(old)
        self.footprint_edits = {((new if h == old else h), i): v for (h, i), v in self.footprint_edits.items()}
        self.prepare()

    # -- solver options ------------------------------------------------------
    @property
    def options(self) -> dict:
        """Every ``[solver]`` option of the edit, defaults filled in (what :meth:`to_spec` saves
        are the ones that differ from the default)."""
        return load_spec({"version": 1, "solver": self.solver}).solver.model_dump(mode="json")

    def set_option(self, key: str, value) -> None:
        """Set one ``[solver]`` option (validated as the spec's); the propagated result goes stale.

        Raises
        ------
        SpecError
            An unknown key or a value the spec would refuse (``solver.<key>: expected …``).
        """
        if key not in SolverSpec.model_fields:
            raise SpecError(f"expected one of {', '.join(SolverSpec.model_fields)}, got {key!r}", key="solver")
        self.solver, self.editor_options = self._lower_solver({**self.solver, key: value})
        self.previews.clear()
        self.state.version += 1
        self.state.status = f"solver: {key} = {self.options[key]!r}"
        self.prepare()

    # -- the editor --------------------------------------------------------
    def _lower_solver(self, table: dict) -> tuple[dict, EditorOptions]:
        """``(table, options)``: a ``[solver]`` table validated as the spec's (the keys that differ from the
        default kept) and its :class:`EditorOptions` by :func:`meshseq.spec.lowering.solver_options`, what
        ``meshseq edit`` runs (``control_mesh`` resolved against the folder of the spec loaded, and it
        must exist: ``solver.control_mesh: expected an existing mesh file``)."""
        sp = load_spec({"version": 1, "solver": table})
        defaults = SolverSpec().model_dump(mode="json")
        kept = {k: v for k, v in sp.solver.model_dump(mode="json").items() if v != defaults.get(k)}
        return kept, solver_options(sp, self.spec_dir)

    def _solver_key(self) -> tuple:
        """What the editor's factorization depends on: the handles and the solver options."""
        hs = tuple((n, h.ids.tobytes()) for n, h in self.state.handles.items())
        return hs, self.editor_options

    @property
    def solver_ready(self) -> bool:
        """True when :meth:`editor` returns at once (the solver for the current handles is built)."""
        if not self.state.handles:
            return False
        if self._editor is not None and self._editor_key == self._solver_key():
            return True
        b = self._builds.get(self._solver_key())
        return b is not None and b.done.is_set() and b.error is None

    def build_status(self) -> str | None:
        """What the background build is doing, for the panel (None when idle)."""
        b = self._building
        if b is None or b.done.is_set():
            return None
        return f"building the solver: {b.stage} ({time.perf_counter() - b.t0:.1f} s)"

    def prepare(self) -> None:
        """Start building the solver for the current handles in the background (at start,
        when a handle is made, deleted or renamed, on Load spec).  Without handles only the
        pieces that depend on the sequence alone are prepared.  A later :meth:`editor` call
        waits for the build instead of building again."""
        if not self.background:
            return
        key = self._solver_key() if self.state.handles else None
        if key is not None and (key in self._builds or (self._editor is not None and self._editor_key == key)):
            return
        b = _Build(key, {n: h.ids.copy() for n, h in self.state.handles.items()}, self.editor_options)
        if key is not None:
            self._builds = {key: b}  # older builds are of handle sets that are gone
        self._building = b
        if self._builder is None:
            self._builder = LatestOnly(self._build, on_error=lambda e: None, name="meshseq-studio-solver")
        self._builder.submit(b, key="build")

    def _shared_pieces(self, b: _Build | None) -> None:
        """The sequence-only pieces, prepared once: the root frames of propagation (shared by
        every editor of this session), the control mesh of a subspace start (built into the
        library's own cache, so the editor's request finds it) and the solver kernels' compilation."""
        def stage(text):
            if b is not None:
                b.stage = text
        with self._shared_lock:
            if self._root is None:
                stage(f"root frames of {self.seq.n_frames} frames")
                self._root = sequence_root_frames(self.seq.vertices)
            o = self.editor_options
            if o.keyframe_method == "als" and o.keyframe_init == "subspace" and o.control_mesh is None \
                    and not self._control:
                stage("control mesh for the keyframes' subspace start")
                try:
                    cached_control_mesh(self.seq.vertices[0], self.seq.faces)
                except Exception:  # noqa: BLE001 -- the editor builds it (or falls back) itself and reports why
                    log.debug("control mesh not prepared", exc_info=True)
                self._control = True
            if not self._warm:
                stage("compiling the solver kernels")
                warm_up(o)
                self._warm = True

    def _new_editor(self, handles: dict, options: EditorOptions, b: _Build | None = None):
        self._shared_pieces(b)
        ed = Editor(self.seq, handles, options=options, root_frames=self._root)  # one fit for every editor of the session
        if b is not None:
            b.stage = f"factorizing ({self.seq.n_vertices} vertices, {sum(len(v) for v in handles.values())} in handles)"
        ed.system  # noqa: B018 -- builds and factors the system now
        return ed

    def _build(self, b: _Build) -> None:
        """Runs on the builder thread; touches only the new editor and the shared pieces."""
        try:
            if b.key is None:
                self._shared_pieces(b)
            else:
                b.editor = self._new_editor(b.handles, b.options, b)
        except BaseException as e:  # noqa: BLE001 -- reported by editor() on the worker
            b.error = e
        finally:
            b.seconds = time.perf_counter() - b.t0
            b.done.set()
            if self.on_solver_ready is not None and b.key is not None:
                self.on_solver_ready(b)

    def editor(self, wait: bool = True):
        """The :class:`meshseq.spacetime.Editor`, in step with the state.

        With ``wait=False`` returns None while the solver for the current handles is still
        being built in the background (see :meth:`prepare`).
        """
        st = self.state
        if not st.handles:
            raise UsageError("no handles yet: create a handle first (click a vertex, or give a vertex id)")
        key = self._solver_key()
        if self._editor is None or self._editor_key != key:
            b = self._builds.get(key)
            if b is not None:
                if not b.done.is_set() and not wait:
                    return None
                b.done.wait()
            if b is not None and b.error is None and b.editor is not None:
                ed = b.editor
            else:
                ed = self._new_editor({n: h.ids for n, h in st.handles.items()}, self.editor_options)
            self._editor, self._editor_key, self._pushed = ed, key, {}
            self._builds.pop(key, None)
        ed = self._editor
        for k in ed.keyframes:  # the editor's own list: _pushed may have been reset since
            if k not in st.keyframes:
                ed.remove_keyframe(k)
                self._pushed.pop(k, None)
        for k, edits in st.keyframes.items():
            snap = ({n: (tuple(e.translate), None if e.rotation is None else tuple(e.rotation.ravel()))
                     for n, e in edits.items()}, st.influence.get(k))
            if self._pushed.get(k) != snap:
                targets = {n: HandleTarget(translate=e.translate.copy(), rotation=e.rotation)
                           for n, e in edits.items()}
                ed.set_keyframe(k, targets, st.influence.get(k))
                self._pushed[k] = snap
        return ed

    # -- keyframes ---------------------------------------------------------
    def drag(self, name: str, frame: int, translate, rotation=None, final: bool = False,
             wait: bool = True) -> np.ndarray | None:
        """Move handle ``name`` at ``frame`` and re-solve that keyframe.

        Parameters
        ----------
        name : str
        frame : int
        translate : (3,) float
            Offset from the original centroid at that frame.
        rotation : (3, 3) float, optional
            Rotation about the centroid (``None``: solved).
        final : bool
            The drag's release: the keyframe solve :meth:`propagate` uses (the keyframe
            method from its own start, the editor's full iterations), instead of the few
            warm-started iterations of a pose (see ``drag_budget``).
        wait : bool
            False: while the solver is still being built in the background, only
            record the target (the keyframe is listed in :attr:`unsolved`; :meth:`solve_unsolved`
            solves it once the solver is ready) and return None.

        Returns
        -------
        V : (n, 3) float64 or None
            The keyframe's new positions (also kept for display).
        """
        if rotation is not None and np.allclose(rotation, np.eye(3), atol=ROTATION_EPS):
            rotation = None
        self.state.set_target(frame, name, translate, rotation)
        ed = self.editor(wait=wait)
        if ed is None:
            self.unsolved.add(int(frame))
            self.state.status = (f"keyframe {frame}: target set; {self.build_status() or 'building the solver'} "
                                 "— it is solved when the solver is ready")
            return None
        self.unsolved.discard(int(frame))
        return self._solve_preview(ed, int(frame), final)

    def drag_preview(self, frame: int) -> np.ndarray | None:
        """Solve keyframe ``frame`` at its current targets for display (None while the solver builds)."""
        ed = self.editor(wait=False)
        if ed is None:
            self.unsolved.add(int(frame))
            return None
        return self._solve_preview(ed, int(frame), final=True)

    def solve_unsolved(self) -> list[int]:
        """Solve the keyframes moved while the solver was being built (once it is ready)."""
        if not self.solver_ready:
            return []
        ed = self.editor()
        done = []
        for k in sorted(self.unsolved):
            if k in self.state.keyframes:
                self._solve_preview(ed, k, final=True)
                done.append(k)
        self.unsolved.clear()
        return done

    def _solve_preview(self, ed, frame: int, final: bool) -> np.ndarray:
        t0 = time.perf_counter()
        if final:
            V, how = self._settle(ed, frame)
        else:
            V, how = self._drag_step(ed, frame, t0), ""
        self.last_solve_seconds = time.perf_counter() - t0
        self.previews[int(frame)] = np.asarray(V)
        self.solves += 1
        if final:  # not on every drag event: a changing status line re-renders the panel in the browser
            self.state.status = f"keyframe {frame}: solved in {1000 * self.last_solve_seconds:.0f} ms{how}"
        elif not self.state.status.startswith(f"keyframe {frame}: dragging"):
            self.state.status = f"keyframe {frame}: dragging"
        return self.previews[int(frame)]

    def _drag_step(self, ed, frame: int, t0: float) -> np.ndarray:
        """One pose of a drag: ALS iterations warm-started from the previous pose's solution, one at
        least and more (up to :attr:`drag_iterations`) while they fit in :attr:`drag_budget` seconds,
        so a large mesh answers every pose quickly and converges over the following poses."""
        if ed.keyframe_method != "als":  # one-shot methods: the method's own solve
            return ed.solve_keyframe(frame, init="method")
        done = 0
        while True:
            t = time.perf_counter()
            if done == 0 and frame not in self.previews:
                # a keyframe's first solve starts from the linear solution (one solve with the factor
                # already built); the subspace guess needs a per-frame deformer (seconds at 10k)
                init, ed.keyframe_init = ed.keyframe_init, "linear"
                try:
                    V = ed.solve_keyframe(frame, iterations=1, init="warm", repair=False)
                finally:
                    ed.keyframe_init = init
            else:  # the fold repair waits for the release
                V = ed.solve_keyframe(frame, iterations=1, init="warm", repair=False)
            done += 1
            now = time.perf_counter()
            if done >= self.drag_iterations or now - t0 + (now - t) > self.drag_budget:
                return V

    def _settle(self, ed, frame: int) -> tuple[np.ndarray, str]:
        """The release of a drag (and Apply offset, a deferred solve): the keyframe solve
        :meth:`propagate` uses — the keyframe method from its own start with the editor's full
        iterations, identical to a fresh ``Editor``'s ``solve_keyframe(frame, init="method")``.  The
        propagation solves the keyframes again in one batch, as ``meshseq edit`` does (alone and in a
        batch they agree to round-off, which the fold repair's choices can amplify).  The ALS subspace start (``keyframe_init = "subspace"``)
        builds a deformer per keyframe (seconds at 10k vertices): there the release runs the full
        ALS warm from the drag, and the propagation re-solves the keyframe."""
        if ed.keyframe_method == "als" and ed.keyframe_init != "linear":
            return ed.solve_keyframe(frame, init="warm"), " (warm; Propagate solves it from the subspace start)"
        # not kept for Propagate: it solves all keyframes in one batch, as `meshseq edit` does
        return ed.solve_keyframe(frame, init="method", keep=False), ""

    def remove_keyframe(self, frame: int) -> None:
        self.state.remove_keyframe(frame)
        self.previews.pop(int(frame), None)
        self.state.status = f"removed keyframe {frame}"

    # -- footprints and path -------------------------------------------------
    def detect_footprints(self, names: list[str] | None = None, **params) -> dict[str, list]:
        """Detect footprints of foot handles (default: the selected one) on the original sequence."""
        st = self.state
        if names is None:
            names = [st.selected] if st.selected else []
        if not names:
            raise UsageError("footprints: select a foot handle first")
        for n in names:
            h = st._need_handle(n)
            self.footprints[n] = detect_footprints(self.seq, h.ids, handle=n, **params)
            if n not in self.foot_handles:
                self.foot_handles.append(n)
        self.detect_params = dict(params)
        st.footprints = [fp for n in self.foot_handles for fp in self.footprints.get(n, [])]
        st.version += 1
        st.status = f"{len(st.footprints)} footprint(s) on {', '.join(self.foot_handles)}"
        return self.footprints

    def footprint_position(self, handle: str, index: int) -> np.ndarray:
        fp = self.footprints[handle][index]
        return fp.position + self.footprint_edits.get((handle, index), np.zeros(3))

    def move_footprint(self, handle: str, index: int, translate) -> None:
        """Set the offset of footprint ``index`` of ``handle`` (replaces an earlier offset)."""
        if handle not in self.footprints:
            raise UsageError(f"footprint: handle {handle!r} has no detected footprints")
        if not 0 <= int(index) < len(self.footprints[handle]):
            raise UsageError(f"footprint: index expected 0..{len(self.footprints[handle]) - 1}, got {index}")
        t = np.asarray(translate, float).reshape(3)
        self.footprint_edits[(handle, int(index))] = t
        self.state.version += 1
        self.state.status = f"footprint {handle}[{index}] moved by {np.round(t, 4).tolist()}"

    def set_path(self, points) -> None:
        """Make the sequence follow a new ground path (at least 2 points, (k, 3))."""
        P = np.asarray(points, float)
        if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2 or not np.all(np.isfinite(P)):
            raise UsageError(f"path: expected at least 2 ground points of 3 numbers, got shape {P.shape}")
        self.path = [p for p in P]
        self.state.version += 1
        self.state.status = f"path of {len(P)} points set"

    def clear_path(self) -> None:
        self.path = None
        self.state.clear_path()
        self.state.version += 1

    # -- spec ----------------------------------------------------------------
    def to_spec(self) -> dict:
        """The edit as a spec dict (version 1) that ``meshseq edit`` replays."""
        st = self.state
        spec: dict = {"version": 1}
        if self.solver:
            spec["solver"] = dict(self.solver)
        spec["handles"] = {n: {"vertices": [int(i) for i in h.ids]} for n, h in st.handles.items()}
        kfs = []
        for k in st.keyframe_frames():
            hs = {}
            for n, e in st.keyframes[k].items():
                t = {"translate": [float(x) for x in e.translate]}
                if e.rotation is not None:
                    t["rotate"] = {"matrix": [[float(x) for x in row] for row in e.rotation]}
                hs[n] = t
            entry = {"frame": int(k), "handles": hs}
            if k in st.influence:
                entry["influence"] = [int(x) for x in st.influence[k]]
            kfs.append(entry)
        spec["keyframes"] = kfs
        if self.foot_handles:
            fps = {"handles": list(self.foot_handles), "up": self.up}
            if self.detect_params:
                fps["detect"] = dict(self.detect_params)
            edits = [{"handle": h, "index": int(i), "translate": [float(x) for x in t]}
                     for (h, i), t in sorted(self.footprint_edits.items())]
            if edits:
                fps["edits"] = edits
            prev = self.extra_sections.get("footprints") or {}
            for key in ("terrain", "terrain_mode", "align_normal", "body"):
                if key in prev:
                    fps[key] = prev[key]
            spec["footprints"] = fps
        if self.path is not None:
            path = {"points": [[float(x) for x in p] for p in self.path], "up": self.up}
            if self.foot_handles:
                path["feet"] = list(self.foot_handles)
            spec["path"] = path
        for key in ("mixing", "filter", "morph"):
            if key in self.extra_sections:
                spec[key] = self.extra_sections[key]
        return spec

    def save_spec(self, path, force: bool = True, hint: str = "pass force=True") -> Path:
        """Write :meth:`to_spec` as TOML or JSON (by the extension), atomically.

        ``force=False`` refuses to replace an existing file (``hint`` says how to allow it).
        """
        path = check_output(Path(path), force=force, hint=hint)
        save_spec(self.to_spec(), path)
        self.state.status = f"saved spec {path}"
        return path

    def load_spec(self, spec) -> None:
        """Replace the handles, keyframes and advanced sections by those of ``spec``.

        All or nothing: a spec that fails part-way (a footprint edit out of range, say) leaves
        the session as it was.  A spec equal to the current edit keeps the propagated result.

        Raises
        ------
        SpecError
            An invalid spec, or one that does not fit this sequence (vertex or
            frame out of range, unknown group).
        """
        before = self.snapshot(full=True)
        kept = self.to_spec() if self.edited is not None and not self.state.result_stale else None
        try:
            self._load_spec(spec)
        except BaseException:
            self.restore(before)
            raise
        if kept is not None and self.to_spec() == kept:  # the same edit: its result still holds
            self.edited, self.report = before["edited"], before["report"]
            self.state.result_version = self.state.version
        # the other tabs keep a selected handle the spec also has, else select nothing
        self.state.fix_selections({name: ids for name, ids, _ in before["handles"]})
        self.prepare()

    def _load_spec(self, spec) -> None:
        sp = load_spec(spec)
        if isinstance(spec, Path) or (isinstance(spec, str) and "\n" not in spec and len(spec) < 4096):
            try:
                if Path(spec).is_file():
                    self.spec_dir = Path(spec).resolve().parent
            except OSError:
                pass
        # the [solver] table lowered as `meshseq edit` lowers it: a control mesh file that is not there
        # fails the Load here (the session is restored), not the first solve later
        solver, options = self._lower_solver(sp.solver.model_dump(mode="json"))
        seq = self.seq
        st = StudioState(seq.n_frames, seq.n_vertices, self.state.fps, tabs=self.state.tabs)  # the tabs stay
        # selectors and rotations are read by the functions `meshseq edit` reads them with
        for name, hs in sp.handles.items():
            ids = select_handle(name, hs, seq)
            try:
                st.add_handle(ids, name=name)
            except UsageError as e:
                raise SpecError(str(e), key=f"handles.{name}") from None
        st.pin_others = False
        # the library's one lowering of spec keyframes (what `meshseq edit` runs), then the studio's
        # own record: a translation from the handle's centroid in the original at that frame
        for i, (frame, targets, influence) in enumerate(keyframe_targets(sp.keyframes, seq.n_frames)):
            for name, t in targets.items():
                c = seq.vertices[frame, st.handles[name].ids].mean(axis=0)
                if t.position is not None:
                    tr = t.position - c
                else:
                    tr = t.translate if t.translate is not None else np.zeros(3)
                st.set_target(frame, name, tr, t.rotation)
            if not targets:
                st.keyframes[frame] = {}
            if influence is not None:
                a, b = (int(x) for x in influence)
                try:
                    st.set_influence(frame, (a, min(b, seq.n_frames - 1)))
                except UsageError as e:
                    raise SpecError(str(e).split(": ", 1)[-1], key=f"keyframes[{i}].influence") from None
        st.pin_others = True
        st.selected = next(iter(st.handles), None)
        self.state = st
        self.solver, self.editor_options = solver, options
        self.extra_sections = {k: getattr(sp, k).model_dump(mode="json", exclude_unset=True)
                               for k in ADVANCED_SECTIONS
                               if getattr(sp, k) is not None}
        self.foot_handles, self.footprints, self.footprint_edits, self.path = [], {}, {}, None
        fsec = sp.footprints
        if fsec is not None:
            self.up = fsec.up
            self.detect_footprints(list(fsec.handles), speed_threshold=fsec.detect.speed_threshold,
                                   min_frames=fsec.detect.min_frames, merge_gap=fsec.detect.merge_gap)
            for j, e in enumerate(fsec.edits):
                if e.index is None or e.rotate is not None or e.position is not None:
                    raise SpecError("the studio edits footprints one at a time by translate; "
                                    "use meshseq edit for this edit", key=f"footprints.edits[{j}]")
                if e.translate is not None:
                    self.move_footprint(e.handle, e.index, e.translate)
        if sp.path is not None:
            if sp.path.points is None or len(sp.path.points[0]) != 3:
                raise SpecError("the studio reads paths of 3D points only", key="path.points")
            self.up = sp.path.up
            self.path = [np.asarray(p, float) for p in sp.path.points]
            st.path_points = [p.copy() for p in self.path]
        self._pushed = {}  # the editor is kept when the handles and options are the same (editor() re-syncs)
        self.previews = {}
        self.unsolved = set()
        self.edited = None
        self.report = None
        st.status = f"loaded spec: {len(st.handles)} handle(s), {len(st.keyframes)} keyframe(s)"

    # -- undo ----------------------------------------------------------------
    def snapshot(self, full: bool = False) -> dict:
        """Everything :meth:`to_spec` is made of (plus colours and the selection), copied.

        ``full`` adds the propagated result and the previews (to restore after a failed load)."""
        st = self.state
        snap = {
            "handles": [(h.name, h.ids.copy(), tuple(h.color)) for h in st.handles.values()],
            "keyframes": _copy_keyframes(st.keyframes),
            "influence": dict(st.influence), "selected": st.selected, "color_next": st._color_next,
            "selections": {t.serial: t.selected for t in st.tabs.all()},
            "pin_others": st.pin_others,
            "path_points": [p.copy() for p in st.path_points],
            "foot_handles": list(self.foot_handles), "footprints": {k: list(v) for k, v in self.footprints.items()},
            "footprint_edits": {k: v.copy() for k, v in self.footprint_edits.items()},
            "detect_params": dict(self.detect_params), "up": self.up,
            "path": None if self.path is None else [p.copy() for p in self.path],
            "solver": dict(self.solver), "editor_options": self.editor_options, "extra_sections": copy.deepcopy(self.extra_sections),
        }
        if full:
            snap.update(state=st, edited=self.edited, report=self.report, previews=dict(self.previews),
                        version=st.version, result_version=st.result_version, unsolved=set(self.unsolved))
        return snap

    def restore(self, snap: dict) -> None:
        """Put back a :meth:`snapshot` (undo, redo, a failed load)."""
        before = {n: h.ids for n, h in self.state.handles.items()}
        if "state" in snap:
            self.state = snap["state"]
        st = self.state
        st.handles = {}
        for name, ids, color in snap["handles"]:
            st.handles[name] = Handle(name, ids.copy(), color)
        st.keyframes = _copy_keyframes(snap["keyframes"])
        st.influence = dict(snap["influence"])
        # selections are the tabs' own: a failed load puts back every tab's; undo / redo puts back
        # the undoing tab's (when it was open then), and a tab whose handle went selects its namesake
        # by vertices (a rename undone) or nothing
        sels = snap.get("selections", {})
        for t in st.tabs.all() if "state" in snap else [st.tab]:
            if t.serial in sels:
                t.selected = sels[t.serial] if sels[t.serial] in st.handles else None
        st.fix_selections(before)
        st._color_next, st.pin_others = snap["color_next"], snap["pin_others"]
        st.path_points = [p.copy() for p in snap["path_points"]]
        st.footprints = [fp for n in snap["foot_handles"] for fp in snap["footprints"].get(n, [])]
        self.foot_handles = list(snap["foot_handles"])
        self.footprints = {k: list(v) for k, v in snap["footprints"].items()}
        self.footprint_edits = {k: v.copy() for k, v in snap["footprint_edits"].items()}
        self.detect_params, self.up = dict(snap["detect_params"]), snap["up"]
        self.path = None if snap["path"] is None else [p.copy() for p in snap["path"]]
        self.solver, self.editor_options = dict(snap["solver"]), snap["editor_options"]
        self.extra_sections = copy.deepcopy(snap["extra_sections"])
        if "state" in snap:
            self.edited, self.report, self.previews = snap["edited"], snap["report"], snap["previews"]
            st.version, st.result_version, self.unsolved = snap["version"], snap["result_version"], snap["unsolved"]
        else:
            st.version += 1
            self.previews = {}
            self.unsolved = set()
        self._pushed = {}
        self.prepare()

    def checkpoint(self, label: str) -> None:
        """Remember the edit as it is now, before the action ``label`` changes it (one undo step)."""
        self._undo.append((label, self.snapshot()))
        del self._undo[:-UNDO_DEPTH]
        self._redo.clear()

    def drop_checkpoint(self) -> None:
        """Forget the last :meth:`checkpoint` (its action failed and changed nothing)."""
        if self._undo:
            self._undo.pop()

    def undo(self) -> str:
        """Go back one edit action; returns its label."""
        return self._step(self._undo, self._redo, "undo", "undid")

    def redo(self) -> str:
        """Redo the last undone edit action; returns its label."""
        return self._step(self._redo, self._undo, "redo", "redid")

    def _step(self, source: list, target: list, verb: str, done: str) -> str:
        if not source:
            raise UsageError(f"{verb}: nothing to {verb}")
        label, snap = source.pop()
        target.append((label, self.snapshot()))
        self.restore(snap)
        self.state.status = f"{done} {label}"
        return label

    # -- whole sequence ------------------------------------------------------
    def propagate(self, progress: Callable | None = None) -> MeshSequence:
        """Solve the whole sequence, as ``meshseq edit`` does with :meth:`to_spec`.

        Without advanced sections the session's editor propagates (it keeps its
        factorizations and control mesh; keyframes are re-solved canonically,
        so the result equals a fresh :meth:`Editor.from_spec` on the spec);
        with footprints or a path the spec goes to
        :func:`meshseq.spacetime.edit_with_report`.

        Parameters
        ----------
        progress : callable, optional
            ``progress(n_done_now, total=None)``, or with ``stage`` and ``part`` too (the stages and
            steps, :func:`meshseq.spacetime.editor.staged_progress`), passed to the library's propagate.
        """
        if not self.state.handles:
            raise UsageError("propagate: no handles yet")
        if not self.state.keyframes and not self.foot_handles and self.path is None:
            raise UsageError("propagate: no keyframes yet (drag a handle at some frame first)")
        version = self.state.version
        t0 = time.perf_counter()
        spec = self.to_spec()
        if any(k in spec for k in ADVANCED_SECTIONS):
            self.edited, self.report = edit_with_report(self.seq, spec, progress)
        else:
            # the keyframes are solved inside propagate, in the library's own batches: solving them
            # one by one first gives other vertices (the keyframe ALS of a batch is not per-frame
            # independent), and the result would no longer be the one `meshseq edit` computes
            res = self.editor().propagate(progress=progress)
            self.edited, self.report = res.sequence, res.report
        self.state.result_version = version
        self.propagated_status = f"propagated {self.seq.n_frames} frames in {time.perf_counter() - t0:.1f} s"
        self.state.status = self.propagated_status
        return self.edited

    def export(self, path, force: bool = False, hint: str = "pass force=True") -> Path:
        """Write the propagated sequence; the format is chosen by the extension."""
        if self.edited is None:
            raise UsageError("export: nothing to export yet (propagate first)")
        path = check_output(path, force=force, hint=hint)
        save(self.edited, path, overwrite=force)
        self.state.status = f"exported {path}"
        return Path(path)
