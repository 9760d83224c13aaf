"""Alembic (``.abc``, Ogawa) through the optional ``alembic3d`` wheel.

Read: the first ``PolyMesh`` (or ``SubD``) object in the hierarchy, or
``prim="/Parent/Shape"``.  Each sample of its positions is one frame; samples
are selected by their *time* (from the object's time sampling) because
``ISampleSelector(int)`` would be taken as a time in seconds.  fps is
``1 / time per cycle`` of a uniform sampling (else the mean spacing).
Alembic stores polygons clockwise; they are reversed to counter-clockwise
and fan-triangulated.  Positions are returned in **world space**: the
matrices of the parent ``Xform`` objects (sampled at the same time, stopping
where ``inheritsXforms`` is false) are applied.  ``local=True`` returns the
shape's own (local) space instead.

Write: ``/<name>`` Xform (identity) with a ``<name>Shape`` PolyMesh whose
positions are sampled uniformly at ``(start_frame + k) / fps``, triangles stored
clockwise, UVs and normals as face-varying parameters.  Positions are float32.
A sequence whose ``up`` is not ``+Y`` is turned to Y up (exactly: the rotation
only permutes and negates coordinates), as Alembic readers expect.  Groups are
not stored.  Read: ``up`` is ``+Y``, the first sample time gives ``start_frame``.

Only Ogawa archives are read (the HDF5 back end is not in the wheel).  The
alembic3d C++ library trusts the archive's internal offsets: a corrupted
(not merely truncated) archive can crash the interpreter inside it, which no
Python code can catch; meshseq checks the magic and lets Alembic report what
it detects.
"""

from __future__ import annotations

import contextlib
import gc
import re
from pathlib import Path

import numpy as np

from ..core._fileutil import atomic_path, check_output
from ..core.axes import to_y_up
from ..core.errors import FormatError, MeshseqError, UsageError
from ..core.lazy import LazySequence
from ..core.sequence import MeshSequence
from ._common import (OVERWRITE_HINT, AppendingWriter, fan_triangulate, finish, float32_frames, require,
                      reverse_polygons)
from ._corners import expand, triangle_corners, y_up

__all__ = ["read_abc", "save_abc", "open_abc", "AbcFrames", "AbcWriter"]


def _abc(verb: str = "reading"):
    return require("alembic3d", ".abc", "alembic", "alembic3d", verb)


def _find_mesh(top, G, prim):
    stack = [top]
    while stack:
        o = stack.pop(0)
        md = o.getMetaData()
        if prim is None or o.getFullName() == prim:
            if G.IPolyMesh.matches(md):
                return o, "polymesh"
            if G.ISubD.matches(md):
                return o, "subd"
            if prim is not None:
                return o, None
        stack.extend(o.getChild(i) for i in range(o.getNumChildren()))
    return None, None


def _world_matrix(obj, A, G, time: float) -> np.ndarray:
    M = np.eye(4)
    p = obj.getParent()
    while p is not None and p.valid() and p.getFullName() != "/":
        if G.IXform.matches(p.getMetaData()):
            sch = G.IXform(p, A.WrapExistingFlag.kWrapExisting).getSchema()
            v = sch.getValue(A.ISampleSelector(float(time))) if sch.getNumSamples() else None
            if v is not None:
                M = M @ np.asarray(v.getMatrix(), np.float64)
                if not v.getInheritsXforms():
                    break
        p = p.getParent()
    return M


def _open(path: Path, prim):
    """``(A, G, archive, object, schema, sample times)`` of an archive's mesh (nothing sampled yet)."""
    a = _abc()
    A, G = a.Abc, a.AbcGeom
    with open(path, "rb") as f:
        head = f.read(16)
    if head[:5] != b"Ogawa" or len(head) < 16:
        what = "an HDF5 archive (not supported; re-export as Ogawa)" if head[:4] == b"\x89HDF" else repr(head[:5])
        raise FormatError(path, f"expected an Alembic Ogawa archive (magic b'Ogawa'), got {what}")
    arc = A.IArchive(str(path))
    obj, kind = _find_mesh(arc.getTop(), G, prim)
    if obj is None or kind is None:
        what = f"prim {prim!r}: expected a PolyMesh" if prim else "expected a PolyMesh object"
        raise FormatError(path, f"{what}, found none")
    cls = G.IPolyMesh if kind == "polymesh" else G.ISubD
    sch = cls(obj, A.WrapExistingFlag.kWrapExisting).getSchema()
    ns = sch.getNumSamples()
    if ns == 0:
        raise FormatError(path, f"{obj.getFullName()}: no samples")
    ts = sch.getTimeSampling()
    return A, G, arc, obj, sch, [ts.getSampleTime(k) for k in range(ns)]


