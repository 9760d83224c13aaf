"""Volume restoration of edited frames (``solver.volume = "offset"``; off by default, see below).

The paper's keyframe solver inherits a volume constraint from Huang et al. 2006; here every edited
frame gets a cheap correction instead: its free vertices move along their unit vertex normals by one
scalar per frame, ``u_i + s w_i n_i``, with ``s`` chosen (two Newton steps on the enclosed volume, a
cubic in ``s``) so that the frame encloses the input frame's volume again.  ``w_i`` is 0 on the
constrained vertices (handles stay exactly on their targets) and ramps up to 1 over
:data:`RAMP_RINGS` rings around them, so the offset does not make a step at a handle's border.
Volumes are measured as :func:`meshseq.spacetime.quality.volumes` measures them (boundary loops
closed by fans), so the report's ``volume_ratio`` of a corrected frame is 1 to round-off unless
the frame needed an offset larger than :data:`MAX_OFFSET` (relative to the bounding-box diagonal).

Not the default: on the four real sequences of ``benchmarks/bench_quality.py`` the default edit
already keeps the volume within 0.977 - 1.013 of the input's, and the one uniform offset raises the
folded triangles (horse 3 -> 7, cow 2 -> 7) and the p99 edge stretch (0.10 -> 0.13), because a
thin part (ear, hoof) moves as far as the trunk.
"""

from __future__ import annotations

import numpy as np

from .quality import _Closure, _face_normals, volumes

__all__ = ["VolumeCorrection", "VOLUME_MODES", "RAMP_RINGS", "MAX_OFFSET"]

VOLUME_MODES = ("offset", "none")
#: rings over which the offset weight ramps from 0 (constrained vertices) to 1
RAMP_RINGS = 3
#: largest offset, relative to the bounding-box diagonal (a bigger volume change is not an edit's
#: round-off but a deliberate squash: it is only partly restored)
MAX_OFFSET = 0.01
NEWTON_STEPS = 2


def _vertex_normals(U: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Sum of the incident faces' doubled-area normals per vertex, ``(B, n, 3)``; on a closed mesh one sixth
    of it is the volume gradient ``dV/du_i = 1/6 Σ_f (u_j − u_i) × (u_k − u_i)``."""
    N = _face_normals(U, F)
    B, n = U.shape[:2]
    out = np.empty_like(U)
    idx = F.T.ravel()
    for b in range(B):
        for k in range(3):
            out[b, :, k] = np.bincount(idx, weights=np.tile(N[b, :, k], 3), minlength=n)
    return out


class VolumeCorrection:
    """Per-frame normal offsets restoring the input frames' volumes.

    Parameters
    ----------
    F : (m, 3) int64
    n : int
    constrained : (k,) int64
        Vertices that never move (weight 0).
    rings : (indptr, indices)
        One-ring CSR of the mesh.
    diagonal : float
        Bounding-box diagonal (scale of :data:`MAX_OFFSET`).
    """

    def __init__(self, F: np.ndarray, n: int, constrained: np.ndarray, rings, diagonal: float):
        self.F = np.asarray(F, np.int64)
        self.closure = _Closure(self.F, n)
        indptr, indices = rings
        dist = np.full(n, RAMP_RINGS, dtype=np.float64)
        front = np.unique(np.asarray(constrained, np.int64))
        dist[front] = 0
        seen = np.zeros(n, bool)
        seen[front] = True
        for d in range(1, RAMP_RINGS):
            if front.size == 0:
                break
            nb = np.unique(np.concatenate([indices[indptr[i]:indptr[i + 1]] for i in front]))
            nb = nb[~seen[nb]]
            seen[nb] = True
            dist[nb] = d
            front = nb
        self.w = dist / RAMP_RINGS
        used = np.zeros(n, bool)
        used[self.F.ravel()] = True
        self.w[~used] = 0.0
        self.max_offset = MAX_OFFSET * float(diagonal)

    def apply(self, Vin: np.ndarray, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Corrected frames (a new array) and the offsets ``s (B,)``; ``Vin, U (B, n, 3)``."""
        target = volumes(Vin, self.F, self.closure)
        U = np.array(U, dtype=np.float64)
        s_tot = np.zeros(U.shape[0])
        G = _vertex_normals(U, self.F)
        nrm = np.linalg.norm(G, axis=2, keepdims=True)
        D = self.w[None, :, None] * np.where(nrm > 0, G / np.where(nrm > 0, nrm, 1.0), 0.0)  # unit normals
        for step in range(NEWTON_STEPS):
            vol = volumes(U, self.F, self.closure)
            # dV/du (fans left out: they are a small part); U has not moved yet at the first step
            G = (G if step == 0 else _vertex_normals(U, self.F)) / 6.0
            slope = np.einsum("bni,bni->b", G, D)
            ok = (np.abs(slope) > 0) & np.isfinite(target) & (np.abs(target) > 0)
            ds = np.where(ok, (target - vol) / np.where(ok, slope, 1.0), 0.0)
            ds = np.clip(s_tot + ds, -self.max_offset, self.max_offset) - s_tot
            U += ds[:, None, None] * D
            s_tot += ds
        return U, s_tot
