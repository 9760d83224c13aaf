"""Shape-quality measures of an edited sequence against its input, frame by frame.

The same functions serve the edit report (fed chunk by chunk during propagation, no second pass),
the real-data tests and ``benchmarks/bench_quality.py``:

- :func:`volumes`: enclosed volume per frame (boundary loops closed by a fan around their centroid,
  so an almost-closed mesh such as the horse with its slit hoof still has a volume);
- :func:`folded_faces`: triangles whose normal turned by more than 90° against the same triangle of
  the input frame (a fold-over the edit made, not one the input already had); :func:`unstable_faces`
  marks the triangles that flip in the input itself within :data:`UNSTABLE_WINDOW` frames (slivers of
  captured or transferred meshes: on the gallops hundreds flip between consecutive input frames), and
  ``folded_faces.beyond_input`` counts the folds on the other ones;
- :func:`edge_stretch`: ``|log(l / l0)|`` of every edge against the input frame;
- :func:`sampled_distortion`: eq. (2) energy with optimal rotations over the rest's ``sum w |e|^2``,
  on a sample of one-rings (the whole mesh: :meth:`.reconstruct.FrameSystem.distortion`);
- :func:`jitter`: mean second difference of the positions (as the report's smoothness).

:class:`QualityAccumulator` collects them for chunks of frames; :func:`measure` is the one-call form.
"""

from __future__ import annotations

import numpy as np

from ..geometry import one_rings
from ..geometry.control import close_holes
from ..rotations import fit_rotations
from ..core.jit import HAVE_NUMBA, use_numba
from ..core.tolerances import DEGENERATE_AREA_RTOL

__all__ = ["volumes", "folded_faces", "edge_stretch", "stretch_histogram", "histogram_percentiles",
           "sampled_distortion", "sample_ids", "folded_mask", "unstable_faces", "jitter", "temporal", "QualityAccumulator", "measure", "STRETCH_PERCENTILES", "summary_lines"]

#: a triangle whose input normal flips between frame t and t +- d (d <= this) is unstable at t
UNSTABLE_WINDOW = 2

#: percentiles of ``|log(l / l0)|`` kept per frame
STRETCH_PERCENTILES = (50, 95, 99)

#: stretch histogram: bins of |log(l/l0)| over [0, STRETCH_HIST_MAX) (the last bin holds the rest)
STRETCH_HIST_MAX = 2.0
STRETCH_BINS = 800
#: the fused pass takes a sampled ring's residual from Horn's top eigenvalue when its derivative gap is above
#: this times ||S||^3 (else from the rotation and the ring: a nearly repeated top eigenvalue, a fold)
TOP_SEPARATION = 1e-3
#: stretch bins the fused pass finds by comparisons, not a logarithm per edge (most edges are in the first few)
STRETCH_FAST_BINS = 12
#: the report's distortion is estimated on at most this many vertices (every k-th one)
DISTORTION_SAMPLE = 1500

