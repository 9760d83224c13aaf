"""The deforming mesh sequence: frames that share one connectivity.

All arrays are converted and validated once, here, at the boundary
(:func:`validate_mesh`, :func:`as_sequence`); code inside the library trusts
them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from .axes import UP_AXES, parse_up
from .errors import FormatError, UsageError
from .interop import looks_like_mesh, to_trimesh, trimesh_fields
from .tolerances import DEGENERATE_AREA_RTOL

__all__ = [
    "MeshSequence",
    "MeshWarning",
    "validate_mesh",
    "validate_faces",
    "validate_groups",
    "validate_attributes",
    "UP_AXES",
    "connected_components",
    "boundary_loops",
    "degenerate_faces",
    "isolated_vertices",
    "duplicate_faces",
    "non_manifold_edges",
    "edge_face_counts",
    "coordinate_bounds",
]

# UP_AXES (the up axes a sequence can declare; the ground is the plane normal to it) comes from meshseq.core.axes

#: face-corner positions gathered per chunk of frames in :func:`degenerate_faces` (bounds the temporaries)
_DEGENERATE_CHUNK = 500_000


class MeshWarning(UserWarning):
    """A mesh is usable but has something a user should know (degenerate faces, isolated vertices ...)."""


def _where(source) -> str:
    return str(source) if source is not None else "input"


def validate_faces(F, n_vertices: int, source=None) -> np.ndarray:
    """Check a face array and return it as ``(m, 3) int64``.

    Parameters
    ----------
    F : (m, 3) array_like of int
        Triangle vertex indices, 0-based.
    n_vertices : int
        Number of vertices the indices refer to.
    source : str, optional
        File or argument name used in error messages.

    Raises
    ------
    FormatError
        No faces, wrong shape, non-integer values or indices out of range.
    """
    where = _where(source)
    F = np.asarray(F)
    if F.ndim != 2 or F.shape[1] != 3:
        raise FormatError(where, f"faces: expected an (m, 3) array of triangles, got shape {F.shape}")
    if F.shape[0] == 0:
        raise FormatError(where, "faces: expected at least one face, got none")
    if F.dtype.kind == "f":
        if not np.all(np.isfinite(F)) or np.any(F != np.round(F)):
            raise FormatError(where, "faces: expected integer vertex indices, got non-integer values")
    elif F.dtype.kind not in "iu":
        raise FormatError(where, f"faces: expected integer vertex indices, got dtype {F.dtype}")
    F = F.astype(np.int64)
    lo, hi = int(F.min()), int(F.max())
    if lo < 0 or hi >= n_vertices:
        bad = lo if lo < 0 else hi
        raise FormatError(
            where, f"faces: vertex index {bad} out of range for {n_vertices} vertices (expected 0..{n_vertices - 1})"
        )
    return np.ascontiguousarray(F)


def validate_groups(groups, n_vertices: int, source=None) -> dict:
    """Check named vertex sets: ``{name: (k,) int}`` with indices in range; returns int64 arrays."""
    where = _where(source)
    out = {}
    for name, ids in dict(groups or {}).items():
        a = np.asarray(ids)
        if a.ndim != 1 or a.size == 0 or a.dtype.kind not in "iu":
            raise FormatError(where, f"group {name!r}: expected a non-empty list of vertex indices")
        a = np.unique(a.astype(np.int64))
        if a[0] < 0 or a[-1] >= n_vertices:
            raise FormatError(where, f"group {name!r}: vertex index out of range for {n_vertices} vertices")
        out[str(name)] = a
    return out


def validate_attributes(up, meters_per_unit, start_frame, uvs, normals, n_frames: int, n_faces: int, source=None):
    """Check a sequence's scene attributes and optional face-corner arrays (the DCC round trip).

    Parameters
    ----------
    up : {"+X", "-X", "+Y", "-Y", "+Z", "-Z"}
    meters_per_unit : float
        Positive.
    start_frame : float
        Scene frame number of the first frame (finite).
    uvs : None or (m, 3, 2) array_like of float
        Texture coordinates of each face corner.
    normals : None or (T, m, 3, 3) array_like of float
        Normal of each face corner in each frame (an ``(m, 3, 3)`` array is given to one frame).

    Returns
    -------
    up, meters_per_unit, start_frame, uvs, normals
        ``uvs`` float64 ``(m, 3, 2)``, ``normals`` float64 ``(T, m, 3, 3)`` (or None).

    Raises
    ------
    UsageError
        ``up``, ``meters_per_unit`` or ``start_frame`` out of their range.
    FormatError
        ``uvs`` or ``normals`` of the wrong shape or not finite.
    """
    where = _where(source)
    up = parse_up(up)
    try:
        mpu = float(meters_per_unit)
        start = float(start_frame)
    except (TypeError, ValueError):
        raise UsageError(f"meters_per_unit / start_frame: expected numbers, got {meters_per_unit!r} / {start_frame!r}") from None
    if not np.isfinite(mpu) or mpu <= 0:
        raise UsageError(f"meters_per_unit: expected a positive number, got {meters_per_unit!r}")
    if not np.isfinite(start):
        raise UsageError(f"start_frame: expected a finite number, got {start_frame!r}")
    if uvs is not None:
        uvs = np.asarray(uvs)
        if uvs.shape != (n_faces, 3, 2) or uvs.dtype.kind not in "fiu":
            raise FormatError(where, f"uvs: expected ({n_faces}, 3, 2) numbers (one per face corner), got shape {uvs.shape}")
        uvs = np.ascontiguousarray(uvs, np.float64)
        if not np.all(np.isfinite(uvs)):
            raise FormatError(where, "uvs: expected finite values, got NaN or inf")
    if normals is not None:
        normals = np.asarray(normals)
        if normals.ndim == 3 and n_frames == 1:
            normals = normals[None]
        if normals.shape != (n_frames, n_faces, 3, 3) or normals.dtype.kind not in "fiu":
            raise FormatError(
                where, f"normals: expected ({n_frames}, {n_faces}, 3, 3) numbers (per frame and face corner), got shape {normals.shape}"
            )
        normals = np.ascontiguousarray(normals, np.float64)
        if not np.all(np.isfinite(normals)):
            raise FormatError(where, "normals: expected finite values, got NaN or inf")
    return up, mpu, start, uvs, normals


def validate_mesh(Vs, F, source=None, warn: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The one validator at the boundary, for a single mesh or a sequence.

    Parameters
    ----------
    Vs : (n, 3) or (T, n, 3) array_like of float
        Positions of one mesh or of every frame.
    F : (m, 3) array_like of int
        Triangles.
    source : str, optional
        Where the arrays came from (a file name), for messages.
    warn : bool
        Emit :class:`MeshWarning` for degenerate faces, isolated vertices and
        several connected components.

    Returns
    -------
    Vs : (T, n, 3) float64
        Always with a frame axis.
    F : (m, 3) int64

    Raises
    ------
    FormatError
        Non-finite values, wrong shapes, no frames or faces, indices out of range.
    """
    where = _where(source)
    if _is_mesh_object(Vs):
        raise UsageError(
            f"vertices: got a {type(Vs).__name__ if not isinstance(Vs, (list, tuple)) else 'list of meshes'}; "
            "build the sequence with MeshSequence.from_trimesh(mesh or [meshes])"
        )
    Vs = np.asarray(Vs)
    if Vs.dtype.kind not in "fiu":
        raise FormatError(where, f"vertices: expected numbers, got dtype {Vs.dtype}")
    if Vs.ndim == 2:
        Vs = Vs[None]
    if Vs.ndim != 3 or Vs.shape[2] != 3:
        raise FormatError(where, f"vertices: expected a (T, n, 3) or (n, 3) array, got shape {Vs.shape}")
    if Vs.shape[0] == 0:
        raise FormatError(where, "vertices: expected at least one frame, got none")
    if Vs.shape[1] == 0:
        raise FormatError(where, "vertices: expected at least one vertex, got none")
    Vs = np.ascontiguousarray(Vs, dtype=np.float64)
    if not np.all(np.isfinite(Vs)):
        t, i = np.argwhere(~np.isfinite(Vs).all(axis=2))[0]
        raise FormatError(where, f"vertices: expected finite values, got NaN or inf at frame {t}, vertex {i}")
    F = validate_faces(F, Vs.shape[1], source)
    if warn:
        _warn_mesh(Vs[0], F, where)
    return Vs, F


