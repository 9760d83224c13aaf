"""A map from a source mesh onto a target surface, and the compatible remeshing it gives.

Every source vertex gets a point on the target surface: a target triangle and barycentric coordinates.
Applied to any frame of the target sequence (same connectivity as the frame the map was made on), it
gives the target's shape on the source's connectivity: the compatible remeshing that spacetime
morphing needs (paper §4.5).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.errors import ConstraintError, FormatError
from ..core._fileutil import atomic_path
from ..geometry import face_normals
from .closest import SurfaceLocator
from .register import DEFAULT_STAGES, Registration
from .injective import RESTART_ROUNDS, untangle_restart, untangle_surface
from .untangle import folded_faces, untangle

__all__ = ["SurfaceMap", "correspond", "resample", "count_folds", "folded_faces", "fold_clusters", "MAP_FORMAT"]

#: written into every map file; a file with another value is refused
MAP_FORMAT = "meshseq.surface_map/1"
#: default rounds of the tangential fold repair in :func:`correspond` (see :mod:`meshseq.correspond.untangle`)
UNTANGLE_ROUNDS = 10
#: fold repairs :func:`correspond` knows: after the tangential smoothing, the global untangling on the
#: target surface (:mod:`meshseq.correspond.injective`, the default); the smoothing alone; none
REPAIRS = ("surface", "smooth", "none")


@dataclass
class SurfaceMap:
    """Per source vertex, a point on the target surface.

    Attributes
    ----------
    triangles : (n, 3) int64
        Target vertex ids of the triangle each source vertex lies on.
    bary : (n, 3) float64
        Barycentric coordinates in that triangle (non-negative, summing to 1).
    source_faces : (m, 3) int64
        The source connectivity (the faces of a resampled target).
    n_target : int
        Vertex count of the target the map was made for.
    report : dict
        What :func:`correspond` measured (JSON-ready).
    """

    triangles: np.ndarray
    bary: np.ndarray
    source_faces: np.ndarray
    n_target: int
    report: dict = field(default_factory=dict)

    @property
    def n_source(self) -> int:
        return len(self.triangles)

    def apply(self, Vt: np.ndarray) -> np.ndarray:
        """Mapped points ``(..., n, 3)`` for target positions ``Vt`` ``(..., n_target, 3)`` (one frame or many)."""
        Vt = np.asarray(Vt, float)
        if Vt.shape[-2] != self.n_target:
            raise ConstraintError(f"surface map: made for a target of {self.n_target} vertices, "
                                  f"got {Vt.shape[-2]}")
        return np.einsum("nk,...nkd->...nd", self.bary, Vt[..., self.triangles, :])

    def save(self, path) -> None:
        """Write an ``.npz`` (atomically)."""
        import json

        with atomic_path(path, suffix=".npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, format=np.array(MAP_FORMAT), triangles=self.triangles, bary=self.bary,
                         source_faces=self.source_faces, n_target=np.array(self.n_target),
                         report=np.array(json.dumps(self.report)))

    @classmethod
    def load(cls, path) -> "SurfaceMap":
        """Read a map written by :meth:`save` (``meshseq correspond``)."""
        import json

        p = Path(path)
        try:
            with np.load(p, allow_pickle=False) as z:
                fmt = str(z["format"]) if "format" in z else None
                if fmt != MAP_FORMAT:
                    raise FormatError(p, f"expected a surface map ({MAP_FORMAT!r}, written by meshseq correspond), "
                                         f"got {fmt!r}")
                m = cls(z["triangles"].astype(np.int64), z["bary"].astype(float),
                        z["source_faces"].astype(np.int64), int(z["n_target"]), json.loads(str(z["report"])))
        except FileNotFoundError:
            raise FormatError(p, "surface map not found") from None
        except (OSError, ValueError, KeyError) as e:
            if isinstance(e, FormatError):
                raise
            raise FormatError(p, f"not a readable surface map .npz ({e})") from None
        n = len(m.triangles)
        if m.bary.shape != (n, 3) or m.triangles.shape != (n, 3) or m.source_faces.ndim != 2 \
                or (n and (m.triangles.min() < 0 or m.triangles.max() >= m.n_target)):
            raise FormatError(p, "inconsistent surface map (array shapes or vertex ids)")
        return m


def resample(target, smap: SurfaceMap, name: str | None = None):
    """The target sequence on the source connectivity: every frame through ``smap``.  Returns a MeshSequence."""
    # the target's groups, UVs and normals belong to its own vertices: they do not carry over
    return target.replace(vertices=smap.apply(target.vertices), faces=smap.source_faces,
                          name=name or ((target.name or "target") + "_remeshed"), groups={}, uvs=None, normals=None)


def count_folds(V_mapped, F, Vt, Ft, face_of_vertex) -> int:
    """How many :func:`folded_faces` the remeshed surface has."""
    return int(folded_faces(V_mapped, F, Vt, Ft, face_of_vertex).sum())


def fold_clusters(F, folded, V_source, markers, top: int = 8) -> list:
    """Where the folds gather: the connected groups of folded triangles (sharing a vertex), largest first.

    Each entry: ``faces`` (how many), ``vertex`` (the source vertex nearest the group's centre), and
    the ``marker`` nearest that centre with its ``distance`` (relative to the source's bounding-box
    diagonal) -- a marker added or corrected there is the remedy the docs describe.
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    F = np.asarray(F, np.int64)
    V = np.asarray(V_source, float)
    bad = np.where(np.asarray(folded, bool))[0]
    if not len(bad):
        return []
    inc = sp.csr_matrix((np.ones(3 * len(bad)), (np.repeat(np.arange(len(bad)), 3), F[bad].ravel())),
                        shape=(len(bad), len(V)))
    _, lab = connected_components(inc @ inc.T, directed=False)
    sizes = np.bincount(lab)
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    M = V[markers.source]
    out = []
    for c in np.argsort(-sizes, kind="stable")[:top]:
        centre = V[F[bad[lab == c]]].mean((0, 1))
        d = np.linalg.norm(M - centre, axis=1)
        k = int(np.argmin(d))
        out.append({"faces": int(sizes[c]), "vertex": int(np.argmin(np.linalg.norm(V - centre, axis=1))),
                    "marker": markers.names[k], "distance": float(d[k] / diag)})
    return out


def correspond(source, target, markers, frame: int = 0, target_frame: int | None = None, motion: bool | int = True,
               stages=None, untangle_rounds: int = UNTANGLE_ROUNDS, repair: str = "surface",
               surface_rounds: int | None = None, all_frames: bool = False,
               restart_rounds: int = RESTART_ROUNDS) -> SurfaceMap:
    """Register the source onto the target surface and map every source vertex onto it.

    Parameters
    ----------
    source, target : MeshSequence
        Different connectivity allowed.
    markers : Markers
        Vertex pairs (see :mod:`meshseq.correspond.markers`).
    frame, target_frame : int
        The frames registered (``target_frame`` defaults to ``frame``).
    motion : bool or int
        When both sequences have the same number of frames (their frames corresponding in time), use
        the motion: a closest point must also turn like the source vertex (see
        :class:`~meshseq.correspond.register.Registration`).  An int is the number of frames sampled
        (default 8).
    stages : sequence of (weight, iterations), optional
    untangle_rounds : int
        Rounds of tangential fold repair after the projection (:func:`~meshseq.correspond.untangle.untangle`;
        0: none).  It keeps the round with the fewest folds, never more than the projection left.
    repair : {"surface", "smooth", "none"}
        ``"surface"`` (default): then the global untangling on the target surface
        (:func:`~meshseq.correspond.injective.untangle_surface`), which also turns back pieces that
        landed mirrored; ``"smooth"``: the tangential repair alone; ``"none"``: the plain projection.
    surface_rounds : int, optional
        Outer rounds of the surface untangling (default
        :data:`~meshseq.correspond.injective.ROUNDS`; it stops early once no fold is left).
    all_frames : bool
        After its rounds at the registered frame, the surface untangling also untangles the map in every
        other target frame (the map carries its barycentric coordinates to all of them; see
        :func:`~meshseq.correspond.injective.untangle_surface`'s ``frames``).  Off by default: on horse ->
        elephant its 6 rounds removed a third of the other frames' folds (~1,330 -> 868) but raised frame
        0's from 7 to 20 and doubled the untangling's time (docs/advanced.md, the fifth pass).
    restart_rounds : int
        Rounds of the surface untangling's restart (:func:`~meshseq.correspond.injective.untangle_restart`:
        from its best map, ε afresh, the folded triangles, those with chords beyond 1.8 % of the diagonal, and
        8 rings around them, no edge cap, chord weight 100); 0: none.
        It stops at once where no fold is left.

    Returns
    -------
    SurfaceMap
        With ``report``: registration residual per stage, final projection distance, marker errors,
        folds, seconds (all distances relative to the target frame's bounding-box diagonal).
    """
    t0 = time.perf_counter()
    if repair not in REPAIRS:
        raise ConstraintError(f"correspond: repair must be one of {', '.join(REPAIRS)}, got {repair!r}")
    tf = frame if target_frame is None else target_frame
    for nm, seq, k in (("frame", source, frame), ("target_frame", target, tf)):
        if not 0 <= k < seq.n_frames:
            raise ConstraintError(f"correspond: {nm} {k} is outside 0..{seq.n_frames - 1}")
    markers.check(source.n_vertices, target.n_vertices)
    if len(markers.names) < 4:
        raise ConstraintError(f"correspond: expected at least 4 markers, got {len(markers.names)}")
    Vs, Fs = source.vertices[frame], source.faces
    Vt, Ft = target.vertices[tf], target.faces
    mot = None
    if motion and source.n_frames == target.n_frames and source.n_frames >= 2 and frame == tf:
        k = 8 if motion is True else int(motion)
        order = np.r_[frame, np.delete(np.arange(source.n_frames), frame)]
        pick = order[np.unique(np.linspace(0, source.n_frames - 1, max(k, 2)).round().astype(int))]
        pick = np.r_[frame, pick[pick != frame]]
        mot = (source.vertices[pick], target.vertices[pick])
    reg = Registration(Vs, Fs, Vt, Ft, motion=mot)
    res = reg.solve(markers.source, Vt[markers.target], stages or DEFAULT_STAGES)
    loc = SurfaceLocator(Vt, Ft)
    face, bary, pts, dist = loc.query(res.V)
    projected_folds = int(folded_faces(pts, Fs, Vt, Ft, face).sum())
    pts0 = pts
    t1 = time.perf_counter()
    rounds = 0 if repair == "none" else untangle_rounds
    face, bary, pts, history = untangle(pts, face, Fs, loc, fixed=markers.source, rounds=rounds)
    t_untangle = time.perf_counter() - t1
    surface = None
    if repair == "surface":
        t2 = time.perf_counter()
        kw = {} if surface_rounds is None else {"rounds": int(surface_rounds)}
        others = np.delete(target.vertices, tf, axis=0) if all_frames else None
        # with a restart, the other frames (if any) join after it
        face, bary, pts, sh = untangle_surface(pts, face, Fs, Vs, loc, fixed=markers.source, V_reference=res.V,
                                               frames=None if restart_rounds > 0 else others, **kw)
        first = len(sh)
        if restart_rounds > 0:
            face, bary, pts, sh2 = untangle_restart(pts, face, Fs, Vs, loc, fixed=markers.source, V_reference=res.V,
                                                    rounds=int(restart_rounds), frames=others)
            sh = sh + sh2
        surface = {"rounds": len(sh), "restart_from": first if restart_rounds > 0 else None,
                   "folds": [h["folds"] for h in sh],
                   "frame_folds": [h["frame_folds"] for h in sh if h["frame_folds"] is not None],
                   "min_det": sh[-1]["min_det"] if sh else None, "seconds": round(time.perf_counter() - t2, 3)}
    # how far the repair moved vertices along the target (from their closest points)
    moved = np.linalg.norm(pts - pts0, axis=1)
    diag = float(np.linalg.norm(np.ptp(Vt, axis=0)))
    tri = Ft[face]
    marker_err = np.linalg.norm(pts[markers.source] - Vt[markers.target], axis=1) / diag
    folded = folded_faces(pts, Fs, Vt, Ft, face)
    # the same map on every target frame (same connectivity): folds there, by the same test
    per_frame = [int(folded_faces(np.einsum("nk,nkd->nd", bary, V[tri]), Fs, V, Ft, face).sum())
                 for V in target.vertices]
    report = {
        "source_vertices": int(len(Vs)), "target_vertices": int(len(Vt)), "frame": int(frame), "target_frame": int(tf),
        "markers": len(markers.names), "motion_frames": 0 if mot is None else int(len(mot[0])),
        "registration": res.residual,
        "projection": {"mean": float(dist.mean() / diag), "max": float(dist.max() / diag)},
        "marker_error": {"mean": float(marker_err.mean()), "max": float(marker_err.max()),
                         "worst": markers.names[int(np.argmax(marker_err))]},
        "folds": int(folded.sum()), "folds_projected": projected_folds, "untangle_folds": history,
        "untangle_moved": {"vertices": int((moved > 0).sum()), "max": float(moved.max() / diag)},
        "untangle_seconds": round(t_untangle, 3), "registration_seconds": round(res.seconds, 3),
        "repair": repair, "surface_untangle": surface,
        "folds_frames": {"max": int(max(per_frame)), "frame": int(np.argmax(per_frame)), "total": int(sum(per_frame))},
        "fold_clusters": fold_clusters(Fs, folded, Vs, markers),
        "seconds": round(time.perf_counter() - t0, 3),
    }
    return SurfaceMap(tri.astype(np.int64), bary, np.asarray(Fs, np.int64), int(len(Vt)), report)