if HAVE_NUMBA:  # the fused kernels; without numba the separate numpy measures run
    import numba as nb

    from ..rotations.fit import _horn_quartic, _qcp_one

    @nb.njit(cache=True, inline="always")
    def _horn_top(S):
        """``(lam, ok)``: ``lam = max_R tr(R^T S)``, Horn's top eigenvalue of the quaternion matrix of ``S``, by
        Newton from above on its characteristic quartic (:func:`meshseq.rotations.fit._horn_quartic`);
        ``ok``: the root is simple enough (``|p'(lam)| > TOP_SEPARATION ||S||^3``) for ``lam`` to be exact to
        ~1e-15 relative, so that ``sum |e_u|^2 + |e_v|^2 - 2 lam`` is the ring's residual."""
        f2, lam, dp, _n00, _n01, _n02, _n03, _n11, _n12, _n13, _n22, _n23, _n33 = _horn_quartic(S)
        if f2 == 0.0:
            return 0.0, True
        return lam, dp > TOP_SEPARATION * f2 * np.sqrt(f2)

    @nb.njit(cache=True, inline="always")
    def _volume_normal(V, t, a, b, c, o):
        """Volume term about ``o`` (6x the tetrahedron's) and the doubled-area normal ``n`` of face ``(a, b, c)``
        of frame ``t``; one cross product: ``a . (b x c) = a . ((b - a) x (c - a)) = a . n`` (points about ``o``)."""
        ax = V[t, a, 0] - o[0]; ay = V[t, a, 1] - o[1]; az = V[t, a, 2] - o[2]
        e1x = V[t, b, 0] - V[t, a, 0]; e1y = V[t, b, 1] - V[t, a, 1]; e1z = V[t, b, 2] - V[t, a, 2]
        e2x = V[t, c, 0] - V[t, a, 0]; e2y = V[t, c, 1] - V[t, a, 1]; e2z = V[t, c, 2] - V[t, a, 2]
        nx = e1y * e2z - e1z * e2y; ny = e1z * e2x - e1x * e2z; nz = e1x * e2y - e1y * e2x
        return ax * nx + ay * ny + az * nz, nx, ny, nz

    @nb.njit(cache=True, inline="always")
    def _normal_dot(V, W, a, b, c):
        e1x = V[b, 0] - V[a, 0]; e1y = V[b, 1] - V[a, 1]; e1z = V[b, 2] - V[a, 2]
        e2x = V[c, 0] - V[a, 0]; e2y = V[c, 1] - V[a, 1]; e2z = V[c, 2] - V[a, 2]
        nx = e1y * e2z - e1z * e2y; ny = e1z * e2x - e1x * e2z; nz = e1x * e2y - e1y * e2x
        e1x = W[b, 0] - W[a, 0]; e1y = W[b, 1] - W[a, 1]; e1z = W[b, 2] - W[a, 2]
        e2x = W[c, 0] - W[a, 0]; e2y = W[c, 1] - W[a, 1]; e2z = W[c, 2] - W[a, 2]
        mx = e1y * e2z - e1z * e2y; my = e1z * e2x - e1x * e2z; mz = e1x * e2y - e1y * e2x
        return nx * mx + ny * my + nz * mz, nx * nx + ny * ny + nz * nz

    @nb.njit(cache=True, parallel=True)
    def _fold_mask_nb(Vin, Vout, F, min_area2, out):
        for t in nb.prange(Vin.shape[0]):
            for f in range(F.shape[0]):
                dot, area2 = _normal_dot(Vin[t], Vout[t], F[f, 0], F[f, 1], F[f, 2])
                out[t, f] = area2 > min_area2 and dot < 0.0

    @nb.njit(cache=True, inline="always")
    def _flips_nearby(Vs, t, a, b, c, window):
        """Whether the input normal of face ``(a, b, c)`` at frame ``t`` points against its normal at some ``t ± d``, ``d <= window``."""
        T = Vs.shape[0]
        for d in range(1, window + 1):
            for u in (t - d, t + d):
                if 0 <= u < T:
                    dd, _ = _normal_dot(Vs[t], Vs[u], a, b, c)
                    if dd < 0.0:
                        return True
        return False

    @nb.njit(cache=True, parallel=True)
    def _beyond_nb(Vs, frames, Vout, F, min_area2, window, out):
        for r in nb.prange(frames.shape[0]):
            t = frames[r]
            cnt = 0
            for f in range(F.shape[0]):
                a, b, c = F[f, 0], F[f, 1], F[f, 2]
                dot, area2 = _normal_dot(Vs[t], Vout[r], a, b, c)
                if area2 > min_area2 and dot < 0.0 and not _flips_nearby(Vs, t, a, b, c, window):
                    cnt += 1
            out[r] = cnt

    @nb.njit(cache=True, parallel=True)
    def _unstable_nb(Vs, frames, F, window, out):
        for r in nb.prange(frames.shape[0]):
            t = frames[r]
            for f in range(F.shape[0]):
                out[r, f] = _flips_nearby(Vs, t, F[f, 0], F[f, 1], F[f, 2], window)

    @nb.njit(cache=True, parallel=True)
    def _stretch_nb(Vin, Vout, E, hmax, hist, smax):
        nb_ = hist.shape[1]
        for t in nb.prange(Vin.shape[0]):
            m = 0.0
            for k in range(E.shape[0]):
                i, j = E[k, 0], E[k, 1]
                dx = Vin[t, j, 0] - Vin[t, i, 0]; dy = Vin[t, j, 1] - Vin[t, i, 1]; dz = Vin[t, j, 2] - Vin[t, i, 2]
                l0 = np.sqrt(dx * dx + dy * dy + dz * dz)
                dx = Vout[t, j, 0] - Vout[t, i, 0]; dy = Vout[t, j, 1] - Vout[t, i, 1]; dz = Vout[t, j, 2] - Vout[t, i, 2]
                l1 = np.sqrt(dx * dx + dy * dy + dz * dz)
                s = abs(np.log(l1 / l0)) if l0 > 0.0 and l1 > 0.0 else 0.0
                if s > m:
                    m = s
                b = int(s / hmax * nb_)
                if b >= nb_:
                    b = nb_ - 1
                hist[t, b] += 1
            smax[t] = m

    @nb.njit(cache=True, parallel=True)
    def _sampled_cov_nb(indptr, indices, Vs, Us, ids, out):
        for t in nb.prange(Vs.shape[0]):
            for r in range(ids.shape[0]):
                i = ids[r]
                for a in range(3):
                    for b in range(3):
                        out[t, r, a, b] = 0.0
                for k in range(indptr[i], indptr[i + 1]):
                    j = indices[k]
                    for a in range(3):
                        d = Us[t, j, a] - Us[t, i, a]
                        for b in range(3):
                            out[t, r, a, b] += d * (Vs[t, j, b] - Vs[t, i, b])

    @nb.njit(cache=True, parallel=True)
    def _sampled_energy_nb(indptr, indices, Vs, Us, R, ids, e, rest):
        for t in nb.prange(Vs.shape[0]):
            acc = 0.0; racc = 0.0
            for r in range(ids.shape[0]):
                i = ids[r]
                for k in range(indptr[i], indptr[i + 1]):
                    j = indices[k]
                    ex = Vs[t, j, 0] - Vs[t, i, 0]; ey = Vs[t, j, 1] - Vs[t, i, 1]; ez = Vs[t, j, 2] - Vs[t, i, 2]
                    for a in range(3):
                        ra = Us[t, j, a] - Us[t, i, a] - (R[t, r, a, 0] * ex + R[t, r, a, 1] * ey + R[t, r, a, 2] * ez)
                        acc += ra * ra
                    racc += ex * ex + ey * ey + ez * ez
            e[t] = acc
            rest[t] = racc

    @nb.njit(cache=True, inline="always")
    def _fan_term(W, t, p, q, o, m):
        """``(w_p - o) . ((w_q - o) x m)`` of frame ``t``: a closing fan face's volume term (``m`` its apex, less ``o``)."""
        ax = W[t, p, 0] - o[0]; ay = W[t, p, 1] - o[1]; az = W[t, p, 2] - o[2]
        bx = W[t, q, 0] - o[0]; by = W[t, q, 1] - o[1]; bz = W[t, q, 2] - o[2]
        return ax * (by * m[2] - bz * m[1]) + ay * (bz * m[0] - bx * m[2]) + az * (bx * m[1] - by * m[0])

    @nb.njit(cache=True, inline="always")
    def _stretch_bin(q0, q1, up, lo, nfast, hmax, nbins):
        """Bin of ``|log(l1/l0)| = |log(q1/q0)| / 2`` (``q`` squared lengths) and the ratio ``q1/q0`` (1 for a
        zero-length edge, bin 0): the first ``nfast`` bins by comparisons against their bounds, the rest by a
        logarithm."""
        if not (q0 > 0.0 and q1 > 0.0):
            return 0, 1.0
        rr = q1 / q0
        if rr >= 1.0:
            for b in range(1, nfast + 1):
                if rr < up[b]:
                    return b - 1, rr
        else:
            for b in range(1, nfast + 1):
                if rr > lo[b]:
                    return b - 1, rr
        bn = int(0.5 * abs(np.log(rr)) / hmax * nbins)
        return (bn if bn < nbins else nbins - 1), rr

    @nb.njit(cache=True, parallel=True)
    def _frame_quality_nb(Vin, Vout, F, min_area2, loop_ptr, loop_idx, fan_ptr, fan0, fan1, E, hmax,
                          indptr, indices, ids, vol_in, vol_out, folds, hist, smax, dist_e, dist_r, ring_stretch):
        """Everything :meth:`QualityAccumulator.add` measures of a frame in one pass over it (frames in
        parallel), while the frame's input and output sit in cache: volumes (the closing fans of
        ``_Closure`` included) and folds (as :func:`volumes` + :func:`folded_faces`), the stretch histogram (as
        ``_stretch_nb``) and the sampled distortion (``_sampled_cov_nb``, the rotation fit, then
        ``_sampled_energy_nb``, per vertex: no ``(B, s, 3, 3)`` arrays)."""
        B, n = Vin.shape[0], Vin.shape[1]
        nbins = hist.shape[1]
        nfast = min(STRETCH_FAST_BINS, nbins)
        up = np.empty(nfast + 1); lo = np.empty(nfast + 1)  # the ratio bounds g^b, g^-b of the first bins
        for b in range(nfast + 1):
            up[b] = np.exp(2.0 * hmax * b / nbins)
            lo[b] = np.exp(-2.0 * hmax * b / nbins)
        for t in nb.prange(B):
            ci = np.zeros(3); co = np.zeros(3)
            for i in range(n):
                for a in range(3):
                    ci[a] += Vin[t, i, a]; co[a] += Vout[t, i, a]
            ci /= n; co /= n
            vi = 0.0; vo = 0.0; cnt = 0
            for f in range(F.shape[0]):
                a, b, c = F[f, 0], F[f, 1], F[f, 2]
                dv, nx, ny, nz = _volume_normal(Vin, t, a, b, c, ci)
                vi += dv
                dv, mx, my, mz = _volume_normal(Vout, t, a, b, c, co)
                vo += dv
                if nx * nx + ny * ny + nz * nz > min_area2 and nx * mx + ny * my + nz * mz < 0.0:
                    cnt += 1
            # the fans closing boundary loops (face (fan0, fan1, loop centroid)), about the same centroid
            for k in range(loop_ptr.size - 1):
                mi = np.zeros(3); mo = np.zeros(3)
                m = loop_ptr[k + 1] - loop_ptr[k]
                for r in range(loop_ptr[k], loop_ptr[k + 1]):
                    j = loop_idx[r]
                    for a in range(3):
                        mi[a] += Vin[t, j, a]; mo[a] += Vout[t, j, a]
                for a in range(3):
                    mi[a] = mi[a] / m - ci[a]; mo[a] = mo[a] / m - co[a]
                for r in range(fan_ptr[k], fan_ptr[k + 1]):
                    p, q = fan0[r], fan1[r]
                    vi += _fan_term(Vin, t, p, q, ci, mi)
                    vo += _fan_term(Vout, t, p, q, co, mo)
            vol_in[t] = vi / 6.0
            vol_out[t] = vo / 6.0
            folds[t] = cnt
            # edge stretch histogram: bin k of |log(l1/l0)| = |log(q1/q0)| / 2 holds the ratios r = q1/q0 with
            # g^k <= r < g^(k+1) (or g^-(k+1) < r <= g^-k), g = exp(2 hmax / nbins): the first STRETCH_FAST_BINS
            # bins (most edges) by comparisons against those bounds, the rest by a logarithm; the maximum
            # from the largest and smallest ratio (no logarithm per edge)
            rmax = 1.0; rmin = 1.0
            if not ring_stretch:
                for k in range(E.shape[0]):
                    i, j = E[k, 0], E[k, 1]
                    dx = Vin[t, j, 0] - Vin[t, i, 0]; dy = Vin[t, j, 1] - Vin[t, i, 1]; dz = Vin[t, j, 2] - Vin[t, i, 2]
                    q0 = dx * dx + dy * dy + dz * dz
                    dx = Vout[t, j, 0] - Vout[t, i, 0]; dy = Vout[t, j, 1] - Vout[t, i, 1]; dz = Vout[t, j, 2] - Vout[t, i, 2]
                    q1 = dx * dx + dy * dy + dz * dz
                    bn, rr = _stretch_bin(q0, q1, up, lo, nfast, hmax, nbins)
                    rmax = max(rmax, rr); rmin = min(rmin, rr)
                    hist[t, bn] += 1
            # sampled distortion of each sampled one-ring: sum |e_u - R e_v|^2 = sum |e_u|^2 + |e_v|^2 - 2 tr(R^T S)
            # with tr(R^T S) = Horn's top eigenvalue at the best R (no rotation, no second pass over the ring);
            # a ring whose top eigenvalue is not well separated (a fold) gets the rotation and the residuals
            S = np.empty((3, 3)); R = np.empty((3, 3)); A4 = np.empty((4, 4)); V4 = np.empty((4, 4))
            acc = 0.0; racc = 0.0
            for r in range(ids.shape[0]):
                i = ids[r]
                for a in range(3):
                    for b in range(3):
                        S[a, b] = 0.0
                su = 0.0; sv = 0.0
                for k in range(indptr[i], indptr[i + 1]):
                    j = indices[k]
                    ex = Vin[t, j, 0] - Vin[t, i, 0]; ey = Vin[t, j, 1] - Vin[t, i, 1]; ez = Vin[t, j, 2] - Vin[t, i, 2]
                    q0 = ex * ex + ey * ey + ez * ez
                    q1 = 0.0
                    for a in range(3):
                        d = Vout[t, j, a] - Vout[t, i, a]
                        su += d * d
                        q1 += d * d
                        S[a, 0] += d * ex; S[a, 1] += d * ey; S[a, 2] += d * ez
                    sv += q0
                    if ring_stretch:  # the sampled rings' edges are the stretch sample: lengths already here
                        bn, rr = _stretch_bin(q0, q1, up, lo, nfast, hmax, nbins)
                        rmax = max(rmax, rr); rmin = min(rmin, rr)
                        hist[t, bn] += 1
                racc += sv
                lam, ok = _horn_top(S)
                if ok:
                    e = su + sv - 2.0 * lam
                    acc += e if e > 0.0 else 0.0
                    continue
                _qcp_one(S, R, A4, V4)
                for k in range(indptr[i], indptr[i + 1]):
                    j = indices[k]
                    ex = Vin[t, j, 0] - Vin[t, i, 0]; ey = Vin[t, j, 1] - Vin[t, i, 1]; ez = Vin[t, j, 2] - Vin[t, i, 2]
                    for a in range(3):
                        ra = Vout[t, j, a] - Vout[t, i, a] - (R[a, 0] * ex + R[a, 1] * ey + R[a, 2] * ez)
                        acc += ra * ra
            dist_e[t] = acc
            dist_r[t] = racc
            smax[t] = 0.5 * max(np.log(rmax), -np.log(rmin))

    @nb.njit(cache=True)
    def _moved_nb(Vs, out, moved, edited):
        for t in range(Vs.shape[0]):
            for i in range(Vs.shape[1]):
                if Vs[t, i, 0] != out[t, i, 0] or Vs[t, i, 1] != out[t, i, 1] or Vs[t, i, 2] != out[t, i, 2]:
                    moved[i] = True
                    edited[t] = True

    @nb.njit(cache=True, parallel=True)
    def _second_diff_nb(Vs, out, moved, res):
        # res[t] = (mean over all vertices of |2nd diff| of Vs, of out, then the same over moved vertices)
        T, n = Vs.shape[0], Vs.shape[1]
        for t in nb.prange(1, T - 1):
            a = 0.0; b = 0.0; c = 0.0; d = 0.0; k = 0
            for i in range(n):
                x = Vs[t + 1, i, 0] - 2 * Vs[t, i, 0] + Vs[t - 1, i, 0]
                y = Vs[t + 1, i, 1] - 2 * Vs[t, i, 1] + Vs[t - 1, i, 1]
                z = Vs[t + 1, i, 2] - 2 * Vs[t, i, 2] + Vs[t - 1, i, 2]
                si = np.sqrt(x * x + y * y + z * z)
                x = out[t + 1, i, 0] - 2 * out[t, i, 0] + out[t - 1, i, 0]
                y = out[t + 1, i, 1] - 2 * out[t, i, 1] + out[t - 1, i, 1]
                z = out[t + 1, i, 2] - 2 * out[t, i, 2] + out[t - 1, i, 2]
                so = np.sqrt(x * x + y * y + z * z)
                a += si; b += so
                if moved[i]:
                    c += si; d += so; k += 1
            res[t, 0] = a / n; res[t, 1] = b / n
            res[t, 2] = c / k if k else 0.0
            res[t, 3] = d / k if k else 0.0