def _sample(A, G, obj, sch, t: float, local: bool):
    """``(sample, positions (n, 3) float64)`` at time ``t``, in world space unless ``local``."""
    s = sch.getValue(A.ISampleSelector(float(t)))
    P = np.array(s.getPositions(), np.float64)
    if not local:
        M = _world_matrix(obj, A, G, t)
        if not np.array_equal(M, np.eye(4)):
            P = P @ M[:3, :3] + M[3, :3]
    return s, P


def _fps(sch, times):
    tst = sch.getTimeSampling().getTimeSamplingType()
    if tst.isUniform():
        file_fps = 1.0 / tst.getTimePerCycle()
    elif len(times) >= 2 and times[-1] > times[0]:
        file_fps = (len(times) - 1) / (times[-1] - times[0])
    else:
        return None
    return float(f"{file_fps:.6g}")


@contextlib.contextmanager
def _reading(path):
    """What the alembic library raises for a bad archive, as a FormatError naming the file."""
    try:
        yield
    except MeshseqError:  # ours (a bad archive, a missing alembic3d): as they are
        raise
    except (RuntimeError, UnicodeDecodeError, ValueError, TypeError) as e:
        raise FormatError(path, f"expected an Alembic (Ogawa) archive, could not read it ({type(e).__name__}: "
                          f"{str(e)[:100]})") from None


def _mesh(path, obj, counts, idx, uv):
    """``(F, corners, uvs, name)`` from sample 0's polygons and UV parameter."""
    F = fan_triangulate(counts, reverse_polygons(counts, idx, str(path)), str(path))
    corners = triangle_corners(counts, str(path), reverse=True)
    uvs = expand(uv[0], uv[1], corners, F, counts) if uv is not None else None
    return F, corners, uvs, re.sub(r"Shape$", "", obj.getName()) or path.stem


def read_abc(path, faces=None, fps=None, prim: str | None = None, local: bool = False) -> MeshSequence:
    """Read an Alembic archive's mesh as a sequence (world space unless ``local``).

    Raises
    ------
    FormatError
        Not an Alembic archive (or truncated), no PolyMesh (or ``prim`` is not
        one), topology that changes between samples.
    """
    path = Path(path)
    with _reading(path):
        A, G, arc, obj, sch, times = _open(path, prim)
        frames = []
        counts0 = idx0 = None
        for k, t in enumerate(times):
            s, P = _sample(A, G, obj, sch, t, local)
            if k == 0 or sch.getTopologyVariance() == G.MeshTopologyVariance.kHeterogenousTopology:
                counts = np.array(s.getFaceCounts(), np.int64)
                idx = np.array(s.getFaceIndices(), np.int64)
                if counts0 is None:
                    counts0, idx0 = counts, idx
                elif counts.shape != counts0.shape or idx.shape != idx0.shape or np.any(idx != idx0) or np.any(counts != counts0):
                    raise FormatError(path, f"{obj.getFullName()}: topology at sample {k} differs from sample 0")
            if frames and P.shape != frames[0].shape:
                raise FormatError(path, f"sample {k}: {P.shape[0]} positions, expected {frames[0].shape[0]}")
            if k == 0:
                attrs = {"up": "+Y"}  # Alembic's convention (Blender's exporter turns Z up into Y up)
                uv = _corner_param(sch.getUVsParam(), A, t)
            nrm = _corner_param(sch.getNormalsParam(), A, t) if hasattr(sch, "getNormalsParam") else None  # SubD: none
            normals = (normals + [nrm] if k and normals is not None and nrm is not None else None) if k else ([nrm] if nrm is not None else None)
            frames.append(P)
        file_fps = _fps(sch, times)
    F, corners, attrs["uvs"], name = _mesh(path, obj, counts0, idx0, uv)
    attrs["start_frame"] = float(np.round(times[0] * (fps or file_fps or 30.0), 6))
    if normals is not None and all(n[1] == normals[0][1] for n in normals):
        per = [expand(n[0], n[1], corners, F, counts0) for n in normals]
        if all(e is not None for e in per):
            attrs["normals"] = np.stack(per)
    attrs = {k: v for k, v in attrs.items() if v is not None}
    return finish(np.stack(frames), F, path, fps=fps, file_fps=file_fps, name=name, **attrs)


