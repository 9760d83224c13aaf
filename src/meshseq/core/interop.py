"""Python interop: trimesh meshes to and from sequences (the optional ``trimesh`` extra).

>>> import trimesh                                              # doctest: +SKIP
>>> seq = MeshSequence.from_trimesh([m0, m1, m2], fps=24)       # doctest: +SKIP
>>> mesh = seq.to_trimesh(1)                                    # doctest: +SKIP

Only numpy is needed to build a sequence from objects that look like trimesh meshes (``vertices``,
``faces``); trimesh itself is imported only by :func:`to_trimesh`.  This module sits below
:mod:`meshseq.core.sequence`: :func:`trimesh_fields` gives the fields ``MeshSequence.from_trimesh``
builds the sequence from.
"""

from __future__ import annotations

import numpy as np

from .errors import FormatError, UsageError

__all__ = ["trimesh_fields", "to_trimesh", "looks_like_mesh", "per_vertex"]


def looks_like_mesh(x) -> bool:
    """Whether ``x`` is a mesh object (``vertices`` and ``faces`` attributes), such as a ``trimesh.Trimesh``."""
    return hasattr(x, "vertices") and hasattr(x, "faces") and not isinstance(x, np.ndarray)


def per_vertex(corner_values: np.ndarray, F: np.ndarray, n_vertices: int) -> np.ndarray | None:
    """``(n, k)`` when every vertex has the same value at all its corners (glTF, trimesh need that), else None."""
    k = corner_values.shape[-1]
    out = np.zeros((n_vertices, k))
    flat_f = F.ravel()
    flat_v = corner_values.reshape(-1, k)
    out[flat_f] = flat_v
    if not np.array_equal(out[flat_f], flat_v):
        return None
    return out


def _uv_of(mesh):
    visual = getattr(mesh, "visual", None)
    uv = getattr(visual, "uv", None) if getattr(visual, "kind", None) == "texture" else None
    return None if uv is None else np.asarray(uv, np.float64)


def trimesh_fields(meshes, name: str | None = None) -> dict:
    """The ``MeshSequence`` fields of one ``trimesh.Trimesh`` or a list of them (one per frame, the same faces).

    Parameters
    ----------
    meshes : Trimesh or sequence of Trimesh
        Frames; each must have the faces of the first (meshes loaded with ``process=False`` keep
        their vertex order).
    name : str, optional
        Default: the first mesh's ``metadata["name"]`` when there is one.

    Returns
    -------
    dict
        ``vertices`` (T, n, 3), ``faces``, ``name`` and per-corner ``uvs`` (when the first mesh has
        texture coordinates, else None).

    Raises
    ------
    UsageError
        Not a mesh, or no meshes.
    FormatError
        A frame whose vertex count or faces differ from the first mesh's.
    """
    items = [meshes] if looks_like_mesh(meshes) else list(meshes)
    if not items:
        raise UsageError("from_trimesh: expected at least one mesh, got none")
    for k, m in enumerate(items):
        if not looks_like_mesh(m):
            raise UsageError(f"from_trimesh: item {k}: expected a trimesh.Trimesh (vertices, faces), got {type(m).__name__}")
    F0 = np.asarray(items[0].faces)
    V0 = np.asarray(items[0].vertices)
    for k, m in enumerate(items[1:], start=1):
        V, F = np.asarray(m.vertices), np.asarray(m.faces)
        if V.shape != V0.shape:
            raise FormatError(f"mesh {k}", f"{V.shape[0]} vertices, expected {V0.shape[0]} as in mesh 0")
        if F.shape != F0.shape or not np.array_equal(F, F0):
            raise FormatError(f"mesh {k}", "faces differ from mesh 0 (load with process=False to keep the topology)")
    Vs = np.stack([np.asarray(m.vertices, np.float64) for m in items])
    uv = _uv_of(items[0])
    uvs = uv[F0] if uv is not None and uv.shape == (V0.shape[0], 2) else None
    if name is None:
        meta = getattr(items[0], "metadata", None) or {}
        name = meta.get("name") if isinstance(meta.get("name"), str) else None
    return {"vertices": Vs, "faces": F0, "name": name, "uvs": uvs}


def to_trimesh(seq, frame: int = 0):
    """Frame ``frame`` of ``seq`` as a ``trimesh.Trimesh`` (``process=False``: vertex order kept).

    UVs go to a texture visual when the sequence has one UV per vertex.
    """
    try:
        import trimesh
    except ImportError:
        raise UsageError("to_trimesh needs trimesh: pip install 'meshseq[trimesh]'") from None
    V = seq.frame(frame)
    kw = {}
    if seq.uvs is not None:
        uv = per_vertex(seq.uvs, seq.faces, seq.n_vertices)
        if uv is not None:
            kw["visual"] = trimesh.visual.TextureVisuals(uv=uv)
    mesh = trimesh.Trimesh(vertices=V.copy(), faces=seq.faces.copy(), process=False, **kw)
    if seq.name:
        mesh.metadata["name"] = seq.name
    return mesh
