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

import inspect
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..core.errors import ConstraintError, UsageError
from ..core.sequence import MeshSequence, connected_components
from ..deform import Deformer
from ..deform.subspace import control_arrays
from ..geometry.control import cached_control_mesh
from ..io import read_control_mesh
from ._clock import Clock
from .handles import HandleTarget, check_handle_ids
from .keyframe_start import keyframe_cage, start_solutions
from .keyframes import KeyframeConstraints, keyframe_constraints, keyframe_signature, solve_keyframes
from .options import OPTION_NAMES, EditorOptions
from .paths import RotationPaths
from .propagation import handle_curves, key_values, moved_handles, reached_frames, reconstruct_frames
from .quality import QualityAccumulator, sample_ids
from .reconstruct import FrameSystem
from .refine import refine_where_needed
from .report import build_report
from .roots import check_root_frames, root_stride, sequence_root_frames
from .transfer import ControlMeshTransfer
from .volume import VolumeCorrection

__all__ = ["Editor", "EditResult"]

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
    root_frames : (A, b), optional
        The sequence's root frames (:func:`meshseq.spacetime.roots.sequence_root_frames`), computed once
        for several editors of one sequence; fitted on first use when absent (the same numbers).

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
                 volume: str | None = None, refine_target: float | None = None, *, options: EditorOptions | None = None,
                 root_frames=None):
        if not isinstance(seq, MeshSequence):
            raise UsageError(f"seq: expected a MeshSequence, got {type(seq).__name__}")
        if options is not None and not isinstance(options, EditorOptions):
            raise UsageError(f"options: expected an EditorOptions, got {type(options).__name__}")
        given = dict(weights=weights, keyframe_method=keyframe_method, iterations=iterations,
                     keyframe_init=keyframe_init, refine_iterations=refine_iterations, outside=outside,
                     propagation=propagation, chunk_frames=chunk_frames, control_mesh=control_mesh, backend=backend,
                     handle_paths=handle_paths, volume=volume, refine_target=refine_target)
        #: ALS iterations the last propagation gave each frame by ``refine_target`` (None: none)
        self.refined: np.ndarray | None = None
        #: in-between frames the last propagation changed to undo folded triangles (refine.repair_folds)
        self.fold_repaired: np.ndarray | None = None
        #: why the last propagation used eq. (5) paths although ``handle_paths="rotations"`` (None: it did not)
        self.paths_fallback: str | None = None
        #: keyframe (str) -> the ALS start it used ("linear", "subspace (transferred control mesh)", ...)
        self.keyframe_starts: dict[str, str] = {}
        self.init_fallback: str | None = None
        self._handles: dict[str, np.ndarray] = {}
        self._keyframes: dict[int, _Keyframe] = {}
        self._seq: MeshSequence | None = None
        self._options: EditorOptions | None = None
        self._solutions: dict[int, _Solution] = {}
        self._deformers: dict[int, object] = {}
        self._drop_system()
        #: the options (an :class:`EditorOptions`; keyword arguments override ``options``)
        self.options = EditorOptions.from_dict(given) if options is None else options.replace(**given)
        self.seq = seq
        if root_frames is not None:  # after the sequence (setting one drops its root frames)
            self._root = check_root_frames(root_frames, seq.n_frames)
        for name, ids in dict(handles or {}).items():
            self.add_handle(name, ids)

    # ------------------------------------------------------------------ state and invalidation
    # What each cache depends on, and what drops it:
    #   sequence (``seq = ...``): everything below, and the mesh caches (components, root frames,
    #     control mesh transfer, fitted cages, quality constants);
    #   handles (add / remove) and the options ``weights`` / ``backend``: the factored system and what is
    #     built on it (held-handle systems, volume correction, subspace deformers, keyframe solutions);
    #   ``control_mesh``: the transfer, the subspace deformers and the keyframe solutions;
    #   a keyframe's targets, ``keyframe_method``, ``keyframe_init``, ``iterations``: that keyframe's
    #     solution (its signature, :func:`.keyframes.keyframe_signature`, no longer matches).
    @property
    def seq(self) -> MeshSequence:
        """The input sequence; setting another one (same vertex count) keeps handles and keyframes and
        drops every cache."""
        return self._seq

    @seq.setter
    def seq(self, seq: MeshSequence) -> None:
        if not isinstance(seq, MeshSequence):
            raise UsageError(f"seq: expected a MeshSequence, got {type(seq).__name__}")
        for name, ids in self._handles.items():
            check_handle_ids(name, ids, seq.n_vertices)
        late = [f for f in self._keyframes if f >= seq.n_frames]
        if late:
            raise UsageError(f"seq: expected at least {max(late) + 1} frames (keyframe {max(late)}), got {seq.n_frames}")
        self._seq = seq
        self._components = self._root = None
        self._fitted_cages: dict[int, tuple] = {}
        self._quality_static: dict = {}
        lo, hi = seq.vertices[0].min(axis=0), seq.vertices[0].max(axis=0)
        self.diagonal = float(np.linalg.norm(hi - lo)) or 1.0
        self._drop_cage()
        self._drop_system()

    @property
    def options(self) -> EditorOptions:
        """The :class:`EditorOptions`; setting them drops the caches the changed options invalidate."""
        return self._options

    @options.setter
    def options(self, value: EditorOptions) -> None:
        if not isinstance(value, EditorOptions):
            raise UsageError(f"options: expected an EditorOptions, got {type(value).__name__}")
        old = self._options
        if old is None or value.control_mesh is not old.control_mesh:
            cm = value.control_mesh
            self._given_cage = None if cm is None else control_arrays(read_control_mesh(cm))
            self._drop_cage()
        self._options = value
        if old is not None and (old.weights, old.backend) != (value.weights, value.backend):
            self._drop_system()

    def _drop_cage(self) -> None:
        self._cage = getattr(self, "_given_cage", None)  # the given control mesh, or built on first use
        self._transfer = None
        self._deformers.clear()
        self._solutions.clear()

    def _drop_system(self) -> None:
        self._system = None
        self._rows: dict = {}
        self._held_systems: dict = {}
        self._volume_fix = None
        self._solutions.clear()
        self._deformers.clear()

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
        self._drop_system()

    def remove_handle(self, name: str) -> None:
        """Remove a handle and its targets at every keyframe."""
        if name not in self._handles:
            raise UsageError(f"handle {name!r}: no such handle (have: {', '.join(sorted(self._handles)) or 'none'})")
        del self._handles[name]
        for kf in self._keyframes.values():
            kf.targets.pop(name, None)
        self._drop_system()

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
        return root_stride(self.seq.n_vertices)

    def _root_frames(self):
        if self._root is None:
            self._root = sequence_root_frames(self.seq.vertices)
        return self._root

    # ------------------------------------------------------------------ keyframe solves
    def _signature(self, frame: int) -> tuple:
        return keyframe_signature(self._keyframes[frame].targets, self.keyframe_method, self.keyframe_init,
                                  self.iterations)

    def _constraints(self, frame: int) -> KeyframeConstraints:
        """:func:`.keyframes.keyframe_constraints` of a keyframe on this editor's system."""
        sys_ = self.system
        return keyframe_constraints(self.seq.vertices[frame], self.seq.faces, sys_.constrained, sys_.rings, self._rows,
                                    self._keyframes[frame].targets, self.weights)

    def _deformer(self, frame: int):
        """The subspace deformer of a keyframe (cached) and the start it stands for (``.start``)."""
        d = self._deformers.get(frame)
        if d is None:
            cm, how = keyframe_cage(self.seq.vertices[frame], frame, self._transferred_control_mesh(frame),
                                    lambda: self._fitted_cage(frame))
            d = Deformer(self.seq.vertices[frame], self.seq.faces, self.system.constrained, self.weights,
                         control_mesh=cm, backend=self.backend)
            d.start = how
            self._deformers[frame] = d
        return d

    def _fitted_cage(self, frame: int):
        if frame not in self._fitted_cages:
            self._fitted_cages[frame] = cached_control_mesh(self.seq.vertices[frame], self.seq.faces)
        return self._fitted_cages[frame]

    def _transferred_control_mesh(self, frame: int):
        """§3.2: the frame-0 control mesh carried to ``frame`` (the transfer is built once)."""
        if self._transfer is None:
            V0 = self.seq.vertices[0]
            if self._cage is None:
                self._cage = cached_control_mesh(V0, self.seq.faces)
            self._transfer = ControlMeshTransfer(V0, self.seq.faces, *self._cage)
        if frame == 0:
            return self._cage
        return (self._transfer.place(self.seq.vertices[frame]), self._transfer.Fc)

    def _start(self, frames, cons):
        """:func:`.keyframe_start.start_solutions` with this editor's caches; records the starts used."""
        U, R, starts, fallback = start_solutions(self.system, self.seq.vertices[frames], frames, cons,
                                                 self._init_method(), self._deformer, len(self._keyframes),
                                                 self.keyframe_method)
        self.keyframe_starts.update(starts)
        if fallback is not None:
            self.init_fallback = fallback
        return U, R

    def _solve_keyframes(self, frames, iterations: int, init="method", repair: bool = True, on_step=None):
        """:func:`.keyframes.solve_keyframes` on this editor's system; ``{frame: (U, R)}``."""
        warm = {f: s.U for f, s in self._solutions.items()} if init == "warm" else None
        return solve_keyframes(self.system, self.seq.vertices, frames, self._constraints, self._start,
                               self.keyframe_method, iterations, self._chunk(), init=init, warm=warm,
                               repair=repair, on_step=on_step)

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

    # ------------------------------------------------------------------ the steps, for callers that run them
    # The public face of the steps :meth:`propagate` runs, for the pipelines that run them with their own
    # inputs (the streamed edit, :mod:`meshseq.spec.stream`; the modes' many-target solve,
    # :mod:`meshseq.modes._solve`): the same code as :meth:`propagate`, so their results agree with it.
    @property
    def chunk_size(self) -> int:
        """Frames reconstructed in one multi-column solve: ``chunk_frames``, capped so that a chunk's
        rotation arrays hold about ``CHUNK_ENTRIES`` (4e6) numbers (``9 n`` a frame); at least 1."""
        return self._chunk()

    def keyframe_solutions(self, frames=None) -> tuple[np.ndarray, np.ndarray]:
        """The solved keyframes as :meth:`propagate` uses them: positions ``(K, n, 3)`` and per-vertex
        rotations ``(K, n, 3, 3)`` of ``frames`` (default: :attr:`keyframes`, ascending).  Cached: a keyframe is
        solved again only when its targets or the keyframe options changed since its last canonical solve."""
        frames = self.keyframes if frames is None else [int(f) for f in frames]
        missing = [f for f in frames if f not in self._keyframes]
        if missing:
            raise UsageError(f"frames: {', '.join(map(str, missing))} not keyframes "
                             f"(keyframes: {', '.join(map(str, self.keyframes)) or 'none'})")
        sols = self._canonical_solutions(frames)
        n = self.seq.n_vertices
        if not sols:
            return np.zeros((0, n, 3)), np.zeros((0, n, 3, 3))
        return np.stack([s.U for s in sols]), np.stack([s.R for s in sols])

    def moved_handles(self, Uk, Vk):
        """The handles that keyframe positions ``Uk`` move away from the input's ``Vk`` (both ``(K, n, 3)``):
        ``(names, their rows of system.constrained concatenated, those vertices, each handle's slice of
        them)`` (:func:`.propagation.moved_handles`)."""
        return self._moved_handles(Uk, Vk)

    def reconstruct(self, key_frames, Uk, C, reached, keyvals, Uc_all, rows=None, paths=None, quality: bool = True,
                    progress: Callable | None = None, clock: Clock | None = None):
        """Step 5 and the refinement of :meth:`propagate`, on given boundary conditions.

        ``key_frames (K,)`` with their solved positions ``Uk (K, n, 3)``; ``C (T, K)`` / ``reached (T,)`` the
        keyframe weights (:func:`.interpolation.key_weights`); ``keyvals (K, 3n)``
        (:func:`.propagation.key_values`); ``Uc_all (T, c, 3)`` where every frame's constrained vertices
        (``system.constrained``) go.  ``paths`` (:class:`.paths.RotationPaths`) places the rows ``rows`` of
        ``Uc_all`` along the propagated rotations as the frames are solved, in place (None: ``Uc_all`` as
        given).
        ``quality`` measures the report's shape quality on the way; ``clock`` gets the timings.

        Returns ``(edited (T, n, 3), the frames solved, the quality accumulator or None)``; sets
        :attr:`refined` and :attr:`fold_repaired` as :meth:`propagate` does.
        """
        T, n = self.seq.vertices.shape[:2]
        key_frames = np.asarray(key_frames, dtype=np.int64).reshape(-1)
        Uk, Uc_all, C = np.asarray(Uk, float), np.asarray(Uc_all, float), np.asarray(C, float)
        K, c = key_frames.size, self.system.constrained.size
        for name, a, shape in (("Uk", Uk, (K, n, 3)), ("C", C, (T, K)), ("reached", np.asarray(reached), (T,)),
                               ("Uc_all", Uc_all, (T, c, 3))):
            if a.shape != shape:
                raise UsageError(f"reconstruct: {name} has shape {a.shape}, expected {shape}")
        if K and (key_frames.min() < 0 or key_frames.max() >= T):
            raise UsageError(f"reconstruct: key_frames must be frames of the sequence (0..{T - 1}), got {key_frames.tolist()}")
        rows = np.zeros(0, np.int64) if rows is None else np.asarray(rows, dtype=np.int64)
        return self._reconstruct(clock if clock is not None else Clock(), key_frames, Uk, C, np.asarray(reached, bool),
                                 keyvals, Uc_all, rows, paths, bool(quality), progress)

    def solve_keyframe(self, frame: int, iterations: int | None = None, init: str = "warm",
                       repair: bool = True, keep: bool = True) -> np.ndarray:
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
        repair : bool
            Finish with the fold repair (:func:`.refine.repair_folds`), as :meth:`propagate`'s keyframe
            solves do; ``False`` skips it (the intermediate poses of a drag, ~a quarter of an iteration's time).
        keep : bool
            A canonical solve (``init="method"``, the editor's iterations, ``repair``) is kept for
            :meth:`propagate`.  ``False``: :meth:`propagate` solves the keyframe again, in one batch with
            the others as a fresh editor does (a keyframe solved alone agrees with the batch to round-off,
            which the fold repair's discrete choices can amplify).
        """
        if frame not in self._keyframes:
            raise UsageError(f"frame {frame} is not a keyframe (keyframes: {', '.join(map(str, self.keyframes)) or 'none'})")
        if init not in ("warm", "method"):
            raise UsageError(f"init: expected 'warm' or 'method', got {init!r}")
        its = self.iterations if iterations is None else int(iterations)
        U, R = self._solve_keyframes([frame], its, init=init if self.keyframe_method == "als" else "method",
                                     repair=repair)[frame]
        canonical = init == "method" and its == self.iterations and repair and keep
        self._solutions[frame] = _Solution(self._signature(frame), U, R, canonical)
        return U.copy()

    def _canonical_solutions(self, frames, on_step=None):
        todo = [f for f in frames
                if not (f in self._solutions and self._solutions[f].canonical and self._solutions[f].signature == self._signature(f))]
        if todo:
            for f, (U, R) in self._solve_keyframes(todo, self.iterations, init="method", on_step=on_step).items():
                self._solutions[f] = _Solution(self._signature(f), U, R, True)
        return [self._solutions[f] for f in frames]

    # ------------------------------------------------------------------ propagation
    def propagate(self, progress: Callable | None = None, report: bool = True, quality: bool | None = None) -> EditResult:
        """Edit every frame from the keyframes (the steps of :mod:`.propagation`).

        Parameters
        ----------
        progress : callable, optional
            ``progress(n_done_now, total=None)`` after each chunk of frames (``total`` once, with 0).
            A callback that also takes ``stage`` (and ``part``) hears every stage as it starts and
            its steps: ``progress(0, stage=name, part=(done, of))`` for ``"keyframes"`` (the keyframe
            solve's steps: each batch's start, ALS iteration and fold repair; none when every keyframe's
            solution is kept from before),
            ``"handle paths"`` (root frames, eq. 5 curves, rotation paths' build: ``(1..3, 3)``), ``"rotations"``, ``"rotation paths"``, ``"refinement"``, ``"fold check"``, ``"fold repair"``,
            ``"report"``, and the frame counts with ``stage="frames"`` (:func:`staged_progress`).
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
        Vs = self.seq.vertices
        T = Vs.shape[0]
        frames = self.keyframes
        quality = report if quality is None else bool(quality)
        progress = staged_progress(progress)
        self.refined = self.paths_fallback = None
        if not frames:
            return self._unedited(t_all, report, quality)
        clock = Clock()
        with clock("factor"):
            sys_ = self.system
        # 1. keyframes (cached per keyframe while its targets and the options stay)
        progress(0, stage="keyframes")
        with clock("keyframes"):
            sols = self._canonical_solutions(frames, on_step=lambda d, n: progress(0, stage="keyframes", part=(d, n)))
        Uk, Rk = np.stack([s.U for s in sols]), np.stack([s.R for s in sols])
        kf_idx = np.asarray(frames, dtype=np.int64)

        # 4. handle paths: eq. (5) in the root frame, then (rotations) along the propagated rotations
        progress(0, stage="handle paths")
        with clock("trajectories"):
            C, reached = reached_frames(T, [(f, self._keyframes[f].influence) for f in frames], self.outside,
                                        Uk, Vs[kf_idx])
            Uc_all, cat, paths = self._handle_paths(C, reached, kf_idx, Uk, Rk,
                                                    on_step=lambda d, n: progress(0, stage="handle paths", part=(d, n)))

        # 2-3. per-vertex rotations relative to the original local frames, their logarithms
        progress(0, stage="rotations")
        with clock("rotations"):
            keyvals = self._key_values(Vs[kf_idx], Uk, Rk)

        # 5. reconstruction of every other frame, chunk by chunk, measured on the way; refinement
        with clock("reconstruction"):
            out, todo, acc = self._reconstruct(clock, kf_idx, Uk, C, reached, keyvals, Uc_all, cat, paths,
                                               quality, progress)
        timings = clock.timings
        progress(0, stage="report")
        t0 = time.perf_counter()
        timings["total"] = t0 - t_all
        rep = build_report(self, Vs, out, Uc_all, sys_.constrained, frames, reached, timings, int(todo.size),
                           full=report, quality=acc)
        rep["timings"]["report"] = time.perf_counter() - t0 + clock.asides.get("report", 0.0)
        rep["timings"]["total"] = time.perf_counter() - t_all
        return EditResult(self.seq.replace(vertices=out, name=self.seq.name), rep)

    def _unedited(self, t_all: float, report: bool, quality: bool) -> EditResult:
        """No keyframe: the input comes back, with its report."""
        seq, Vs = self.seq, self.seq.vertices
        T = Vs.shape[0]
        acc = QualityAccumulator(Vs, seq.faces) if quality else None
        rep = build_report(self, Vs, Vs.copy(), np.zeros((T, 0, 3)), np.zeros(0, np.int64), [], np.zeros(T, bool),
                           {"total": time.perf_counter() - t_all}, 0, full=report, quality=acc)
        return EditResult(seq.replace(vertices=Vs.copy(), name=seq.name), rep)

    def _handle_paths(self, C, reached, kf_idx, Uk, Rk, on_step=None):
        """Step 4: the constrained positions ``(T, c, 3)`` of every frame (eq. 5 curves of the moved handles),
        their rows ``cat`` and the rotation-following :class:`.paths.RotationPaths` (None: eq. 5 alone).
        ``on_step(done, 3)`` after the root frames, the eq. (5) curves and the rotation paths' build."""
        step = on_step if on_step is not None else (lambda d, n: None)
        sys_, Vs = self.system, self.seq.vertices
        Uc_all = Vs[:, sys_.constrained].copy()
        moved, cat, ids, sl = self._moved_handles(Uk, Vs[kf_idx])
        A, b = self._root_frames()
        step(1, 3)
        if moved:
            Uc_all[:, cat] = handle_curves(Vs, kf_idx, Uk, ids, sl, C, reached, A, b, self.propagation)
        step(2, 3)
        between = reached.copy()
        between[kf_idx] = False
        paths = None
        if moved and between.any() and self.propagation == "rotations" and self.handle_paths == "rotations":
            paths, self.paths_fallback = RotationPaths.build(self, sys_, ids, sl, moved, kf_idx, Uk, Rk, A, b)
        step(3, 3)
        return Uc_all, cat, paths

    def _reconstruct(self, clock, kf_idx, Uk, C, reached, keyvals, Uc_all, cat, paths, quality, progress):
        """Step 5 and the refinement: ``(edited (T, n, 3), the frames solved, the quality accumulator)``."""
        sys_, Vs, F = self.system, self.seq.vertices, self.seq.faces
        T, n = Vs.shape[:2]
        progress = staged_progress(progress)
        out = Vs.copy()
        out[kf_idx] = Uk
        vfix = None
        if self.volume == "offset" and self.propagation != "displacement":
            if self._volume_fix is None:
                self._volume_fix = VolumeCorrection(F, n, sys_.constrained, sys_.rings, self.diagonal)
            vfix = self._volume_fix
            out[kf_idx] = vfix.apply(Vs[kf_idx], Uk)[0]
        acc = None
        if quality:
            with clock.aside("report"):
                acc = QualityAccumulator(Vs, F, rings=sys_.rings, static=self._quality_static)
                acc.add(kf_idx, out[kf_idx])
        is_key = np.zeros(T, bool)
        is_key[kf_idx] = True
        todo = sys_.order_frames(Vs, np.flatnonzero(reached & ~is_key))  # cotan: repeated shapes together
        step = self._chunk()
        if paths is not None:  # moved handles where the rotations carry them (.paths)
            progress(0, stage="rotation paths", part=(0, int(todo.size)))
            with clock.aside("trajectories"):
                Uc_all[:, cat] = paths.place(Vs, todo, step, C, keyvals, Uc_all[:, cat], reached, is_key,
                                             on_step=lambda d, n: progress(0, stage="rotation paths", part=(d, n)))
        progress(0, total=int(todo.size), stage="frames")

        def chunk_done(ts):
            if acc is not None:
                with clock.aside("report"):
                    acc.add(ts, out[ts])
            progress(int(ts.stop - ts.start) if isinstance(ts, slice) else int(ts.size), stage="frames")

        reconstruct_frames(sys_, Vs, F, todo, step, C, keyvals, Uc_all, out, self.propagation,
                           self.refine_iterations, vfix, paths, chunk_done)
        if self.refine_target > 0 and self.propagation != "displacement" and todo.size:
            sample = acc.ids if acc is not None else sample_ids(n)
            info = refine_where_needed(sys_, Vs, out, todo, kf_idx, self.refine_target, step, sample,
                                       estimates=None if acc is None else acc.distortion,
                                       on_step=lambda stage, done, of: progress(0, stage=stage, part=(done, of)))
            self.refined = info["iterations"]
            self.fold_repaired = info["fold_repaired"]
            clock.part("fold_repair", info["repair_seconds"])  # of the reconstruction's time
            redo = np.flatnonzero(self.refined)
            if redo.size:
                if vfix is not None:
                    out[redo] = vfix.apply(Vs[redo], out[redo])[0]
                if acc is not None:
                    with clock.aside("report"):
                        acc.add(redo, out[redo])
        return out, todo, acc


def staged_progress(progress: Callable | None) -> Callable:
    """``progress`` as the propagation calls it: ``report(n_done_now, total=None, stage=None, part=None)``.

    A callback that takes ``stage`` (or ``**kwargs``) gets every call, with its stage, and ``part``
    where it takes that too; one that does not gets the frame counts only, as before stages existed
    (``progress(n)``, ``progress(0, total=total)``).  None: a callback that does nothing."""
    if progress is None:
        return _no_progress
    if getattr(progress, "_staged", False):
        return progress
    try:
        params = inspect.signature(progress).parameters
    except (TypeError, ValueError):
        params = {}
    kw = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    takes_stage, takes_part = kw or "stage" in params, kw or "part" in params

    def report(n_done_now: int = 0, total: int | None = None, stage: str | None = None, part=None) -> None:
        extra = {}
        if takes_stage:
            extra["stage"] = stage
            if takes_part and part is not None:
                extra["part"] = part
        elif stage not in (None, "frames"):
            return  # a stage note: nothing for a callback that counts frames only
        if total is not None:
            progress(n_done_now, total=total, **extra)
        else:
            progress(n_done_now, **extra)

    report._staged = True
    return report


def _no_progress(n_done_now: int = 0, total: int | None = None, stage: str | None = None, part=None) -> None:
    return None


_no_progress._staged = True


def _option(name: str) -> property:
    def get(self):
        return getattr(self.options, name)

    def put(self, value):
        self.options = self.options.replace(**{name: value})

    return property(get, put, doc=f"``options.{name}`` (setting it replaces :attr:`options`, validated)")


for _name in OPTION_NAMES:
    if _name != "control_mesh":  # the Editor keeps the loaded mesh in ``_cage`` (set ``options`` to change it)
        setattr(Editor, _name, _option(_name))
