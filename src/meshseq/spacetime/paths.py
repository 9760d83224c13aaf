"""Handle paths that follow the propagated rotations (the default ``handle_paths = "rotations"``).

The paper edits a handle's trajectory on its own (§3.1, eq. 5: the centroid curve, rotated by the
interpolated handle rotations) and then reconstructs every frame with the interpolated per-vertex
rotations and the handles pinned to that curve.  The two propagations disagree where the animation
changes the pose between keyframes: on the gallops a hoof's eq. (5) path lies up to 4 % of the
bounding-box diagonal from where the interpolated rotations carry it, and the reconstruction, whose
rotations are fixed, can only stretch the limb to meet it; the in-between frames then carry 3-6x the
keyframes' distortion, and ALS refinement removes it only slowly (tens of iterations), because the
error is a smooth bend over a whole limb.

Here a moved handle goes where the rotations carry it, corrected towards its keyframe targets:

1. reconstruct the frame with the interpolated rotations and only the *held* handles (never moved at
   any keyframe) pinned: ``u_free`` (the same right-hand side as the final solve; only the moved
   handles' positions are needed, and they come from the main factorization and a small dense Schur
   complement, :class:`_FreeHandles`);
2. at every keyframe the same free reconstruction from the keyframe's rotations misses the targets by
   a small ``gap_k`` (in the root frame that follows the body), which is interpolated with the same
   coefficients as everything else, ``gap(t) = Σ_k C[t, k] gap_k``;
3. each moved handle is placed rigidly (as eq. 5 places it: its vertices keep their shape) by the best
   rigid fit of its original vertices to ``u_free + gap(t)``, and the frame is reconstructed with every
   handle pinned, as before.  At keyframes this is exactly the (rigid) target.

Where the held handles do not pin every part of the mesh that holds a moved handle (no held handle
there: the free solve has no boundary condition), or with ``cotan`` weights (a second per-frame
factorization), the eq. (5) paths are used instead; :attr:`RotationPaths.reason` says why.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import cho_factor, cho_solve, solveh_banded

from ..linalg import CholeskyFactor
from ._kernels import propagated_rhs, rows_product
from .reconstruct import FrameSystem
from .rigid import from_root, rigid_fit, to_root

__all__ = ["RotationPaths", "HANDLE_PATHS"]

#: weight of the second differences when the paths' deviation from eq. (5) is smoothed in time
PATH_SMOOTHING = 0.5
#: the dense ``Z = L_ff^-1 L_fb`` (|free| x |rim|) of the moved handles is kept up to this size; past it (a
#: million vertices: a 500-vertex rim makes 4 GB) each frame solves for its free rows instead (issue 13)
Z_MAX_BYTES = 2**30
#: right-hand sides of at most this many numbers are kept from the paths' pass for the reconstruction
RHS_CACHE_ENTRIES = 32_000_000
#: ``solver.handle_paths``: "rotations" (this module), "curve" (eq. 5 only)
HANDLE_PATHS = ("rotations", "curve")


class _FreeHandles:
    """Where a reconstruction with the moved handles' vertices ``M`` unpinned puts them, from the main
    (uniform) system's factorization: no second one.

    ``M`` splits into ``b`` (next to a vertex outside ``M``) and the interior ``i`` (neighbours in ``M``
    only).  With ``f`` the main system's free vertices and ``H`` the other constrained ones (held
    handles, anchors), eliminating ``f`` (the main factor) and ``i`` (a small sparse factor) leaves the
    dense Schur complement ``S = L_bb - L_bf L_ff^-1 L_fb - L_bi L_ii^-1 L_ib`` (|b| x |b|, a handle's
    rim, made once) for ``x_b``; then ``x_i = L_ii^-1 (r_i - L_ib x_b)``, with ``r = b - L_:H u_H``.
    """

    def __init__(self, system: FrameSystem, ids: np.ndarray):
        W, d, L, _, fac = system.matrices(None)
        L = L.tocsr()
        n = system.n
        con = system.constrained
        self.n, self.F, self.rings, self.W = n, system.F, system.rings, W
        self.ids = np.asarray(ids, np.int64)
        inM = np.zeros(n, bool)
        inM[self.ids] = True
        indptr, indices = system.rings
        outside = np.zeros(n, np.int64)
        np.add.at(outside, np.repeat(np.arange(n), np.diff(indptr)), ~inM[indices])
        rim = inM & (outside > 0)
        self.pos_b = np.flatnonzero(rim[self.ids])  # rows of ids
        self.pos_i = np.flatnonzero(~rim[self.ids])
        b_ids, i_ids = self.ids[self.pos_b], self.ids[self.pos_i]
        self.b_ids, self.i_ids = b_ids, i_ids
        self.held = np.setdiff1d(con, self.ids)
        self.free, self.fac = system.free, fac
        Lf, Lb = L[self.free], L[b_ids]
        self.L_fH, self.L_bH = Lf[:, self.held].tocsr(), Lb[:, self.held].tocsr()
        self.L_bf = Lb[:, self.free].tocsr()
        self.L_bi = Lb[:, i_ids].tocsr()
        S = Lb[:, b_ids].toarray()
        #: ``Z = L_ff^-1 L_fb`` (dense, |f| x |b|): by symmetry ``L_bf L_ff^-1 r = Z^T r``, so a frame's free
        #: rows enter ``x_b`` through one small dense product instead of a triangular solve of every column
        #: (:func:`._kernels.rows_product`, which reads the free rows where they are)
        self.Z = None
        if fac is not None and b_ids.size and self.free.size * b_ids.size * 8 <= Z_MAX_BYTES:
            self.Z = np.ascontiguousarray(fac.solve(Lf[:, b_ids].toarray()))
            S -= self.L_bf @ self.Z
            self.G = np.ascontiguousarray(self.L_fH.T @ self.Z)  # (Z^T L_fH)^T, |H| x |b|
        elif fac is not None and b_ids.size:  # Z too big to keep (1M vertices: GBs): S column block by column block,
            L_fb = Lf[:, b_ids].tocsc()           # and positions() solves for the free rows of each frame instead
            step = max(1, 2**26 // (8 * max(1, self.free.size)))  # 64 MB of columns at a time
            for c in range(0, b_ids.size, step):
                S[:, c : c + step] -= self.L_bf @ fac.solve(L_fb[:, c : c + step].toarray())
        self.fac_i, self.Z_i = None, None
        if i_ids.size:
            Li = L[i_ids]
            self.fac_i = CholeskyFactor(Li[:, i_ids].tocsc(), backend=system.backend)
            self.Z_i = self.fac_i.solve(Li[:, b_ids].toarray())  # L_ii^-1 L_ib
            S -= self.L_bi @ self.Z_i
            self.Z_iT = np.ascontiguousarray(self.Z_i.T)
        self.S = cho_factor(S) if b_ids.size else None
        #: ``S^-1`` (|b| x |b|, small): a frame's ``x_b`` by one serial product instead of a LAPACK solve, whose
        #: threaded BLAS took ~10 ms a chunk on the loaded 2 cores for a 62 x 62 system
        self.S_inv_T = None if self.S is None else np.ascontiguousarray(cho_solve(self.S, np.eye(b_ids.size)).T)
        # the small dense products of positions() go through rows_product (serial), not a threaded BLAS
        self._all_held, self._all_b = np.arange(self.held.size), np.arange(b_ids.size)

    def positions(self, b: np.ndarray, U_held: np.ndarray) -> np.ndarray:
        """``(B, |M|, 3)`` for a right-hand side ``b (n, B, 3)`` and held positions ``U_held (B, |H|, 3)``."""
        B = b.shape[1]
        uH = np.ascontiguousarray(np.moveaxis(U_held, 0, 1)).reshape(self.held.size, -1)
        bb = b.reshape(self.n, -1)
        x = np.empty((self.ids.size, bb.shape[1]))
        y_i = self.fac_i.solve(np.ascontiguousarray(bb[self.i_ids])) if self.fac_i is not None else None
        if self.S is not None:
            r = bb[self.b_ids] - self.L_bH @ uH
            if self.Z is not None:  # L_bf L_ff^-1 (b_f - L_fH u_H), without solving for the free rows
                r -= rows_product(self.Z, bb, self.free) - rows_product(self.G, uH, self._all_held)
            elif self.fac is not None:
                r -= self.L_bf @ self.fac.solve(np.ascontiguousarray(bb[self.free] - self.L_fH @ uH))
            if y_i is not None:
                r = r - self.L_bi @ y_i
            x_b = rows_product(self.S_inv_T, np.ascontiguousarray(r), self._all_b)
            x[self.pos_b] = x_b
            if y_i is not None:
                x[self.pos_i] = y_i - rows_product(self.Z_iT, x_b, self._all_b)
        elif y_i is not None:
            x[self.pos_i] = y_i
        return np.moveaxis(x.reshape(self.ids.size, B, 3), 1, 0)


class RotationPaths:
    """Positions of the moved handles' vertices that follow the propagated rotations.

    Use :meth:`build`; ``None`` with a reason when the paths do not apply.

    Parameters
    ----------
    held : _FreeHandles
        The moved handles' free positions from the main system's factorization.
    held_ids : (h,) int64
        Its constrained vertices.
    ids : (k,) int64
        Vertices of the moved handles (in the order of the editor's ``cat`` rows).
    slices : list of slice
        The rows of ``ids`` of each moved handle.
    A, b : root frames of every frame (:func:`.rigid.root_frames`).
    gaps : (K, k, 3) float64
        Root-space miss of the free keyframe reconstructions.
    """

    def __init__(self, held: _FreeHandles, held_ids: np.ndarray, ids: np.ndarray, slices, A, b, gaps: np.ndarray):
        self.held, self.held_ids, self.ids, self.slices = held, held_ids, ids, list(slices)
        self.A, self.b, self.gaps = A, b, gaps

    @classmethod
    def build(cls, editor, system: FrameSystem, ids: np.ndarray, slices, moved: list, kf_idx, Uk, Rk, A, b):
        """``(RotationPaths or None, reason or None)`` for an editor's propagation."""
        if system.weights != "uniform":
            return None, "cotan weights: eq. (5) paths"
        held_names = [nm for nm in editor._handles if nm not in moved]
        parts = [editor._handles[nm] for nm in held_names] + [editor._anchor_vertices()]
        held_ids = np.unique(np.concatenate(parts)).astype(np.int64) if parts else np.zeros(0, np.int64)
        lab = editor._component_labels()
        pinned = np.zeros(lab.max() + 1, bool)
        pinned[lab[held_ids]] = True
        if held_ids.size == 0 or not pinned[lab[ids]].all():
            return None, "no held handle pins the part of the mesh a moved handle is on: eq. (5) paths"
        key = ("free", np.sort(ids).tobytes())
        held = editor._held_systems.get(key)
        if held is None:
            held = _FreeHandles(system, ids)
            editor._held_systems = {key: held}
        held_ids = held.held
        Vk = editor.seq.vertices[kf_idx]
        mats = system.matrices(Vk[0])
        rhs = system.rhs(mats, Vk, Rk)
        Uf = held.positions(rhs, Vk[:, held_ids])
        gaps = to_root(Uk[:, ids], A[kf_idx], b[kf_idx]) - to_root(Uf, A[kf_idx], b[kf_idx])
        return cls(held, held_ids, ids, slices, A, b, gaps), None

    def targets(self, ts, Vs_t: np.ndarray, rhs: np.ndarray, C_t: np.ndarray) -> np.ndarray:
        """Where the rotations carry the moved handles' vertices, corrected by the interpolated keyframe
        gaps, ``(B, k, 3)``, for frames ``ts`` whose right-hand side (of the main system, ``(n, B, 3)``)
        is ``rhs`` and interpolation coefficients ``C_t (B, K)``."""
        Uf = self.held.positions(rhs, Vs_t[:, self.held_ids])
        A, b = self.A[ts], self.b[ts]
        K = self.gaps.shape[0]
        gap = (C_t @ self.gaps.reshape(K, -1)).reshape((-1,) + self.gaps.shape[1:])
        return from_root(to_root(Uf, A, b) + gap, A, b)

    def place(self, Vs: np.ndarray, todo: np.ndarray, step: int, C: np.ndarray, keyvals: np.ndarray,
              curve: np.ndarray, reached: np.ndarray, is_key: np.ndarray, smooth: float | None = None,
              on_step=None) -> np.ndarray:
        """Positions ``(T, k, 3)`` of the moved handles' vertices in every frame.

        ``curve`` are the eq. (5) positions (exact at keyframes, the original where no keyframe
        reaches).  The targets of :meth:`targets` on the frames ``todo`` (in chunks of ``step``) differ
        from them by ``δ(t)``; ``δ`` is smoothed in time (:func:`smooth_deviation`, weight ``smooth``,
        default :data:`PATH_SMOOTHING`) with ``δ = 0`` kept at keyframes and unreached frames, so the
        paths add no jitter of their own; then each handle is placed rigidly on ``curve + δ``.
        ``on_step(done, total)``, if given, after each chunk (frames of ``todo`` done; a progress display).
        """
        dev = np.zeros_like(curve)
        keep = todo.size * Vs.shape[1] * 3 <= RHS_CACHE_ENTRIES
        self.rhs = {}
        for s in range(0, todo.size, step):
            ts = todo[s : s + step]
            Vt = Vs[ts[0] : ts[-1] + 1] if ts[-1] - ts[0] + 1 == ts.size else Vs[ts]  # a run: a view, not a copy
            rhs = propagated_rhs(self.held.W, Vt, self.held.F, self.held.rings, C[ts], keyvals)
            dev[ts] = self.targets(ts, Vt, rhs, C[ts]) - curve[ts]
            if keep:
                self.rhs[int(ts[0])] = rhs
            if on_step is not None:
                on_step(s + ts.size, todo.size)
        return self.settle(Vs[:, self.ids][todo], curve, dev, todo, smooth)  # not Vs[todo]: every vertex of every frame

    def settle(self, P: np.ndarray, curve: np.ndarray, dev: np.ndarray, todo: np.ndarray,
               smooth: float | None = None) -> np.ndarray:
        """The second half of :meth:`place`: ``dev (T, k, 3)`` (targets minus ``curve`` on the frames
        ``todo``) smoothed in time, then each handle placed rigidly on ``curve + dev``; ``P (len(todo), k, 3)``
        are the input positions of the moved handles' vertices on ``todo`` (the streamed edit gathers them)."""
        free = np.zeros(curve.shape[0], bool)
        free[todo] = True
        dev = smooth_deviation(dev, free, PATH_SMOOTHING if smooth is None else smooth)
        target = (curve + dev)[todo]
        out = curve.copy()
        for sl in self.slices:
            R, t = rigid_fit(P[:, sl], target[:, sl])
            out[todo, sl] = P[:, sl] @ np.swapaxes(R, -1, -2) + t[:, None, :]
        return out


    def take_rhs(self, first: int):
        """The right-hand side :meth:`place` computed for the chunk starting at frame ``first`` (None when
        it was not kept); the reconstruction reuses it instead of computing it again."""
        return getattr(self, "rhs", {}).pop(int(first), None)


def smooth_deviation(dev: np.ndarray, free: np.ndarray, weight: float, first: int = 0, total: int | None = None) -> np.ndarray:
    """``argmin_x Σ_t |x_t − dev_t|² + weight Σ_t |x_{t+1} − 2 x_t + x_{t−1}|²`` over the ``free`` frames,
    ``x = 0`` elsewhere (keyframes, unreached frames); ``dev (T, ...)``.

    ``first``, ``total``: ``dev`` and ``free`` are frames ``first : first + T`` of a ``total``-frame
    sequence, solved on that window alone (the principal block of the whole system: the frames outside
    held at 0), as the streamed edit does window by window (:mod:`meshseq.spec.stream`)."""
    T = dev.shape[0]
    total = T if total is None else int(total)
    out = np.zeros_like(dev)
    f = np.flatnonzero(free)
    if f.size == 0:
        return out
    if weight <= 0:
        out[f] = dev[f]
        return out
    r0, r1 = max(0, first - 2), min(total - 2, first + T)  # the second differences (frames r, r+1, r+2) touching it
    rows = np.repeat(np.arange(r0, r1), 3)
    cols = rows + np.tile([0, 1, 2], max(r1 - r0, 0))
    keep = (cols >= first) & (cols < first + T)
    vals = np.tile([1.0, -2.0, 1.0], max(r1 - r0, 0))[keep]
    D2 = sp.csr_matrix((vals, (rows[keep] - r0, cols[keep] - first)), shape=(max(r1 - r0, 0), T))
    M = (sp.identity(T) + weight * (D2.T @ D2)).tocsr()[f][:, f]
    # the frames kept are ascending, so M stays banded (half-bandwidth 2): a banded Cholesky solve
    m = f.size
    ab = np.zeros((3, m))
    for k in range(3):
        ab[2 - k, k:] = M.diagonal(k)
    X = solveh_banded(ab, np.ascontiguousarray(dev[f].reshape(m, -1)))
    out[f] = X.reshape((f.size,) + dev.shape[1:])
    return out