class _Closure:
    """Faces that close the boundary loops of ``F`` (fan around each loop's centroid), once per connectivity."""

    def __init__(self, F: np.ndarray, n: int):
        # a closed mesh (every edge in two faces) has nothing to close: skip the loop search
        E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
        key = np.sort(E[:, 0].astype(np.int64) * n + E[:, 1])
        single = np.ones(key.size, bool)
        if key.size > 1:
            same = key[1:] == key[:-1]
            single[1:] &= ~same
            single[:-1] &= ~same
        self.loop_ptr = np.zeros(1, np.int64)  # the loops and fan edges flattened, for the fused kernel
        self.loop_idx = self.fan0 = self.fan1 = np.zeros(0, np.int64)
        self.fan_ptr = np.zeros(1, np.int64)
        if not single.any():
            self.F, self.n, self.extra, self.n_fan = F, n, 0, 0
            return
        probe = np.zeros((n, 3))
        V2, F2 = close_holes(probe, F)
        self.F = F2
        self.n = n
        self.extra = V2.shape[0] - n
        self.n_fan = len(F2) - len(F)
        if self.extra:
            new = F2[len(F):]
            # loop of extra vertex k: the other vertices of the fan faces around it
            self.loops = []
            self.fan_edges = []
            for k in range(self.extra):
                fan = new[np.any(new == n + k, axis=1)]
                self.loops.append(np.unique(fan[fan < n]))
                self.fan_edges.append((fan[:, 1].copy(), fan[:, 0].copy()))  # faces (b, a, centroid)
            cat = lambda parts: np.concatenate(parts).astype(np.int64)
            self.loop_ptr = np.cumsum([0] + [lp.size for lp in self.loops]).astype(np.int64)
            self.loop_idx = cat(self.loops)
            self.fan_ptr = np.cumsum([0] + [a.size for a, _ in self.fan_edges]).astype(np.int64)
            self.fan0, self.fan1 = cat([b for _, b in self.fan_edges]), cat([a for a, _ in self.fan_edges])

    def close(self, Vs: np.ndarray) -> np.ndarray:
        if not self.extra:
            return Vs
        C = np.stack([Vs[:, loop].mean(axis=1) for loop in self.loops], axis=1)
        return np.concatenate([Vs, C], axis=1)


