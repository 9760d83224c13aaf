"""Handles: named vertex sets chosen by index list, sphere or sequence group, and their keyframe targets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import SpecError, UsageError
from ..rotations.quaternion import quat_wxyz_to_matrix

__all__ = ["HandleTarget", "select_handle", "select_handles", "check_handle_ids", "rotation_from_spec",
           "target_positions", "keyframe_targets"]


@dataclass
class HandleTarget:
    """What a handle does at a keyframe.

    Parameters
    ----------
    translate : (3,) float64, optional
        Offset from where the original sequence has the handle's centroid at that frame.
    position : (3,) float64, optional
        Absolute target of the handle's centroid (at most one of ``translate`` / ``position``).
    rotation : (3, 3) float64, optional
        Rotation of the handle about its centroid; solved by the keyframe ALS when absent.

    A target with none of them holds the handle where the original has it.
    """

    translate: np.ndarray | None = None
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None

    def __post_init__(self):
        if self.translate is not None and self.position is not None:
            raise UsageError("HandleTarget: expected at most one of translate, position; got both")
        for name in ("translate", "position"):
            v = getattr(self, name)
            if v is not None:
                v = np.asarray(v, dtype=np.float64)
                if v.shape != (3,) or not np.all(np.isfinite(v)):
                    raise UsageError(f"HandleTarget.{name}: expected 3 finite numbers, got {v.tolist()}")
                setattr(self, name, v)
        if self.rotation is not None:
            R = np.asarray(self.rotation, dtype=np.float64)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)):
                raise UsageError(f"HandleTarget.rotation: expected a 3x3 rotation matrix, got shape {R.shape}")
            if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
                raise UsageError("HandleTarget.rotation: expected a proper rotation (orthonormal, det +1)")
            self.rotation = R

    @property
    def solves_rotation(self) -> bool:
        """The rotation is left to the solver (a translate/position target without ``rotation``)."""
        return self.rotation is None and (self.translate is not None or self.position is not None)

    def to_dict(self) -> dict:
        """Spec form (``translate`` / ``position`` / ``rotate = {matrix}``)."""
        out = {}
        if self.translate is not None:
            out["translate"] = [float(x) for x in self.translate]
        if self.position is not None:
            out["position"] = [float(x) for x in self.position]
        if self.rotation is not None:
            out["rotate"] = {"matrix": [[float(x) for x in row] for row in self.rotation]}
        return out

    @classmethod
    def from_spec(cls, t) -> "HandleTarget":
        """From a :class:`~meshseq.spec.models.HandleTargetSpec`."""
        return cls(translate=t.translate, position=t.position,
                   rotation=None if t.rotate is None else rotation_from_spec(t.rotate))


def rotation_from_spec(r) -> np.ndarray:
    """3x3 matrix of a :class:`~meshseq.spec.models.RotateSpec`."""
    if r.matrix is not None:
        R = np.array(r.matrix, dtype=np.float64)
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise SpecError("expected a proper rotation matrix (orthonormal, det +1)", key="rotate.matrix")
        return R
    if r.quat_wxyz is not None:
        return quat_wxyz_to_matrix(np.array(r.quat_wxyz))
    a = np.asarray(r.axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    th = np.deg2rad(r.degrees)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * (K @ K)


def check_handle_ids(name: str, ids, n: int) -> np.ndarray:
    """Sorted unique ``int64`` ids of a handle, checked against ``n`` vertices."""
    a = np.asarray(ids)
    if a.ndim != 1 or a.size == 0 or (a.dtype.kind not in "iu" and not (a.dtype.kind == "f" and np.all(a == np.round(a)))):
        raise UsageError(f"handle {name!r}: expected a non-empty list of vertex indices, got {np.asarray(ids).tolist()!r:.60}")
    a = np.unique(a.astype(np.int64))
    if a[0] < 0 or a[-1] >= n:
        bad = a[0] if a[0] < 0 else a[-1]
        raise UsageError(f"handle {name!r}: vertex index {bad} out of range for {n} vertices")
    return a


def select_handle(name: str, sel, seq) -> np.ndarray:
    """Vertex ids of one handle selector (:class:`~meshseq.spec.models.HandleSpec`) on a sequence."""
    key = f"handles.{name}"
    n = seq.n_vertices
    if sel.vertices is not None:
        ids = np.asarray(sel.vertices, dtype=np.int64)
        bad = ids[(ids < 0) | (ids >= n)]
        if bad.size:
            raise SpecError(f"vertex index {int(bad[0])} out of range for {n} vertices", key=key + ".vertices")
        return np.unique(ids)
    if sel.sphere is not None:
        s = sel.sphere
        if s.frame >= seq.n_frames:
            raise SpecError(f"expected a frame in 0..{seq.n_frames - 1}, got {s.frame}", key=key + ".sphere.frame")
        d = np.linalg.norm(seq.vertices[s.frame] - np.asarray(s.center), axis=1)
        ids = np.flatnonzero(d <= s.radius)
        if ids.size == 0:
            raise SpecError(
                f"no vertex within radius {s.radius:g} of {list(s.center)} at frame {s.frame} "
                f"(nearest is {d.min():.4g} away)", key=key + ".sphere")
        return ids.astype(np.int64)
    groups = getattr(seq, "groups", {}) or {}
    if sel.group not in groups:
        have = ", ".join(sorted(groups)) or "the sequence has none"
        raise SpecError(f"unknown group {sel.group!r} (expected one of: {have})", key=key + ".group")
    return np.asarray(groups[sel.group], dtype=np.int64)


def select_handles(handles: dict, seq) -> dict[str, np.ndarray]:
    """All handles of a spec; two handles may not share a vertex."""
    out = {name: select_handle(name, sel, seq) for name, sel in handles.items()}
    names = list(out)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            common = np.intersect1d(out[a], out[b])
            if common.size:
                raise SpecError(f"handles {a!r} and {b!r} share {common.size} vertex/vertices (e.g. {int(common[0])}); "
                                "expected disjoint handles", key=f"handles.{b}")
    return out


def target_positions(target: HandleTarget | None, P: np.ndarray) -> np.ndarray:
    """Where a handle's vertices go at a keyframe, with rotation identity when it is to be solved.

    Parameters
    ----------
    target : HandleTarget or None
        ``None`` holds the handle.
    P : (k, 3) float64
        The handle's original positions at that frame.

    Returns
    -------
    (k, 3) float64
    """
    if target is None:
        return P.copy()
    c = P.mean(axis=0)
    if target.position is not None:
        c_new = target.position
    elif target.translate is not None:
        c_new = c + target.translate
    else:
        c_new = c
    R = np.eye(3) if target.rotation is None else target.rotation
    return c_new + (P - c) @ R.T


def keyframe_targets(keyframes, n_frames: int) -> list[tuple[int, dict, tuple | None]]:
    """A spec's ``[[keyframes]]`` lowered to handle targets: ``[(frame, {handle: HandleTarget}, influence)]``.

    The one place a spec keyframe becomes targets (the spec's Editor, the §4 modes' extra keyframes
    and the studio's Load spec read them here).  ``keyframes`` are
    :class:`~meshseq.spec.models.KeyframeSpec` objects (read by attribute); a frame beyond the
    sequence or a bad rotation is a SpecError naming the key.
    """
    out = []
    for i, kf in enumerate(keyframes):
        if kf.frame >= n_frames:
            raise SpecError(f"expected a frame in 0..{n_frames - 1}, got {kf.frame}", key=f"keyframes[{i}].frame")
        targets = {}
        for name, t in kf.handles.items():
            try:
                targets[name] = HandleTarget.from_spec(t)
            except SpecError as e:
                raise SpecError(str(e).split(": ", 1)[-1], key=f"keyframes[{i}].handles.{name}.rotate") from None
        out.append((int(kf.frame), targets, None if kf.influence is None else tuple(kf.influence)))
    return out