def _is_mesh_object(x) -> bool:
    return looks_like_mesh(x) or (isinstance(x, (list, tuple)) and len(x) > 0 and looks_like_mesh(x[0]))


def _warn_mesh(V: np.ndarray, F: np.ndarray, where: str) -> None:
    n_deg = int(np.count_nonzero(degenerate_faces(V, F)))
    if n_deg:
        warnings.warn(f"{where}: {n_deg} degenerate face(s) (zero area)", MeshWarning, stacklevel=3)
    n_iso = int(np.count_nonzero(isolated_vertices(F, V.shape[0])))
    if n_iso:
        warnings.warn(f"{where}: {n_iso} isolated vertex/vertices (in no face)", MeshWarning, stacklevel=3)
    n_dup = int(np.count_nonzero(duplicate_faces(F)))
    if n_dup:
        warnings.warn(f"{where}: {n_dup} duplicate face(s) (the same three vertices as another face)",
                      MeshWarning, stacklevel=3)
    n_nm = non_manifold_edges(F)
    if n_nm:
        warnings.warn(f"{where}: {n_nm} non-manifold edge(s) (shared by more than two faces)", MeshWarning, stacklevel=3)
    n_comp = connected_components(F, V.shape[0], only_used=True)[0]
    if n_comp > 1:
        warnings.warn(f"{where}: {n_comp} connected components", MeshWarning, stacklevel=3)