class AbcFrames:
    """Frame source over an archive's mesh samples: a frame range reads those samples only."""

    def __init__(self, path: Path, A, G, arc, obj, sch, times, n: int, local: bool, topology):
        self.path, self.A, self.G, self.arc, self.obj, self.sch = path, A, G, arc, obj, sch
        self.times, self.local, self.topology = times, local, topology
        self.n_frames, self.n_vertices = len(times), int(n)
        self.dtype = np.dtype(np.float64)
        self.chunk_frames = 16
        self.varying = sch.getTopologyVariance() == G.MeshTopologyVariance.kHeterogenousTopology

    def read(self, a: int, b: int) -> np.ndarray:
        out = np.empty((b - a, self.n_vertices, 3))
        with _reading(self.path):
            for k in range(a, b):
                s, P = _sample(self.A, self.G, self.obj, self.sch, self.times[k], self.local)
                if P.shape != (self.n_vertices, 3):
                    raise FormatError(self.path, f"sample {k}: {P.shape[0]} positions, expected {self.n_vertices}")
                if self.varying and (not np.array_equal(np.array(s.getFaceCounts(), np.int64), self.topology[0])
                                     or not np.array_equal(np.array(s.getFaceIndices(), np.int64), self.topology[1])):
                    raise FormatError(self.path, f"{self.obj.getFullName()}: topology at sample {k} differs from sample 0")
                out[k - a] = P
        return out


def open_abc(path, faces=None, fps=None, prim: str | None = None, local: bool = False):
    """An archive's mesh as a :class:`~meshseq.streaming.LazySequence`: sample 0 is read for the topology and
    UVs, the positions of a frame range when asked for (per-frame normals are not carried)."""
    path = Path(path)
    with _reading(path):
        A, G, arc, obj, sch, times = _open(path, prim)
        s, P = _sample(A, G, obj, sch, times[0], local)
        counts0 = np.array(s.getFaceCounts(), np.int64)
        idx0 = np.array(s.getFaceIndices(), np.int64)
        uv = _corner_param(sch.getUVsParam(), A, times[0])
        file_fps = _fps(sch, times)
    F, corners, uvs, name = _mesh(path, obj, counts0, idx0, uv)
    src = AbcFrames(path, A, G, arc, obj, sch, times, P.shape[0], local, (counts0, idx0))
    rate = fps or file_fps or 30.0
    return LazySequence(src, F, fps=rate, name=name, up="+Y", start_frame=float(np.round(times[0] * rate, 6)), uvs=uvs)


_SCOPES = {"kVertexScope": "vertex", "kVaryingScope": "varying", "kFacevaryingScope": "faceVarying",
           "kUniformScope": "uniform", "kConstantScope": "constant"}


def _corner_param(param, A, t):
    """(values, interpolation) of a UV or normal geometry parameter at time ``t``, or None."""
    if param is None or not param.valid() or param.getNumSamples() == 0:
        return None
    v = param.getExpandedValue(A.ISampleSelector(float(t)))
    vals = np.array(v.getVals(), np.float64)
    scope = _SCOPES.get(str(v.getScope()).rsplit(".", 1)[-1])
    return (vals, scope) if scope and vals.size else None