def volumes(Vs: np.ndarray, F: np.ndarray, _closure: _Closure | None = None) -> np.ndarray:
    """Enclosed (signed) volume of every frame ``Vs (B, n, 3)``, holes closed by fans; ``(B,)``."""
    Vs = np.asarray(Vs, dtype=np.float64)
    cl = _closure if _closure is not None else _Closure(np.asarray(F, np.int64), Vs.shape[1])
    c = Vs.mean(axis=1, keepdims=True)  # about the centroid: less cancellation
    X = cl.close(Vs) - c
    Fc = cl.F
    a, b, d = X[:, Fc[:, 0]], X[:, Fc[:, 1]], X[:, Fc[:, 2]]
    return np.einsum("bfi,bfi->b", a, np.cross(b, d)) / 6.0


def _face_normals(Vs: np.ndarray, F: np.ndarray) -> np.ndarray:
    return np.cross(Vs[:, F[:, 1]] - Vs[:, F[:, 0]], Vs[:, F[:, 2]] - Vs[:, F[:, 0]])


def _min_area2(Vs: np.ndarray) -> float:
    """Squared doubled area below which an input triangle counts as degenerate (not tested for folds)."""
    diag = float(np.linalg.norm(Vs[0].max(axis=0) - Vs[0].min(axis=0))) or 1.0
    return (2.0 * DEGENERATE_AREA_RTOL * diag * diag) ** 2