def degenerate_faces(Vs: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Which faces are degenerate: a repeated corner, or (near) zero area, in each frame.

    A face is degenerate in a frame when ``|e1 x e2|^2 <= DEGENERATE_AREA_RTOL * d^4`` with
    ``d`` that frame's bounding-box diagonal (1 for a frame that is a single point), i.e. its area
    is tiny relative to the size of the mesh.  Frames are processed in chunks, so long sequences
    need no ``(T, m, 3)`` temporaries.

    Parameters
    ----------
    Vs : (T, n, 3) or (n, 3) float64
        Positions of every frame (or of one mesh).
    F : (m, 3) int64

    Returns
    -------
    (T, m) bool, or (m,) bool for an ``(n, 3)`` input

    Examples
    --------
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0]])
    >>> degenerate_faces(V, np.array([[0, 1, 2], [0, 1, 3], [0, 0, 2]])).tolist()
    [False, True, True]
    """
    single = Vs.ndim == 2
    Vs = Vs[None] if single else Vs
    repeated = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2])
    out = np.empty((Vs.shape[0], F.shape[0]), bool)
    chunk = max(1, _DEGENERATE_CHUNK // max(1, F.shape[0]))
    for t0 in range(0, Vs.shape[0], chunk):
        V = Vs[t0 : t0 + chunk]
        P0 = V[:, F[:, 0]]
        e1 = V[:, F[:, 1]] - P0
        e2 = V[:, F[:, 2]] - P0
        cx = e1[..., 1] * e2[..., 2] - e1[..., 2] * e2[..., 1]
        cy = e1[..., 2] * e2[..., 0] - e1[..., 0] * e2[..., 2]
        cz = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
        area2 = cx * cx + cy * cy + cz * cz
        diag = np.linalg.norm(V.max(axis=1) - V.min(axis=1), axis=1)
        diag[diag == 0] = 1.0
        out[t0 : t0 + chunk] = repeated | (area2 <= DEGENERATE_AREA_RTOL * diag[:, None] ** 4)
    return out[0] if single else out


def coordinate_bounds(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)``: the smallest and largest of each coordinate of the points ``V`` (``(..., 3)``), each ``(3,)``
    in ``V``'s dtype (NaN propagates as in ``min``/``max``).

    One reduction per coordinate over a strided view: ``V.min(axis=(0, 1))`` keeps the 3 coordinates as
    numpy's innermost loop and runs ~17x slower (a 420 x 8431 sequence: 0.25 CPU-s against 0.015, the
    command line checks every spec against it); the values are the same, min and max are exact.

    >>> coordinate_bounds(np.array([[[0.0, 2, -1], [1, -3, 4]]]))
    (array([ 0., -3., -1.]), array([1., 2., 4.]))
    """
    V = np.asarray(V)
    lo = np.array([V[..., k].min() for k in range(V.shape[-1])], dtype=V.dtype)
    hi = np.array([V[..., k].max() for k in range(V.shape[-1])], dtype=V.dtype)
    return lo, hi


