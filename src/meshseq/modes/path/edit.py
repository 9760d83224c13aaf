"""Path editing (paper §4.2): make a sequence follow a new ground path.

1. Project the per-frame mesh centroids on the ground and fit a smoothing
   B-spline (:class:`~meshseq.advanced.curves.GroundPath`).
2. Match the original and new paths by arc length: ``timing="keep_speed"`` maps
   arc length ``s`` to ``s`` (the gait keeps its stride; on a shorter new path the
   walk runs on along the end tangent, on a longer one it ends early);
   ``timing="scale"`` maps ``s`` to ``s · L_new / L_orig`` (covers the new path
   exactly, strides scale).
3. Move each frame rigidly by the transform between the paths' local frames
   ``(tangent, up, binormal)`` at the matched points.
4. Average each footprint's transformed positions into one planted pose.
5. Solve the transformed sequence with the footprints as handle constraints
   (:func:`~meshseq.advanced.planting.plant`).

Examples
--------
>>> import numpy as np
>>> from meshseq import MeshSequence
>>> V = np.array([[0., 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]])
>>> Vs = np.stack([V + [0.1 * k, 0, 0] for k in range(11)])
>>> seq = MeshSequence(Vs, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
>>> moved, info = transform_along_path(seq, [[0, 0], [0, 1.0]], smoothing=0.0)
>>> moved.vertices.mean(1)[-1].round(3).tolist()   # walks along +Z now
[0.0, 0.025, 1.0]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...core.errors import ConstraintError
from .curves import GroundPath, frame_transforms
from ..footprints.detect import Footprint
from ..transforms import similarity_fit, up_basis
from ..footprints.detect import detect_all
from ..footprints.planting import plant

__all__ = ["PathTransform", "fit_original_path", "transform_along_path", "transform_footprints", "edit_path"]


@dataclass
class PathTransform:
    """What :func:`transform_along_path` did: per frame ``x' = R[k] x + t[k]``."""

    R: np.ndarray  # (T, 3, 3)
    t: np.ndarray  # (T, 3)
    original: GroundPath
    new: GroundPath
    s_original: np.ndarray  # (T,)
    s_new: np.ndarray  # (T,)

    def to_dict(self) -> dict:
        return {
            "original_length": self.original.length,
            "new_length": self.new.length,
            "arc_length_start_end": [float(self.s_new[0]), float(self.s_new[-1])],
        }


def fit_original_path(seq, up: str = "+Y", smoothing: float = 0.02) -> tuple[GroundPath, np.ndarray]:
    """Smoothing B-spline through the ground projections of the per-frame centroids.

    Parameters
    ----------
    smoothing : float
        RMS deviation allowed per point, relative to the bounding-box diagonal.

    Returns
    -------
    path : GroundPath
    centroids : (T, 3) float64
    """
    c = seq.vertices.mean(axis=1)
    u, _, _ = up_basis(up)
    g = c - (c @ u)[:, None] * u
    span = np.linalg.norm(g - g[0], axis=1).max()
    if span < 1e-3 * seq.diagonal:
        raise ConstraintError(
            f"path editing: the sequence's centroid barely moves on the ground (span {span:.3g}, diagonal "
            f"{seq.diagonal:.3g}); expected a sequence that travels (a walk or a run)"
        )
    return GroundPath.fit(g, up=up, smoothing=smoothing * seq.diagonal), c


def transform_along_path(seq, new_points, up: str = "+Y", smoothing: float = 0.02, new_smoothing: float = 0.0,
                         timing: str = "keep_speed"):
    """Move every frame rigidly so the sequence follows a new ground path.

    Parameters
    ----------
    seq : MeshSequence
    new_points : (k, 2) or (k, 3) float64
        The new path (2-D ground coordinates or 3-D points).
    up : str
    smoothing : float
        Original-path smoothing relative to the diagonal.
    new_smoothing : float
        New-path smoothing relative to the new path's polyline length.
    timing : {"keep_speed", "scale"}

    Returns
    -------
    moved : MeshSequence
    info : PathTransform
    """
    orig, c = fit_original_path(seq, up, smoothing)
    P = np.asarray(new_points, float)
    poly = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    new = GroundPath.fit(P, up=up, smoothing=new_smoothing * poly)
    s = orig.project(c)
    rel = s - s[0]
    if timing == "scale":
        tt = rel * (new.length / max(rel[-1], 1e-300))
    else:
        tt = rel
    R, t = frame_transforms(orig, s, new, tt)
    Vs = np.einsum("kij,knj->kni", R, seq.vertices) + t[:, None]
    return seq.replace(vertices=Vs), PathTransform(R, t, orig, new, s, tt)


def transform_footprints(footprints: dict, info: PathTransform) -> dict:
    """Each footprint moved by the transforms of its frames, the copies averaged into one rigid pose."""
    out = {}
    for name, fps in footprints.items():
        new = []
        for fp in fps:
            k = np.arange(fp.start, fp.end + 1)
            W = np.einsum("kij,nj->kni", info.R[k], fp.vertices) + info.t[k][:, None]
            M = W.mean(0)
            if len(M) >= 3:
                _, R, tr = similarity_fit(fp.vertices, M, scale=False)
            else:
                R, tr = np.eye(3), M.mean(0) - fp.vertices.mean(0)
            V = fp.vertices @ R.T + tr
            new.append(Footprint(fp.handle, fp.start, fp.end, V.mean(0), R @ fp.rotation, V))
        out[name] = new
    return out


def edit_path(seq, new_points, feet: dict, up: str = "+Y", smoothing: float = 0.02, new_smoothing: float = 0.0,
              timing: str = "keep_speed", detect=None, options=None, progress=None):
    """Path editing end to end: transform, average footprints, solve with them planted.

    Parameters
    ----------
    seq : MeshSequence
    new_points : (k, 2) or (k, 3) float64
    feet : dict of str to (k,) int
        Foot handles whose footprints stay planted.
    detect : dict, optional
        ``speed_threshold``, ``min_frames``, ``merge_gap`` for footprint detection.
    options : dict, optional
        Editor options.

    Returns
    -------
    sequence : MeshSequence
    report : dict
    """

    fps = detect_all(seq, feet, **(detect or {}))
    moved, info = transform_along_path(seq, new_points, up, smoothing, new_smoothing, timing)
    new_fps = transform_footprints(fps, info)
    if not any(new_fps.values()):
        report = {"footprints": 0}
        return moved, {**report, "path": info.to_dict()}
    out, report = plant(moved, feet, new_fps, options, progress=progress)
    report["path"] = info.to_dict()
    report["footprints"] = {k: [f.to_dict() for f in v] for k, v in new_fps.items()}
    return out, report