def folded_faces(Vin: np.ndarray, Vout: np.ndarray, F: np.ndarray, min_area2: float | None = None) -> np.ndarray:
    """Per frame, the number of triangles whose normal points against the input's (``n_in · n_out < 0``);
    triangles degenerate in the input (``tolerances.DEGENERATE_AREA_RTOL``) are not counted.
    ``Vin, Vout (B, n, 3) -> (B,) int``."""
    Ni, No = _face_normals(Vin, F), _face_normals(Vout, F)
    ai = np.einsum("bfi,bfi->bf", Ni, Ni)
    ok = ai > (_min_area2(Vin) if min_area2 is None else min_area2)
    return np.count_nonzero((np.einsum("bfi,bfi->bf", Ni, No) < 0) & ok, axis=1)


def folded_mask(Vin: np.ndarray, Vout: np.ndarray, F: np.ndarray, unstable: np.ndarray | None = None) -> np.ndarray:
    """``(B, m)`` bool: the triangles :func:`folded_faces` counts, less ``unstable (B, m)`` when given
    (:func:`unstable_faces` of the same frames: what ``folded_faces.beyond_input`` counts)."""
    if use_numba():
        out = np.empty((Vin.shape[0], F.shape[0]), np.bool_)
        _fold_mask_nb(np.ascontiguousarray(Vin, np.float64), np.ascontiguousarray(Vout, np.float64),
                      np.ascontiguousarray(F, np.int64), _min_area2(Vin), out)
    else:
        Ni, No = _face_normals(Vin, F), _face_normals(Vout, F)
        out = (np.einsum("bfi,bfi->bf", Ni, No) < 0) & (np.einsum("bfi,bfi->bf", Ni, Ni) > _min_area2(Vin))
    return out if unstable is None else out & ~unstable


def unstable_faces(Vs: np.ndarray, F: np.ndarray, frames, window: int = UNSTABLE_WINDOW) -> np.ndarray:
    """``(len(frames), m)`` bool: triangles whose normal in the input ``Vs (T, n, 3)`` points against its
    normal at frame ``t`` in some frame ``t ± d``, ``1 <= d <= window``."""
    frames = np.asarray(frames, np.int64)
    if use_numba():
        out = np.empty((frames.size, F.shape[0]), np.bool_)
        _unstable_nb(np.ascontiguousarray(Vs, np.float64), frames, np.ascontiguousarray(F, np.int64), int(window), out)
        return out
    T = Vs.shape[0]
    N = _face_normals(Vs[frames], F)
    out = np.zeros(N.shape[:2], bool)
    for d in range(1, int(window) + 1):
        for sgn in (-1, 1):
            u = frames + sgn * d
            ok = (u >= 0) & (u < T)
            if ok.any():
                M = _face_normals(Vs[u[ok]], F)
                out[ok] |= np.einsum("bfi,bfi->bf", N[ok], M) < 0
    return out


def edge_stretch(Vin: np.ndarray, Vout: np.ndarray, E: np.ndarray) -> np.ndarray:
    """``|log(l / l0)|`` of edges ``E (k, 2)`` for frames ``(B, n, 3)``; ``(B, k)`` (0 for zero-length edges)."""
    l0 = np.linalg.norm(Vin[:, E[:, 1]] - Vin[:, E[:, 0]], axis=2)
    l1 = np.linalg.norm(Vout[:, E[:, 1]] - Vout[:, E[:, 0]], axis=2)
    ok = (l0 > 0) & (l1 > 0)
    return np.where(ok, np.abs(np.log(np.where(ok, l1, 1.0) / np.where(ok, l0, 1.0))), 0.0)