def isolated_vertices(F: np.ndarray, n_vertices: int) -> np.ndarray:
    """``(n,) bool``: the vertices that are a corner of no face."""
    used = np.zeros(n_vertices, bool)
    used[F.ravel()] = True
    return ~used


def connected_components(F: np.ndarray, n_vertices: int, only_used: bool = False) -> tuple[int, np.ndarray]:
    """Connected components of the vertex graph.

    Parameters
    ----------
    F : (m, 3) int64
    n_vertices : int
    only_used : bool
        Do not count isolated vertices as components.

    Returns
    -------
    count : int
    labels : (n,) int64
        Component of each vertex (isolated vertices get their own label, or -1
        with ``only_used``).
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components as cc

    i = F[:, [0, 1, 2]].ravel()
    j = F[:, [1, 2, 0]].ravel()
    A = sp.coo_matrix((np.ones(i.size), (i, j)), shape=(n_vertices, n_vertices)).tocsr()
    n, labels = cc(A, directed=False)
    labels = labels.astype(np.int64)
    if only_used:
        used = np.zeros(n_vertices, bool)
        used[F.ravel()] = True
        kept = np.unique(labels[used])
        remap = -np.ones(n, np.int64)
        remap[kept] = np.arange(kept.size)
        labels = remap[labels]
        n = int(kept.size)
    return int(n), labels


def _row_keys(A: np.ndarray) -> np.ndarray:
    """One int64 per row of a small non-negative int array, equal exactly when the rows are (1-D sorts are fast)."""
    top = int(A.max()) + 1 if A.size else 1
    if top ** A.shape[1] < 2**62:
        key = np.zeros(A.shape[0], np.int64)
        for j in range(A.shape[1]):
            key = key * top + A[:, j]
        return key
    _, inv = np.unique(A, axis=0, return_inverse=True)  # huge meshes: slower but exact
    return inv.ravel().astype(np.int64)


def duplicate_faces(F: np.ndarray) -> np.ndarray:
    """``(m,) bool``: faces whose three vertices (in any order) are those of an earlier face.

    >>> duplicate_faces(np.array([[0, 1, 2], [2, 1, 0], [1, 2, 3], [0, 1, 2]])).tolist()
    [False, True, False, True]
    """
    _, first = np.unique(_row_keys(np.sort(F, axis=1)), return_index=True)
    dup = np.ones(F.shape[0], bool)
    dup[first] = False
    return dup


def edge_face_counts(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges ``(e, 2)`` (sorted pairs) and how many distinct faces use each ``(e,)``.

    Duplicate faces count once, so a doubled triangle does not hide its boundary; a face with a
    repeated corner contributes its non-degenerate edge(s) only.
    """
    U = F[~duplicate_faces(F)]
    E = np.sort(np.concatenate([U[:, [0, 1]], U[:, [1, 2]], U[:, [2, 0]]]), axis=1)
    E = E[E[:, 0] != E[:, 1]]
    if E.size == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0, np.int64)
    _, first, counts = np.unique(_row_keys(E), return_index=True, return_counts=True)
    return E[first], counts