class _Archive:
    """An open Alembic archive at ``tmp`` with the PolyMesh of ``like`` (faces, UVs, fps, start frame, name):
    :meth:`add` writes one sample (Alembic writes it out as it comes), :meth:`finish` releases the objects,
    which completes the file."""

    def __init__(self, tmp: Path, like):
        a = _abc("writing")
        A, self.G, C = a.Abc, a.AbcGeom, a.AbcCoreAbstract
        import imath

        self.imath = imath
        self.arc = A.OArchive(str(tmp))
        tsi = self.arc.addTimeSampling(C.TimeSampling(1.0 / like.fps, like.start_frame / like.fps))
        name = re.sub(r"[^A-Za-z0-9_]", "_", like.name or "mesh") or "mesh"
        self.xf = self.G.OXform(self.arc.getTop(), name)
        self.xf.getSchema().set(self.G.XformSample())
        self.pm = self.G.OPolyMesh(self.xf, name + "Shape", tsi)
        self.sch = self.pm.getSchema()
        self.ind = imath.IntArrayFromBuffer(np.ascontiguousarray(like.faces[:, ::-1].ravel(), dtype=np.int32))
        self.cnt = imath.IntArrayFromBuffer(np.full(like.n_faces, 3, np.int32))
        self.fv = self.G.GeometryScope.kFacevaryingScope
        self.uv = None
        if like.uvs is not None:  # per corner, in the stored (clockwise) corner order
            self.uv = self.G.OV2fGeomParamSample(imath.V2fArrayFromBuffer(
                np.ascontiguousarray(like.uvs[:, ::-1].reshape(-1, 2), np.float32)), self.fv)
        self.k = 0

    def add(self, V: np.ndarray, N=None) -> None:
        """One frame: positions ``V (n, 3)`` float32 (Y up), corner normals ``N (m, 3, 3)`` or None."""
        G, imath = self.G, self.imath
        P = imath.V3fArrayFromBuffer(np.ascontiguousarray(V, np.float32))
        nrm = None
        if N is not None:
            nrm = G.ON3fGeomParamSample(imath.V3fArrayFromBuffer(np.ascontiguousarray(N[:, ::-1].reshape(-1, 3), np.float32)), self.fv)
        if self.uv is not None or nrm is not None:  # repeated arrays are stored once by Alembic
            extra = (self.uv if self.uv is not None else G.OV2fGeomParamSample(),) + ((nrm,) if nrm is not None else ())
            self.sch.set(G.OPolyMeshSchemaSample(P, self.ind, self.cnt, *extra))
        else:
            self.sch.set(G.OPolyMeshSchemaSample(P, self.ind, self.cnt) if self.k == 0 else G.OPolyMeshSchemaSample(P))
        self.k += 1

    def finish(self) -> None:
        """Release the archive's objects (children first): Alembic writes the file's end then."""
        self.sch = self.pm = self.xf = self.uv = self.ind = self.cnt = None
        self.arc = None
        gc.collect()


def _write(tmp: Path, seq: MeshSequence, Vs: np.ndarray, normals) -> None:
    out = _Archive(tmp, seq)
    for k in range(seq.n_frames):
        out.add(Vs[k], None if normals is None else normals[k])
    out.finish()


class AbcWriter(AppendingWriter):
    """Append frames to a new Alembic archive, each sample written as it comes (no sequence held); the
    file appears on :meth:`close` (atomically).  What :func:`save_abc` writes, without per-frame normals
    (a lazy sequence carries none).  Read back by :func:`read_abc` / :func:`open_abc`."""

    def __init__(self, path, like, n_frames: int, overwrite: bool = True, inputs=(), *,
                 overwrite_hint: str = OVERWRITE_HINT):
        _abc("writing")
        self.path = Path(path)
        check_output(self.path, overwrite, inputs, overwrite_hint)
        self.n_frames, self.n_vertices, self.where = int(n_frames), int(like.n_vertices), str(self.path)
        if self.n_frames < 1:
            raise UsageError(f"{self.path}: expected at least one frame to write, got {self.n_frames}")
        self.R = None if like.up == "+Y" else to_y_up(like.up)  # Alembic is Y up
        self._ctx = atomic_path(self.path)
        self._out = _Archive(self._ctx.__enter__(), like)
        self.files = [self.path]

    def append(self, V) -> None:
        V = np.asarray(self._frames(V), np.float32)
        if self.R is not None:
            V = V @ self.R.T.astype(np.float32)
        for k in range(V.shape[0]):
            self._out.add(V[k])

    def close(self) -> list:
        self._check_count()
        self._out.finish()
        self._ctx.__exit__(None, None, None)
        return self.files

    def abort(self) -> None:
        if self._out is not None:
            self._out.finish()
            self._out = None
        try:
            self._ctx.__exit__(RuntimeError, RuntimeError("aborted"), None)
        except RuntimeError:
            pass


def save_abc(
    seq: MeshSequence,
    path,
    overwrite: bool = True,
    inputs=(),
    *,
    overwrite_hint: str = OVERWRITE_HINT,
):
    """Save as an Alembic (Ogawa) archive: one PolyMesh, uniform time sampling at fps."""
    _abc("writing")
    path = Path(path)
    check_output(path, overwrite, inputs, overwrite_hint)
    Vs, normals = y_up(seq, float32_frames(seq, path))  # Alembic is Y up
    with atomic_path(path) as tmp:
        _write(tmp, seq, Vs, normals)
    return [path]
