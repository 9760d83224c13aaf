"""The spacetime :class:`Editor` (paper §3, steps 1-5); :func:`meshseq.pipeline.edit` is the one-call edit.

Pipeline of :meth:`Editor.propagate`:

1. keyframe solves (:mod:`.keyframes`; rest shape = original frame ``k``);
2. per-vertex rotations at keyframes expressed in each vertex's original local
   frame, ``Q_i^k = F_i^k^T R_i^k F_i^k``;
3. their quaternion logarithms interpolated to every frame (:mod:`.interpolation`)
   and brought back with that frame's local frames, ``Δ_i^t = F_i^t Q_i^t F_i^t^T``;
4. handle trajectories (:mod:`.trajectory`, eq. 5) in the root frame;
5. reconstruction of every other frame (:mod:`.reconstruct`), chunk by chunk.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..core.errors import ConstraintError, UsageError
from ..deform import Deformer
from ..geometry.control import INSIDE_WINDING, cached_control_mesh
from ..geometry.mvc import winding_numbers
from ..core.sequence import MeshSequence, connected_components
from ..deform.subspace import control_arrays
from ..io import read_control_mesh
from .handles import HandleTarget, check_handle_ids
from .interpolation import key_weights
from .keyframes import SUBSPACE_INIT_MAX_KEYFRAMES, KeyframeConstraints, als_keyframes, keyframe_constraints
from .paths import RotationPaths
from .volume import VolumeCorrection
from .refine import refine_where_needed
from .propagation import handle_curves, key_values, moved_handles, reconstruct_frames
from .reconstruct import FrameSystem
from .quality import QualityAccumulator, sample_ids
from .report import build_report
from .rigid import root_frames
from .options import OPTION_NAMES, EditorOptions
from .transfer import ControlMeshTransfer

__all__ = ["Editor", "EditResult"]

#: fine vertices (at most, every k-th one) tested for enclosure in a transferred control mesh
CAGE_CHECK_POINTS = 2000
#: mean value coordinates beyond [-limit, 1 + limit] mean a broken cage: the keyframe starts linear
MVC_WEIGHT_LIMIT = 4.0
#: frames per chunk are also capped so a chunk's rotation arrays stay near this many entries
CHUNK_ENTRIES = 4_000_000


@dataclass
class EditResult:
    """Output of :meth:`Editor.propagate`: the edited sequence and the report dict."""

    sequence: MeshSequence
    report: dict = field(default_factory=dict)


@dataclass
class _Keyframe:
    targets: dict
    influence: tuple | None = None


@dataclass
class _Solution:
    signature: tuple
    U: np.ndarray
    R: np.ndarray
    canonical: bool


class Editor:
    """Edit a deforming mesh sequence at keyframes and propagate to every frame; keeps its precomputation.

    Parameters
    ----------
    seq : MeshSequence
    handles : dict of str to (k,) int
        Named vertex sets (disjoint); a handle keeps its vertices in every frame.
    weights : {"uniform", "cotan"}
        Edge weights of eq. (1).  ``uniform``: one factorization serves every frame.
    keyframe_method : {"als", "subspace", "linear", "two_pass"}
    keyframe_init : {"linear", "subspace"}, optional
        Initial guess of the keyframe ALS (``als`` only): the linear solution (the default without a
        ``control_mesh``: on the real sequences it gave the same shape quality as the subspace start at
        a fraction of the time, see docs/benchmarks.md "quality"), or the subspace solution on the
        control mesh transferred to the keyframe (§3.2, the paper; the default when ``control_mesh``
        is given).  A transferred control mesh that no longer encloses the keyframe is replaced by one
        fitted to the keyframe itself; mean value coordinates out of range fall back to the linear
        start.  :attr:`keyframe_starts` (and the report) say which start every keyframe used.
    iterations : int
        ALS iterations at keyframes.
    refine_iterations : int
        ALS iterations at the other frames after reconstruction.
    refine_target : float
        Frames whose distortion is above this multiple of the keyframes' largest get (a few, ramped)
        ALS iterations (:mod:`.refine`); 0 turns it off.
    outside : {"hold", "linear", "none"}
        Frames before the first / after the last keyframe (see ``docs/edit-spec.md``).
    propagation : {"rotations", "local_translation", "displacement"}
        ``rotations`` is the paper's method; the others are the baselines of Figs. 4 and 3.
    handle_paths : {"rotations", "curve"}
        Paths of the moved handles between (and beyond) keyframes: ``rotations`` (default) follows the
        propagated rotations, corrected to the keyframe targets (:mod:`.paths`); ``curve`` is eq. (5)
        alone (the paper's handle trajectory editing; also what ``rotations`` falls back to).
    volume : {"offset", "none"}
        ``offset`` moves every edited frame's free vertices along their normals by one scalar per frame
        so that it encloses the input frame's volume (:mod:`.volume`; not the default: it adds folds).
    chunk_frames : int
        Frames reconstructed together (one multi-column solve); bounds memory.
    control_mesh : (Vc, Fc) or path, optional
        Closed control mesh of frame 0 for the subspace initial guess (automatic when absent; cached
        in memory and on disk, see :func:`meshseq.geometry.control.cached_control_mesh`).
    backend : str
        Sparse Cholesky backend.
    options : EditorOptions, optional
        All of the above in one record (:mod:`.options`); keyword arguments given beside it override it.
        Each option is also an attribute (``editor.iterations``; setting one replaces :attr:`options`).

    Examples
    --------
    >>> import numpy as np
    >>> from meshseq.spacetime.editor import Editor
    >>> from meshseq.spacetime.handles import HandleTarget
    >>> x, y = np.meshgrid(np.arange(6.0), np.arange(3.0))
    >>> V = np.c_[x.ravel(), y.ravel(), np.zeros(18)]
    >>> F = np.array([[r * 6 + c, r * 6 + c + 1, r * 6 + c + 7] for r in range(2) for c in range(5)]
    ...              + [[r * 6 + c, r * 6 + c + 7, r * 6 + c + 6] for r in range(2) for c in range(5)])
    >>> seq = MeshSequence(np.stack([V, V + [0, 0, 1.0], V + [0, 0, 2.0]]), F)
    >>> ed = Editor(seq, {"left": [0, 6, 12], "right": [5, 11, 17]})
    >>> ed.set_keyframe(1, {"right": HandleTarget(translate=[0, 0, 0.5])})
    >>> out = ed.propagate().sequence
    >>> out.vertices[1, [5, 11, 17]].mean(axis=0).round(6).tolist()  # the centroid reaches its target
    [5.0, 1.0, 1.5]
    """

    def __init__(self, seq: MeshSequence, handles: dict, weights: str | None = None, keyframe_method: str | None = None,
                 iterations: int | None = None, keyframe_init: str | None = None, refine_iterations: int | None = None,
                 outside: str | None = None, propagation: str | None = None, chunk_frames: int | None = None,
                 control_mesh=None, backend: str | None = None, handle_paths: str | None = None,
                 volume: str | None = None, refine_target: float | None = None, *, options: EditorOptions | None = None):
        if not isinstance(seq, MeshSequence):
            raise UsageError(f"seq: expected a MeshSequence, got {type(seq).__name__}")
        if options is not None and not isinstance(options, EditorOptions):
            raise UsageError(f"options: expected an EditorOptions, got {type(options).__name__}")
        given = dict(weights=weights, keyframe_method=keyframe_method, iterations=iterations,
                     keyframe_init=keyframe_init, refine_iterations=refine_iterations, outside=outside,
                     propagation=propagation, chunk_frames=chunk_frames, control_mesh=control_mesh, backend=backend,
                     handle_paths=handle_paths, volume=volume, refine_target=refine_target)
        #: the options (an :class:`EditorOptions`; keyword arguments override ``options``)
        self.options = EditorOptions.from_dict(given) if options is None else options.replace(**given)
        self.seq = seq
        #: ALS iterations the last propagation gave each frame by ``refine_target`` (None: none)
        self.refined: np.ndarray | None = None
        #: in-between frames the last propagation changed to undo folded triangles (refine.repair_folds)
        self.fold_repaired: np.ndarray | None = None
        self._volume_fix = None
        #: why the last propagation used eq. (5) paths although ``handle_paths="rotations"`` (None: it did not)
        self.paths_fallback: str | None = None
        self._held_systems: dict = {}
        control_mesh = self.options.control_mesh
        if control_mesh is not None:
            control_mesh = control_arrays(read_control_mesh(control_mesh))
        self._control_mesh = control_mesh
        self._transfer = None
        self._fitted_cages: dict[int, tuple] = {}
        self._quality_static: dict = {}
        #: keyframe (str) -> the ALS start it used ("linear", "subspace (transferred control mesh)", ...)
        self.keyframe_starts: dict[str, str] = {}
        self._handles: dict[str, np.ndarray] = {}
        self._keyframes: dict[int, _Keyframe] = {}
        self._solutions: dict[int, _Solution] = {}
        self._system: FrameSystem | None = None
        self._root = None
        self._deformers: dict[int, object] = {}
        self._components = None
        self.init_fallback: str | None = None
        lo, hi = seq.vertices[0].min(axis=0), seq.vertices[0].max(axis=0)
        self.diagonal = float(np.linalg.norm(hi - lo)) or 1.0
        for name, ids in dict(handles or {}).items():
            self.add_handle(name, ids)

    # ------------------------------------------------------------------ handles
    @property
    def handles(self) -> dict[str, np.ndarray]:
        """Name -> sorted vertex ids (a copy)."""
        return {k: v.copy() for k, v in self._handles.items()}

    def add_handle(self, name: str, ids) -> None:
        """Add (or replace) a handle; handles must be disjoint."""
        name = str(name)
        ids = check_handle_ids(name, ids, self.seq.n_vertices)
        for other, oids in self._handles.items():
            if other != name and np.intersect1d(ids, oids).size:
                raise UsageError(f"handle {name!r}: shares vertices with handle {other!r} (expected disjoint handles)")
        self._handles[name] = ids
        self._invalidate_system()

    def remove_handle(self, name: str) -> None:
        """Remove a handle and its targets at every keyframe."""
        if name not in self._handles:
            raise UsageError(f"handle {name!r}: no such handle (have: {', '.join(sorted(self._handles)) or 'none'})")
        del self._handles[name]
        for kf in self._keyframes.values():
            kf.targets.pop(name, None)
        self._invalidate_system()

    def _invalidate_system(self):
        self._system = None
        self._held_systems = {}
        self._volume_fix = None
        self._solutions.clear()
        self._deformers.clear()

    # ------------------------------------------------------------------ keyframes
    @property
    def keyframes(self) -> list[int]:
        """Keyframe frames, ascending."""
        return sorted(self._keyframes)

    def keyframe(self, frame: int) -> tuple[dict, tuple | None]:
        """``(targets, influence)`` of a keyframe."""
        kf = self._keyframes[int(frame)]
        return dict(kf.targets), kf.influence

    def set_keyframe(self, frame: int, targets: dict, influence=None) -> None:
        """Make ``frame`` a keyframe with ``{handle name: HandleTarget}`` (unlisted handles are held).

        Parameters
        ----------
        frame : int
        targets : dict of str to HandleTarget (or a dict with the same keys)
        influence : (first, last), optional
            Frames this keyframe reaches (inclusive; must contain ``frame``).
        """
        T = self.seq.n_frames
        if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or not 0 <= frame < T:
            raise UsageError(f"frame: expected a frame in 0..{T - 1}, got {frame!r}")
        out = {}
        for name, t in dict(targets or {}).items():
            if name not in self._handles:
                raise UsageError(f"keyframe {frame}: unknown handle {name!r} (have: {', '.join(sorted(self._handles)) or 'none'})")
            if isinstance(t, dict):
                t = HandleTarget(**t)
            if not isinstance(t, HandleTarget):
                raise UsageError(f"keyframe {frame}: handle {name!r}: expected a HandleTarget, got {type(t).__name__}")
            out[name] = t
        if influence is not None:
            a, b = (int(x) for x in influence)
            if not (0 <= a <= frame <= b):
                raise UsageError(f"influence: expected [first, last] containing frame {frame}, got {list(influence)}")
            influence = (a, min(b, T - 1))
        self._keyframes[int(frame)] = _Keyframe(out, influence)

    def remove_keyframe(self, frame: int) -> None:
        if int(frame) not in self._keyframes:
            raise UsageError(f"frame {frame} is not a keyframe (keyframes: {', '.join(map(str, self.keyframes)) or 'none'})")
        del self._keyframes[int(frame)]
        self._solutions.pop(int(frame), None)

    # ------------------------------------------------------------------ precomputation
    def _component_labels(self) -> np.ndarray:
        """Connected-component label of every vertex (computed once)."""
        if self._components is None:
            self._components = connected_components(self.seq.faces, self.seq.n_vertices)[1]
        return self._components

    def _anchor_vertices(self) -> np.ndarray:
        """One vertex of every connected component that holds no handle (else it floats), plus isolated ones."""
        F, n = self.seq.faces, self.seq.n_vertices
        lab = self._component_labels()
        used = np.zeros(n, bool)
        used[F.ravel()] = True
        hid = np.concatenate(list(self._handles.values())) if self._handles else np.zeros(0, np.int64)
        covered = np.zeros(lab.max() + 1, bool)
        covered[lab[hid]] = True
        out = [np.flatnonzero(~used)]
        for c in np.flatnonzero(~covered):
            members = np.flatnonzero((lab == c) & used)
            if members.size:
                out.append(members[:1])
        return np.unique(np.concatenate(out)).astype(np.int64)

    @property
    def system(self) -> FrameSystem:
        """The factored system (built on first use; rebuilt when the handles change)."""
        if self._system is None:
            anchors = self._anchor_vertices()
            hid = [v for v in self._handles.values()]
            con = np.unique(np.concatenate(hid + [anchors])) if (hid or anchors.size) else anchors
            if con.size == 0:
                raise ConstraintError("no handles: define at least one handle to edit the sequence")
            self._system = FrameSystem(self.seq.faces, self.seq.n_vertices, con, self.weights, backend=self.backend)
            self._rows = {name: np.searchsorted(con, ids) for name, ids in self._handles.items()}
        return self._system

    def _root_stride(self) -> int:
        """Every how many vertices the root-frame fit samples (about 2000 points)."""
        return max(1, self.seq.n_vertices // 2000)

    def _root_frames(self):
        if self._root is None:
            self._root = root_frames(self.seq.vertices, stride=self._root_stride())
        return self._root

    # ------------------------------------------------------------------ keyframe solves
    def _signature(self, frame: int) -> tuple:
        kf = self._keyframes[frame]
        items = []
        for name in sorted(kf.targets):
            t = kf.targets[name]
            items.append((name, None if t.translate is None else t.translate.tobytes(),
                          None if t.position is None else t.position.tobytes(),
                          None if t.rotation is None else t.rotation.tobytes()))
        return (tuple(items), self.keyframe_method, self.keyframe_init, self.iterations)

    def _constraints(self, frame: int) -> KeyframeConstraints:
        """:func:`.keyframes.keyframe_constraints` of a keyframe on this editor's system."""
        sys_ = self.system
        return keyframe_constraints(self.seq.vertices[frame], self.seq.faces, sys_.constrained, sys_.rings, self._rows,
                                    self._keyframes[frame].targets, self.weights)

    def _deformer(self, frame: int):
        """The subspace deformer of a keyframe and the start it stands for; checks the transferred cage."""
        d = self._deformers.get(frame)
        if d is None:
            cm, how = self._keyframe_cage(frame)
            d = Deformer(self.seq.vertices[frame], self.seq.faces, self.system.constrained, self.weights,
                         control_mesh=cm, backend=self.backend)
            d.start = how
            self._deformers[frame] = d
        return d

    def _keyframe_cage(self, frame: int):
        """``(control mesh, label)`` for a keyframe: the transferred one when it still encloses the keyframe
        (every sampled fine vertex has winding number > 1/2), else one fitted to the keyframe itself."""
        cm = self._transferred_control_mesh(frame)
        V = self.seq.vertices[frame]
        if cm is not None:
            step = max(1, V.shape[0] // CAGE_CHECK_POINTS)
            w = winding_numbers(V[::step], cm[0], cm[1])
            outside = float(np.mean(w <= INSIDE_WINDING))
            if outside == 0.0:
                return cm, "subspace (transferred control mesh)" if frame else "subspace (control mesh)"
        else:
            outside = 1.0
        if frame not in self._fitted_cages:
            self._fitted_cages[frame] = cached_control_mesh(V, self.seq.faces)
        return self._fitted_cages[frame], (f"subspace (control mesh fitted to the keyframe: {100 * outside:.1f} % of "
                                           "the vertices were outside the transferred one)")

    def _transferred_control_mesh(self, frame: int):
        """§3.2: the frame-0 control mesh carried to ``frame`` (None: let the deformer build its own)."""
        if self._transfer is None:
            V0 = self.seq.vertices[0]
            if self._control_mesh is None:
                self._control_mesh = cached_control_mesh(V0, self.seq.faces)
            Vc, Fc = self._control_mesh
            self._transfer = ControlMeshTransfer(V0, self.seq.faces, Vc, Fc)
        if frame == 0:
            return self._control_mesh
        return (self._transfer.place(self.seq.vertices[frame]), self._transfer.Fc)

    def _initial(self, frames, cons, method: str):
        """One-shot solutions ``(U, R or None)`` per keyframe for a method (als uses subspace or linear)."""
        sys_ = self.system
        Vk = self.seq.vertices[frames]
        many = method == "subspace" and self.keyframe_method == "als" and len(self._keyframes) > SUBSPACE_INIT_MAX_KEYFRAMES
        if method == "linear" or many:
            for f in frames:
                self.keyframe_starts[str(int(f))] = "linear" + (
                    f" (more than {SUBSPACE_INIT_MAX_KEYFRAMES} keyframes)" if many else "")
            return sys_.solve(Vk, None, np.stack([c.Uc for c in cons])), None
        U = np.empty_like(Vk)
        R = np.empty(Vk.shape + (3,))
        for b, f in enumerate(frames):
            try:
                d = self._deformer(f)
                if method == "two_pass":
                    U[b], R[b] = d.two_pass(cons[b].Uc)
                    self.keyframe_starts[str(int(f))] = "two_pass"
                    continue
                U[b], R[b] = d.subspace(cons[b].Uc)
                lo, hi = float(d._subspace.W.min()), float(d._subspace.W.max())
                if lo < -MVC_WEIGHT_LIMIT or hi > 1.0 + MVC_WEIGHT_LIMIT:
                    raise ArithmeticError(f"mean value coordinates in [{lo:.3g}, {hi:.3g}], beyond "
                                          f"[-{MVC_WEIGHT_LIMIT:g}, {1 + MVC_WEIGHT_LIMIT:g}]")
                self.keyframe_starts[str(int(f))] = d.start
            except (ImportError, RuntimeError, ValueError, ArithmeticError) as e:
                # no subspace solver here, no control mesh for this shape (e.g. a flat sheet) or a broken
                # one: start from the linear solution instead (ALS converges from either)
                self.init_fallback = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"[:200]
                self.keyframe_starts[str(int(f))] = f"linear (fallback: {self.init_fallback})"
                U[b] = sys_.solve(Vk[b : b + 1], None, cons[b].Uc[None])[0]
                R[b] = sys_.rotations(Vk[b : b + 1], U[b : b + 1])[0]
        return U, R

    def _solve_keyframes(self, frames, iterations: int, init="method"):
        """Solve keyframes in chunks; returns ``{frame: (U, R)}``."""
        sys_ = self.system
        out = {}
        todo = []
        for f in frames:
            kc = self._constraints(f)
            if not kc.moves:
                V = self.seq.vertices[f]
                out[f] = (V.copy(), np.broadcast_to(np.eye(3), V.shape + (3,)).copy())
            else:
                todo.append((f, kc))
        step = self._chunk()
        for s in range(0, len(todo), step):
            part = todo[s : s + step]
            fr = [f for f, _ in part]
            cons = [kc for _, kc in part]
            Vk = self.seq.vertices[fr]
            if init == "warm":
                U0 = np.stack([self._solutions[f].U if f in self._solutions else Vk[b] for b, f in enumerate(fr)])
                missing = [b for b, f in enumerate(fr) if f not in self._solutions]
                if missing:
                    Ui, _ = self._initial([fr[b] for b in missing], [cons[b] for b in missing], self._init_method())
                    U0[missing] = Ui
            else:
                U0, R0 = self._initial(fr, cons, self._init_method())
                if self.keyframe_method != "als":
                    R0 = sys_.rotations(Vk, U0) if R0 is None or self.keyframe_method == "linear" else R0
                    for b, f in enumerate(fr):
                        out[f] = (U0[b], R0[b])
                    continue
            U, R, _ = als_keyframes(sys_, Vk, cons, U0, iterations)
            for b, f in enumerate(fr):
                out[f] = (U[b], R[b])
        return out

    def _moved_handles(self, Uk, Vk):
        """:func:`.propagation.moved_handles` of this editor's constrained set."""
        return moved_handles(self.system.constrained, self._rows, Uk, Vk)

    def _key_values(self, Vk, Uk, Rk) -> np.ndarray:
        """:func:`.propagation.key_values` of this editor's mesh and propagation."""
        return key_values(Vk, Uk, Rk, self.seq.faces, self.system.rings, self.propagation)

    def _init_method(self) -> str:
        return self.keyframe_init if self.keyframe_method == "als" else self.keyframe_method

    def _chunk(self) -> int:
        return max(1, min(self.chunk_frames, CHUNK_ENTRIES // (9 * self.seq.n_vertices) or 1))

    def solve_keyframe(self, frame: int, iterations: int | None = None, init: str = "warm") -> np.ndarray:
        """Deform one keyframe (for interactive drags); returns its positions ``(n, 3)``.

        Parameters
        ----------
        frame : int
            A keyframe.
        iterations : int, optional
            ALS iterations (default: the editor's ``iterations``).
        init : {"warm", "method"}
            ``warm`` starts from this keyframe's previous solution (fast while dragging);
            ``method`` from the keyframe method's initial guess (the result :meth:`propagate` uses).
        """
        if frame not in self._keyframes:
            raise UsageError(f"frame {frame} is not a keyframe (keyframes: {', '.join(map(str, self.keyframes)) or 'none'})")
        if init not in ("warm", "method"):
            raise UsageError(f"init: expected 'warm' or 'method', got {init!r}")
        its = self.iterations if iterations is None else int(iterations)
        U, R = self._solve_keyframes([frame], its, init=init if self.keyframe_method == "als" else "method")[frame]
        canonical = init == "method" and its == self.iterations
        self._solutions[frame] = _Solution(self._signature(frame), U, R, canonical)
        return U.copy()

    def _canonical_solutions(self, frames):
        todo = [f for f in frames
                if not (f in self._solutions and self._solutions[f].canonical and self._solutions[f].signature == self._signature(f))]
        if todo:
            for f, (U, R) in self._solve_keyframes(todo, self.iterations, init="method").items():
                self._solutions[f] = _Solution(self._signature(f), U, R, True)
        return [self._solutions[f] for f in frames]

    # ------------------------------------------------------------------ propagation
    def propagate(self, progress: Callable | None = None, report: bool = True, quality: bool | None = None) -> EditResult:
        """Edit every frame from the keyframes (the steps of :mod:`.propagation`).

        Parameters
        ----------
        progress : callable, optional
            ``progress(n_done_now, total=None)`` after each chunk of frames.
        report : bool
            Compute the full report (distortion and smoothness of every frame); ``False`` keeps only
            constraint errors, counts and times (cheaper, for interactive use).
        quality : bool, optional
            Measure the shape quality of every edited frame while it is reconstructed (the report's
            ``quality`` section: volume ratio, folded triangles, edge stretch, distortion, jitter;
            :mod:`meshseq.spacetime.quality`).  Default: ``report``.

        Returns
        -------
        EditResult
            ``sequence`` (same faces, fps, groups) and ``report``.
        """
        t_all = time.perf_counter()
        seq, Vs = self.seq, self.seq.vertices
        T, n = Vs.shape[:2]
        frames = self.keyframes
        quality = report if quality is None else bool(quality)
        self.refined = self.paths_fallback = None
        if not frames:
            acc = QualityAccumulator(Vs, seq.faces) if quality else None
            rep = build_report(self, Vs, Vs.copy(), np.zeros((T, 0, 3)), np.zeros(0, np.int64), [], np.zeros(T, bool),
                               {"total": time.perf_counter() - t_all}, 0, full=report, quality=acc)
            return EditResult(seq.replace(vertices=Vs.copy(), name=seq.name), rep)
        clock = _Clock()

        with clock("factor"):
            sys_ = self.system
        # 1. keyframes (cached per keyframe while its targets and the options stay)
        with clock("keyframes"):
            sols = self._canonical_solutions(frames)
        Uk, Rk = np.stack([s.U for s in sols]), np.stack([s.R for s in sols])
        kf_idx = np.asarray(frames, dtype=np.int64)

        # 4. handle paths: eq. (5) in the root frame, then (rotations) along the propagated rotations
        with clock("trajectories"):
            C, reached = key_weights(T, [(f, self._keyframes[f].influence) for f in frames], self.outside)
            # frames that only identity keyframes reach (nothing moved there) come back exactly
            moving = np.any(Uk != Vs[kf_idx], axis=(1, 2))
            reached = reached & np.any(C[:, moving] != 0.0, axis=1)
            con = sys_.constrained
            Uc_all = Vs[:, con].copy()
            moved, cat, ids, sl = self._moved_handles(Uk, Vs[kf_idx])
            A, b = self._root_frames()
            if moved:
                Uc_all[:, cat] = handle_curves(Vs, kf_idx, Uk, ids, sl, C, reached, A, b, self.propagation)
            paths = None
            between = reached.copy()
            between[kf_idx] = False
            if moved and between.any() and self.propagation == "rotations" and self.handle_paths == "rotations":
                paths, self.paths_fallback = RotationPaths.build(self, sys_, ids, sl, moved, kf_idx, Uk, Rk, A, b)

        # 2-3. per-vertex rotations relative to the original local frames, their logarithms
        with clock("rotations"):
            keyvals = self._key_values(Vs[kf_idx], Uk, Rk)

        # 5. reconstruction of every other frame, chunk by chunk, measured on the way; refinement
        with clock("reconstruction"):
            out = Vs.copy()
            out[kf_idx] = Uk
            vfix = None
            if self.volume == "offset" and self.propagation != "displacement":
                if self._volume_fix is None:
                    self._volume_fix = VolumeCorrection(seq.faces, n, con, sys_.rings, self.diagonal)
                vfix = self._volume_fix
                out[kf_idx] = vfix.apply(Vs[kf_idx], Uk)[0]
            acc = None
            if quality:
                with clock.aside("report"):
                    acc = QualityAccumulator(Vs, seq.faces, rings=sys_.rings, static=self._quality_static)
                    acc.add(kf_idx, out[kf_idx])
            is_key = np.zeros(T, bool)
            is_key[kf_idx] = True
            todo = sys_.order_frames(Vs, np.flatnonzero(reached & ~is_key))  # cotan: repeated shapes together
            step = self._chunk()
            if paths is not None:  # moved handles where the rotations carry them (.paths)
                with clock.aside("trajectories"):
                    Uc_all[:, cat] = paths.place(Vs, todo, step, C, keyvals, Uc_all[:, cat], reached, is_key)
            if progress is not None:
                progress(0, total=int(todo.size))

            def chunk_done(ts):
                if acc is not None:
                    with clock.aside("report"):
                        acc.add(ts, out[ts])
                if progress is not None:
                    progress(int(ts.stop - ts.start) if isinstance(ts, slice) else int(ts.size))

            reconstruct_frames(sys_, Vs, seq.faces, todo, step, C, keyvals, Uc_all, out, self.propagation,
                               self.refine_iterations, vfix, paths, chunk_done)
            if self.refine_target > 0 and self.propagation != "displacement" and todo.size:
                sample = acc.ids if acc is not None else sample_ids(n)
                info = refine_where_needed(sys_, Vs, out, todo, kf_idx, self.refine_target, step, sample,
                                           estimates=None if acc is None else acc.distortion)
                self.refined = info["iterations"]
                self.fold_repaired = info["fold_repaired"]
                redo = np.flatnonzero(self.refined)
                if redo.size:
                    if vfix is not None:
                        out[redo] = vfix.apply(Vs[redo], out[redo])[0]
                    if acc is not None:
                        with clock.aside("report"):
                            acc.add(redo, out[redo])
        timings = clock.timings
        t0 = time.perf_counter()
        timings["total"] = t0 - t_all
        rep = build_report(self, Vs, out, Uc_all, con, frames, reached, timings, int(todo.size), full=report,
                           quality=acc)
        rep["timings"]["report"] = time.perf_counter() - t0 + clock.asides.get("report", 0.0)
        rep["timings"]["total"] = time.perf_counter() - t_all
        return EditResult(seq.replace(vertices=out, name=seq.name), rep)


class _Clock:
    """Wall-clock seconds per step (``with clock("step"):``).  ``with clock.aside("x"):`` inside a step takes
    that part out of the step and books it under step ``x`` when ``x`` is timed, else apart in
    :attr:`asides` (the quality measured while reconstructing belongs to the report)."""

    def __init__(self):
        self._steps: dict[str, float] = {}
        self.asides: dict[str, float] = {}

    @contextmanager
    def __call__(self, name: str):
        t0, aside0 = time.perf_counter(), sum(self.asides.values())
        try:
            yield
        finally:
            spent = time.perf_counter() - t0 - (sum(self.asides.values()) - aside0)
            self._steps[name] = self._steps.get(name, 0.0) + spent

    @contextmanager
    def aside(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.asides[name] = self.asides.get(name, 0.0) + time.perf_counter() - t0

    @property
    def timings(self) -> dict[str, float]:
        """Seconds per step, with the asides of timed steps booked to them."""
        return {k: v + self.asides.get(k, 0.0) for k, v in self._steps.items()}


def _option(name: str) -> property:
    def get(self):
        return getattr(self.options, name)

    def put(self, value):
        self.options = self.options.replace(**{name: value})

    return property(get, put, doc=f"``options.{name}`` (setting it replaces :attr:`options`, validated)")


for _name in OPTION_NAMES:
    if _name != "control_mesh":  # the Editor keeps the loaded mesh in ``_control_mesh``
        setattr(Editor, _name, _option(_name))