def non_manifold_edges(F: np.ndarray) -> int:
    """Number of edges shared by more than two distinct faces."""
    return int(np.count_nonzero(edge_face_counts(F)[1] > 2))


def boundary_loops(F: np.ndarray) -> int:
    """Number of boundary loops (connected chains of edges used by one distinct face only)."""
    uniq, counts = edge_face_counts(F)
    b = uniq[counts == 1]
    if b.size == 0:
        return 0
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components as cc

    verts, inv = np.unique(b.ravel(), return_inverse=True)
    inv = inv.reshape(-1, 2)
    A = sp.coo_matrix((np.ones(len(inv)), (inv[:, 0], inv[:, 1])), shape=(verts.size, verts.size))
    return int(cc(A, directed=False)[0])


#: the fields the cached topology facts of a MeshSequence derive from (assigning one drops them)
_TOPOLOGY_INPUTS = ("vertices", "faces")


@dataclass(eq=False)
class MeshSequence:
    """A deforming mesh sequence: ``T`` frames of ``n`` vertices sharing ``m`` triangles.

    Parameters
    ----------
    vertices : (T, n, 3) float64
        Positions of every frame (an ``(n, 3)`` array is one frame).
    faces : (m, 3) int64
        Triangles, 0-based, shared by all frames.
    fps : float
        Frames per second.
    name : str, optional
    groups : dict of str to (k,) int64, optional
        Named vertex sets carried with the sequence (for instance the feet of
        the built-in walker); an edit spec can use them as handles
        (``{ group = "foot_l" }``).  The native NPZ format stores them.
    up : {"+Y", "+Z", "-Y", ...}
        The scene's up axis (USD ``upAxis``; glTF and Alembic are ``+Y``; Blender data ``+Z``); the
        §4 modes take their ground from it unless a spec section says ``up``.
    meters_per_unit : float
        Size of one coordinate unit in metres (USD ``metersPerUnit``); coordinates are never rescaled.
    start_frame : float
        Scene frame number of the first frame (PC2 start frame, USD start time code).
    uvs : (m, 3, 2) float64, optional
        Texture coordinates per face corner (the same in every frame).
    normals : (T, m, 3, 3) float64, optional
        Normals per frame and face corner, as read; dropped when the positions change
        (:meth:`replace` with new ``vertices``), since they describe the old ones.

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]])
    >>> seq = MeshSequence(np.stack([V, V + 1]), [[0, 1, 2]], fps=24)
    >>> seq.n_frames, seq.n_vertices, seq.n_faces
    (2, 3, 1)
    >>> seq[1:].n_frames
    1
    """

    vertices: np.ndarray
    faces: np.ndarray
    fps: float = 30.0
    name: str | None = None
    groups: dict = field(default_factory=dict)
    up: str = "+Y"
    meters_per_unit: float = 1.0
    start_frame: float = 0.0
    uvs: np.ndarray | None = field(default=None, repr=False)
    normals: np.ndarray | None = field(default=None, repr=False)
    _validated: bool = field(default=False, repr=False)

    def __post_init__(self):
        if not self._validated:
            self.vertices, self.faces = validate_mesh(self.vertices, self.faces, source=self.name, warn=False)
            self.groups = validate_groups(self.groups, self.vertices.shape[1], source=self.name)
        self.up, self.meters_per_unit, self.start_frame, self.uvs, self.normals = validate_attributes(
            self.up, self.meters_per_unit, self.start_frame, self.uvs, self.normals,
            self.vertices.shape[0], self.faces.shape[0], source=self.name,
        )
        fps = float(self.fps)
        if not np.isfinite(fps) or fps <= 0:
            raise UsageError(f"fps: expected a positive number, got {self.fps!r}")
        self.fps = fps
        self._validated = True

    # -- interop -----------------------------------------------------------
    @classmethod
    def from_trimesh(cls, meshes, fps: float = 30.0, name: str | None = None, groups=None) -> "MeshSequence":
        """A sequence from one ``trimesh.Trimesh`` or a list of them (one per frame, the same faces; per-corner
        ``uvs`` when the first mesh has texture coordinates); see :func:`meshseq.core.interop.trimesh_fields`."""
        return cls(**trimesh_fields(meshes, name=name), fps=fps, groups=groups or {})

    def to_trimesh(self, frame: int = 0):
        """Frame ``frame`` as a ``trimesh.Trimesh`` (needs the ``trimesh`` extra); see :func:`meshseq.core.interop.to_trimesh`."""
        return to_trimesh(self, frame)

    # -- sizes -------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[1])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def __len__(self) -> int:
        return self.n_frames

    # -- frames ------------------------------------------------------------
    def frame(self, k: int) -> np.ndarray:
        """Positions of frame ``k``, ``(n, 3)`` (negative indices count from the end)."""
        if not -self.n_frames <= k < self.n_frames:
            raise UsageError(f"frame {k} out of range for {self.n_frames} frames")
        return self.vertices[k]

    def __getitem__(self, key) -> "MeshSequence":
        if isinstance(key, (int, np.integer)):
            key = slice(int(key), int(key) + 1 if key != -1 else None)
        if not isinstance(key, slice):
            key = np.asarray(key)
        Vs = self.vertices[key]
        if Vs.shape[0] == 0:
            raise UsageError(f"frames {key}: selects no frame of {self.n_frames}")
        first = int(np.arange(self.n_frames)[key][0])
        normals = None if self.normals is None else self.normals[key]
        return self.replace(vertices=Vs, normals=normals, start_frame=self.start_frame + first)

    def frames(self, spec: str | None) -> "MeshSequence":
        """Slice by a frame range ``"a:b"`` (Python slice syntax, ``b`` exclusive; ``"a:b:s"`` too).

        Examples
        --------
        >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]])
        >>> seq = MeshSequence(np.stack([V + t for t in range(10)]), [[0, 1, 2]])
        >>> seq.frames("2:8:3").n_frames, seq.frames("-1").n_frames
        (2, 1)
        >>> seq.frames("12")
        Traceback (most recent call last):
        ...
        meshseq.errors.UsageError: --frames: frame 12 out of range for 10 frames (expected 0..9)
        """
        if spec is None or spec == "":
            return self
        text = str(spec).strip()
        parts = text.split(":")
        T = self.n_frames
        try:
            if len(parts) > 3:
                raise ValueError
            nums = [int(p) if p.strip() else None for p in parts]
        except ValueError:
            raise UsageError(f"--frames: expected k, a:b or a:b:step (integers, e.g. 0:24), got {spec!r}") from None
        if len(nums) == 1:
            k = nums[0]
            if k is None or not -T <= k < T:
                raise UsageError(f"--frames: frame {k} out of range for {T} frames (expected 0..{T - 1})")
            return self[k]
        if len(nums) == 3 and nums[2] is not None and nums[2] == 0:
            raise UsageError(f"--frames: expected a non-zero step, got {spec!r}")
        s = slice(*nums)
        if len(range(*s.indices(T))) == 0:
            raise UsageError(f"--frames: {text} selects no frame of {T} (expected a range inside 0..{T - 1})")
        return self[s]

    def replace(self, **changes) -> "MeshSequence":
        """A copy with some fields replaced (validated again unless only ``name``/``fps`` change).

        New ``vertices`` drop the normals (they describe the old positions) unless ``normals`` is
        given too; new ``faces`` drop UVs and normals likewise.
        """
        kw = dict(vertices=self.vertices, faces=self.faces, fps=self.fps, name=self.name, groups=self.groups,
                  up=self.up, meters_per_unit=self.meters_per_unit, start_frame=self.start_frame,
                  uvs=self.uvs, normals=self.normals)
        if "vertices" in changes or "faces" in changes:
            kw["normals"] = None
        if "faces" in changes:
            kw["uvs"] = None
        kw.update(changes)
        revalidate = "vertices" in changes or "faces" in changes
        if "groups" in changes and not revalidate:
            kw["groups"] = validate_groups(kw["groups"], self.n_vertices, source=self.name)
        return MeshSequence(**kw, _validated=not revalidate)

    def copy(self) -> "MeshSequence":
        groups = {k: v.copy() for k, v in self.groups.items()}
        return MeshSequence(
            self.vertices.copy(), self.faces.copy(), self.fps, self.name, groups, self.up, self.meters_per_unit,
            self.start_frame, None if self.uvs is None else self.uvs.copy(),
            None if self.normals is None else self.normals.copy(), _validated=True,
        )

    # -- derived -----------------------------------------------------------
    @property
    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corner over all frames, each ``(3,)``."""
        return coordinate_bounds(self.vertices)

    @property
    def diagonal(self) -> float:
        """Length of the bounding-box diagonal over all frames."""
        lo, hi = self.bbox
        return float(np.linalg.norm(hi - lo))

    @property
    def duration(self) -> float:
        return self.n_frames / self.fps

    def __setattr__(self, name, value):
        # the topology facts below are kept until ``vertices`` or ``faces`` is assigned again
        if name in _TOPOLOGY_INPUTS:
            self.__dict__.pop("_topology", None)
        object.__setattr__(self, name, value)

    def _topology_facts(self) -> tuple[int, int]:
        """``(components, boundary loops)``, computed once per assignment of ``faces`` / ``vertices``."""
        facts = self.__dict__.get("_topology")
        if facts is None:
            facts = (connected_components(self.faces, self.n_vertices, only_used=True)[0], boundary_loops(self.faces))
            self.__dict__["_topology"] = facts
        return facts

    @property
    def n_components(self) -> int:
        return self._topology_facts()[0]

    @property
    def n_boundary_loops(self) -> int:
        return self._topology_facts()[1]

    def summary(self) -> dict:
        """Facts about the sequence as a JSON-ready dict (what ``meshseq info`` reports).

        Returns
        -------
        dict
            ``name``, ``frames``, ``vertices``, ``faces``, ``fps``, ``duration_s``, ``bbox``
            (``min``, ``max``: 3 floats each, ``diagonal``), ``components``, ``boundary_loops``,
            ``boundary_edges``, ``non_manifold_edges`` (shared by more than two faces), ``duplicate_faces``,
            ``closed`` (every edge has exactly two faces), ``degenerate_faces`` (in frame 0), ``degenerate_faces_any_frame``,
            ``isolated_vertices``, ``connectivity`` (always ``"constant"``: one face array serves
            every frame), ``groups`` (name -> vertex count, sorted by name), ``up``,
            ``meters_per_unit``, ``start_frame``, and ``uvs`` / ``normals`` (whether they are carried).

        Examples
        --------
        >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]])
        >>> s = MeshSequence(np.stack([V, V * [1, 0, 1]]), [[0, 1, 2]]).summary()
        >>> s["frames"], s["boundary_loops"], s["degenerate_faces"], s["degenerate_faces_any_frame"]
        (2, 1, 0, 1)
        """
        lo, hi = self.bbox
        deg = degenerate_faces(self.vertices, self.faces)
        return summary_dict(self, lo, hi, deg[0], deg.any(axis=0), self.n_components, self.n_boundary_loops)

    def group_summary(self, frame: int = 0) -> dict:
        """Per named group at ``frame``: ``vertices`` (count), ``centroid``, ``bbox`` (``min``, ``max``), ``radius``.

        ``radius`` is the largest distance of a member from the centroid, so the sphere
        ``{center = centroid, radius = radius}`` holds the group (and maybe more) at that frame.

        Examples
        --------
        >>> V = np.array([[0., 0, 0], [2, 0, 0], [0, 2, 0]])
        >>> MeshSequence(V, [[0, 1, 2]], groups={"a": [0, 1]}).group_summary()["a"]["centroid"]
        [1.0, 0.0, 0.0]
        """
        V = self.frame(frame)
        out = {}
        for name, ids in sorted(self.groups.items()):
            out[name] = point_stats(V[ids], radius=True)
        return out

    def __repr__(self) -> str:
        nm = f" {self.name!r}" if self.name else ""
        return (
            f"<MeshSequence{nm}: {self.n_frames} frames, {self.n_vertices} vertices, "
            f"{self.n_faces} faces, {self.fps:g} fps>"
        )


def point_stats(P: np.ndarray, radius: bool = False) -> dict:
    """``vertices`` (count), ``centroid`` and ``bbox`` (``min``, ``max``) of the points ``P`` (n, 3), JSON-ready.

    With ``radius``, also the largest distance of a point from the centroid.

    >>> point_stats(np.array([[0., 0, 0], [2, 0, 0]]), radius=True)["radius"]
    1.0
    """
    c = P.mean(axis=0)
    out = {"vertices": int(P.shape[0]), "centroid": [float(x) for x in c],
           "bbox": {"min": [float(x) for x in P.min(axis=0)], "max": [float(x) for x in P.max(axis=0)]}}
    if radius:
        out["radius"] = float(np.linalg.norm(P - c, axis=1).max())
    return out


def summary_dict(seq, lo, hi, degenerate0, degenerate_any, components: int, loops: int) -> dict:
    """The ``summary()`` dict of an eager or a lazy sequence from what needs its frames (bbox, degenerate faces).

    Everything else (edge counts, duplicates, closedness, isolated vertices, groups, attributes) comes
    from ``seq``'s faces and attributes, so both kinds of sequence report the same topology facts.
    """
    _, counts = edge_face_counts(seq.faces)
    return {
        "name": seq.name,
        "frames": seq.n_frames,
        "vertices": seq.n_vertices,
        "faces": seq.n_faces,
        "fps": seq.fps,
        "duration_s": seq.duration,
        "bbox": {"min": [float(x) for x in lo], "max": [float(x) for x in hi],
                 "diagonal": float(np.linalg.norm(np.asarray(hi, np.float64) - np.asarray(lo, np.float64)))},
        "components": int(components),
        "boundary_loops": int(loops),
        "boundary_edges": int(np.count_nonzero(counts == 1)),
        "non_manifold_edges": int(np.count_nonzero(counts > 2)),
        "duplicate_faces": int(np.count_nonzero(duplicate_faces(seq.faces))),
        # closed: every edge has exactly two faces (no boundary, nothing non-manifold)
        "closed": bool(counts.size) and bool(np.all(counts == 2)),
        "degenerate_faces": int(np.count_nonzero(degenerate0)),
        "degenerate_faces_any_frame": int(np.count_nonzero(degenerate_any)),
        "isolated_vertices": int(np.count_nonzero(isolated_vertices(seq.faces, seq.n_vertices))),
        # readers of multi-file formats refuse files whose faces differ
        "connectivity": "constant",
        "groups": {k: int(v.size) for k, v in sorted(seq.groups.items())},
        "up": seq.up,
        "meters_per_unit": seq.meters_per_unit,
        "start_frame": seq.start_frame,
        "uvs": seq.uvs is not None,
        "normals": getattr(seq, "normals", None) is not None,
    }