def stretch_histogram(Vin: np.ndarray, Vout: np.ndarray, E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Histogram ``(B, STRETCH_BINS)`` of :func:`edge_stretch` over ``[0, STRETCH_HIST_MAX)`` (the last bin
    holds the rest) and its maximum ``(B,)``, without the ``(B, k)`` array when numba is there."""
    B = Vin.shape[0]
    hist = np.zeros((B, STRETCH_BINS), np.int64)
    if use_numba():
        smax = np.empty(B)
        _stretch_nb(np.ascontiguousarray(Vin), np.ascontiguousarray(Vout), E, STRETCH_HIST_MAX, hist, smax)
        return hist, smax
    s = edge_stretch(Vin, Vout, E)
    idx = np.minimum((s / STRETCH_HIST_MAX * STRETCH_BINS).astype(np.int64), STRETCH_BINS - 1)
    for t in range(B):
        hist[t] = np.bincount(idx[t], minlength=STRETCH_BINS)
    return hist, s.max(axis=1)


def histogram_percentiles(hist: np.ndarray, percentiles=STRETCH_PERCENTILES) -> np.ndarray:
    """Upper edge of the bin holding each percentile, ``(B, len(percentiles))`` (conservative by at most one
    bin, ``STRETCH_HIST_MAX / STRETCH_BINS``)."""
    cum = np.cumsum(hist, axis=1)
    tot = cum[:, -1:]
    out = np.empty((hist.shape[0], len(percentiles)))
    for k, p in enumerate(percentiles):
        b = np.argmax(cum >= np.ceil(p / 100.0 * tot), axis=1)
        out[:, k] = (b + 1) * (STRETCH_HIST_MAX / STRETCH_BINS)
    return out


def sample_ids(n: int, sample: int | None = DISTORTION_SAMPLE) -> np.ndarray:
    """Every k-th of ``n`` vertices, at most ``sample`` of them (``None``: all): the one-rings
    :func:`sampled_distortion` is estimated on."""
    stride = 1 if sample is None else max(1, -(-n // int(sample)))
    return np.arange(0, n, stride, dtype=np.int64)


def sampled_distortion(Vin: np.ndarray, Vout: np.ndarray, rings, ids: np.ndarray) -> np.ndarray:
    """:meth:`.reconstruct.FrameSystem.distortion` (uniform weights) summed over the one-rings of the vertices ``ids`` only: an
    estimate at ``len(ids) / n`` of the cost; ``(B,)``."""
    indptr, indices = rings
    B, s = Vin.shape[0], ids.size
    if use_numba():
        Vin, Vout = np.ascontiguousarray(Vin), np.ascontiguousarray(Vout)
        S = np.empty((B, s, 3, 3))
        _sampled_cov_nb(indptr, indices, Vin, Vout, ids, S)
        R = fit_rotations(S)
        e, r = np.empty(B), np.empty(B)
        _sampled_energy_nb(indptr, indices, Vin, Vout, R, ids, e, r)
    else:
        cnt = indptr[ids + 1] - indptr[ids]
        row = np.repeat(np.arange(s), cnt)
        i = np.repeat(ids, cnt)
        j = np.concatenate([indices[indptr[a]:indptr[a + 1]] for a in ids]) if s else np.zeros(0, np.int64)
        EV = Vin[:, j] - Vin[:, i]
        EU = Vout[:, j] - Vout[:, i]
        S = np.zeros((B, s, 3, 3))
        np.add.at(S, (slice(None), row), EU[..., :, None] * EV[..., None, :])
        R = fit_rotations(S)
        res = EU - np.einsum("bkac,bkc->bka", R[:, row], EV)
        e = np.einsum("bka,bka->b", res, res)
        r = np.einsum("bka,bka->b", EV, EV)
    return np.where(r > 0, e / np.where(r > 0, r, 1.0), 0.0)


def jitter(Vs: np.ndarray, ids: np.ndarray | None = None) -> float:
    """Mean over frames ``1..T-2`` and vertices (``ids``, default all) of ``|v^{t+1} - 2 v^t + v^{t-1}|``
    (``nan`` for fewer than 3 frames)."""
    if Vs.shape[0] < 3:
        return float("nan")
    X = Vs if ids is None else Vs[:, ids]
    return float(np.linalg.norm(X[2:] - 2 * X[1:-1] + X[:-2], axis=2).mean())


def temporal(Vs: np.ndarray, out: np.ndarray) -> dict:
    """One pass over both sequences: ``moved`` (n,) bool (vertices the edit moved on some frame),
    ``edited`` (T,) bool, and per frame the mean second difference of input and output over all
    vertices and over the moved ones (``second (T, 4)``, ``nan`` at the two ends)."""
    T, n = Vs.shape[:2]
    if use_numba():
        Vs, out = np.ascontiguousarray(Vs), np.ascontiguousarray(out)
        moved, edited = np.zeros(n, bool), np.zeros(T, bool)
        _moved_nb(Vs, out, moved, edited)
        res = np.full((T, 4), np.nan)
        if T >= 3:
            _second_diff_nb(Vs, out, moved, res)
        return {"moved": moved, "edited": edited, "second": res}
    diff = out != Vs
    moved, edited = diff.any(axis=(0, 2)), diff.any(axis=(1, 2))
    res = np.full((T, 4), np.nan)
    if T >= 3:
        si = np.linalg.norm(Vs[2:] - 2 * Vs[1:-1] + Vs[:-2], axis=2)
        so = np.linalg.norm(out[2:] - 2 * out[1:-1] + out[:-2], axis=2)
        res[1:-1, 0], res[1:-1, 1] = si.mean(axis=1), so.mean(axis=1)
        res[1:-1, 2] = si[:, moved].mean(axis=1) if moved.any() else 0.0
        res[1:-1, 3] = so[:, moved].mean(axis=1) if moved.any() else 0.0
    return {"moved": moved, "edited": edited, "second": res}


def _finite(x):
    x = float(x)
    return x if np.isfinite(x) else None


#: connectivity-only data of the last few meshes measured (one-rings, edges, hole closure)
_STATIC_CACHE: dict = {}


class QualityAccumulator:
    """Per-frame quality of an edit, fed chunk by chunk; frames never fed count as unchanged.

    Parameters
    ----------
    Vs : (T, n, 3) float64
        The input sequence.
    F : (m, 3) int64
    sample : int or None
        Distortion on the one-rings of every k-th vertex, at most ``sample`` of them, and the edge
        stretch over the edges of those one-rings (the fused pass bins them while it reads them for the
        distortion: no second walk over an edge list, which cost as much as the distortion itself);
        estimates within a few per cent at a fraction of the cost; volumes and folds are always exact.
        ``None``: exact, everything.
    """

    def __init__(self, Vs: np.ndarray, F: np.ndarray, sample: int | None = DISTORTION_SAMPLE, rings=None,
                 static: dict | None = None):
        self.Vs = Vs
        self.F = np.ascontiguousarray(F, dtype=np.int64)
        T, n = Vs.shape[:2]
        # connectivity-only data; ``static`` (a dict the caller keeps) is filled once and reused
        st = static if static is not None else {}
        if "rings" not in st:
            import hashlib

            key = (n, hashlib.blake2b(self.F.tobytes(), digest_size=16).digest())
            hit = _STATIC_CACHE.get(key)
            if hit is None:
                hit = {"rings": rings if rings is not None else one_rings(self.F, n)}
                indptr, indices = hit["rings"]
                row = np.repeat(np.arange(n), np.diff(indptr))
                keep = indices > row
                hit["edges"] = np.column_stack([row[keep], indices[keep]]).astype(np.int64)
                hit["closure"] = _Closure(self.F, n)
                _STATIC_CACHE[key] = hit
                while len(_STATIC_CACHE) > 4:
                    _STATIC_CACHE.pop(next(iter(_STATIC_CACHE)))
            st.update(hit)
        self.rings = st["rings"]
        self.sample = sample
        self.ids = sample_ids(n, sample)
        self._closure = st["closure"]
        # the edge stretch: every edge (exact), or the edges of the sampled one-rings, which the distortion
        # estimate reads anyway (the fused pass bins them on the way; ``_E`` lists them for the separate one)
        self._ring_stretch = sample is not None
        if self._ring_stretch:
            indptr, indices = self.rings
            cnt = indptr[self.ids + 1] - indptr[self.ids]
            take = np.repeat(indptr[self.ids] - np.cumsum(cnt) + cnt, cnt) + np.arange(int(cnt.sum()))
            self._E = np.column_stack([np.repeat(self.ids, cnt), indices[take]]).astype(np.int64)
        else:
            self._E = st["edges"]
        self._min_area2 = _min_area2(Vs)
        self.volume_ratio = np.ones(T)
        self.folded = np.zeros(T, np.int64)
        self.folded_beyond = np.zeros(T, np.int64)
        self.stretch = np.zeros((T, len(STRETCH_PERCENTILES) + 1))  # percentiles, then max
        self.distortion = np.zeros(T)
        #: one fused kernel per chunk (numba); False: the separate measures (numpy volumes and folds,
        #: :func:`stretch_histogram`, :func:`sampled_distortion`: the reference the tests compare to)
        self.fused = True
        self._vs_c = None

    def add(self, ts, Vout: np.ndarray) -> None:
        """Measure frames ``ts`` (slice or ids) whose edited positions are ``Vout (B, n, 3)``."""
        Vin = np.ascontiguousarray(self.Vs[ts])
        Vout = np.ascontiguousarray(Vout)
        B = Vin.shape[0]
        fused = use_numba() and self.fused
        if fused:
            vi, vo, fo = np.empty(B), np.empty(B), np.empty(B, np.int64)
            hist, smax = np.zeros((B, STRETCH_BINS), np.int64), np.empty(B)
            e, r = np.empty(B), np.empty(B)
            cl = self._closure
            _frame_quality_nb(Vin, Vout, self.F, self._min_area2, cl.loop_ptr, cl.loop_idx, cl.fan_ptr, cl.fan0,
                              cl.fan1, self._E, STRETCH_HIST_MAX, self.rings[0], self.rings[1], self.ids,
                              vi, vo, fo, hist, smax, e, r, self._ring_stretch)
        else:  # the separate measures: numpy volumes and folds (the tests' second opinion of the fused pass)
            vi, vo = volumes(Vin, self.F, self._closure), volumes(Vout, self.F, self._closure)
            fo = folded_faces(Vin, Vout, self.F, self._min_area2)
        self.volume_ratio[ts] = np.where(np.abs(vi) > 0, vo / np.where(np.abs(vi) > 0, vi, 1.0), 1.0)
        self.folded[ts] = fo
        frames = np.arange(self.Vs.shape[0])[ts]
        beyond = np.zeros(B, np.int64)
        hit = np.flatnonzero(fo > 0)
        if hit.size:  # only frames with folds: which of them the input itself flips nearby
            fr = frames[hit]
            if use_numba():
                cnt = np.empty(hit.size, np.int64)
                _beyond_nb(self._Vs_c(), fr.astype(np.int64), np.ascontiguousarray(Vout[hit]), self.F, self._min_area2,
                           UNSTABLE_WINDOW, cnt)
                beyond[hit] = cnt
            else:
                for r_, t in enumerate(fr):
                    Ni, No = _face_normals(Vin[hit[r_]][None], self.F)[0], _face_normals(Vout[hit[r_]][None], self.F)[0]
                    f = np.flatnonzero((np.einsum("fi,fi->f", Ni, No) < 0)
                                       & (np.einsum("fi,fi->f", Ni, Ni) > self._min_area2))
                    beyond[hit[r_]] = np.count_nonzero(~unstable_faces(self.Vs, self.F[f], [t])[0])
        self.folded_beyond[ts] = beyond
        if not fused:
            hist, smax = stretch_histogram(Vin, Vout, self._E)
        self.stretch[ts, :-1] = histogram_percentiles(hist)
        self.stretch[ts, -1] = smax
        if fused:
            self.distortion[ts] = np.where(r > 0, e / np.where(r > 0, r, 1.0), 0.0)
        else:
            self.distortion[ts] = sampled_distortion(Vin, Vout, self.rings, self.ids)

    def _Vs_c(self) -> np.ndarray:
        """The input as a C-contiguous float64 array (a copy made once, only when it is not one already)."""
        if self._vs_c is None:
            self._vs_c = np.ascontiguousarray(self.Vs, dtype=np.float64)
        return self._vs_c

    def summary(self, out: np.ndarray, keyframes, temp: dict | None = None) -> dict:
        """The report's ``quality`` section.

        Parameters
        ----------
        out : (T, n, 3) float64
            The edited sequence (for the jitter).
        keyframes : list of int
        temp : dict, optional
            :func:`temporal` of ``(input, out)`` when the caller has it.
        """
        temp = temporal(self.Vs, out) if temp is None else temp
        edited = temp["edited"]
        T = self.Vs.shape[0]
        key = np.zeros(T, bool)
        key[np.asarray(list(keyframes), np.int64)] = True
        key &= edited
        between = edited & ~key
        d = self.distortion
        dk = float(d[key].max()) if key.any() else 0.0
        db = float(d[between].max()) if between.any() else 0.0
        vr = self.volume_ratio
        with np.errstate(invalid="ignore", divide="ignore"):
            j_in, j_out, jm_in, jm_out = (float(np.nanmean(temp["second"][:, c])) if T >= 3 else float("nan")
                                          for c in range(4))
        moved = temp["moved"]
        p99 = self.stretch[:, STRETCH_PERCENTILES.index(99)]
        return {
            "volume_ratio": {"per_frame": [float(x) for x in vr], "min": float(vr.min()), "max": float(vr.max()),
                             "worst_frame": int(np.argmax(np.abs(vr - 1.0)))},
            "folded_faces": {"per_frame": [int(x) for x in self.folded], "max": int(self.folded.max()),
                             "total": int(self.folded.sum()), "frames": [int(t) for t in np.flatnonzero(self.folded)],
                             "beyond_input": {"per_frame": [int(x) for x in self.folded_beyond],
                                              "max": int(self.folded_beyond.max()),
                                              "frames": [int(t) for t in np.flatnonzero(self.folded_beyond)]}},
            "edge_stretch": {"percentiles": list(STRETCH_PERCENTILES),
                             "per_frame": [[float(x) for x in row] for row in self.stretch],
                             "p99_max": float(p99.max()), "max": float(self.stretch[:, -1].max()),
                             "p99_max_keyframes": float(p99[key].max()) if key.any() else 0.0,
                             "p99_max_inbetween": float(p99[between].max()) if between.any() else 0.0},
            "distortion": {"keyframes_max": dk, "inbetween_max": db,
                           "inbetween_over_keyframes": _finite(db / dk) if dk > 0 else None},
            "jitter": {"input": _finite(j_in), "output": _finite(j_out),
                       "ratio": _finite(j_out / j_in) if j_in > 0 else None,
                       "moved_vertices": int(np.count_nonzero(moved)),
                       "moved_ratio": _finite(jm_out / jm_in) if moved.any() and jm_in > 0 else None},
        }


def measure(seq_in, seq_out, keyframes, chunk: int = 16) -> dict:
    """Quality section for an edited sequence computed afresh (benchmarks, tests); see :class:`QualityAccumulator`."""
    Vs, out = seq_in.vertices, seq_out.vertices
    acc = QualityAccumulator(Vs, seq_in.faces, sample=None)
    temp = temporal(Vs, out)
    for s in range(0, Vs.shape[0], chunk):
        ts = slice(s, min(s + chunk, Vs.shape[0]))
        if temp["edited"][ts].any():
            acc.add(ts, out[ts])
    return acc.summary(out, keyframes, temp)


def summary_lines(q: dict) -> list[str]:
    """A short table of a quality section (what ``meshseq edit`` prints)."""
    v, fo, st, d, j = q["volume_ratio"], q["folded_faces"], q["edge_stretch"], q["distortion"], q["jitter"]
    ratio = d["inbetween_over_keyframes"]
    rows = [
        ("volume / input", f"{v['min']:.3f} .. {v['max']:.3f} (worst frame {v['worst_frame']})"),
        ("folded triangles", f"{fo['max']} max per frame, {len(fo['frames'])} frames"
                             + (f" ({fo['beyond_input']['max']} max where the input does not flip itself)"
                                if "beyond_input" in fo else "")),
        ("edge stretch p99", f"{st['p99_max']:.3f} (keyframes {st['p99_max_keyframes']:.3f}, in between {st['p99_max_inbetween']:.3f})"),
        ("distortion", f"keyframes {d['keyframes_max']:.4f}, in between {d['inbetween_max']:.4f}"
                       + (f" ({ratio:.2f}x)" if ratio is not None else "")),
        ("jitter / input", "n/a" if j["ratio"] is None else f"{j['ratio']:.3f}"
                           + ("" if j["moved_ratio"] is None else f" (moved vertices {j['moved_ratio']:.3f})")),
    ]
    w = max(len(a) for a, _ in rows)
    return [f"{a:<{w}}  {b}" for a, b in rows]
