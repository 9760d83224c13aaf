"""USD (``.usd``, ``.usda``, ``.usdc``) through usd-core (``pxr``).

Written: one ``UsdGeom.Mesh`` (default prim ``/<name>``) with ``points``
time-sampled at time codes ``0 .. T-1``, ``timeCodesPerSecond`` and
``framesPerSecond`` equal to fps, start/end time codes, ``extent`` per time,
``faceVertexCounts``/``faceVertexIndices``, ``subdivisionScheme = none`` and
each group as an int array attribute ``meshseq:group:<name>``; the sequence
name (unsanitized) is kept in the prim's customData ``meshseq:name``.  USD points are
float32, so coordinates are rounded to float32 (exact for float32 values).

Read: the first Mesh prim (or ``prim="/path"``), polygons fan-triangulated,
left-handed orientation turned into counter-clockwise triangles, points in
world space (parent transforms applied at each time; ``local=True`` keeps
the prim's own space).  Time samples of ``points`` are the frames; a mesh
without samples is one frame.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..core._fileutil import atomic_dir, atomic_path, check_output
from ..core.lazy import LazySequence
from ..core.errors import FormatError, UsageError
from ..core.sequence import MeshSequence
from ._common import (OVERWRITE_HINT, AppendingWriter, fan_triangulate, finish, float32_frames, require,
                      reverse_polygons)
from ..core.axes import up_from_token
from ._corners import expand, triangle_corners

__all__ = ["read_usd", "save_usd", "open_usd", "UsdFrames", "UsdWriter", "clips_folder"]

_GROUP_PREFIX = "meshseq:group:"


def _pxr(verb: str = "reading"):
    require("pxr", ".usd", "usd", "usd-core", verb)
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    return Gf, Sdf, Usd, UsdGeom, Vt


def _open_stage(path: Path):
    Gf, Sdf, Usd, UsdGeom, Vt = _pxr()
    from pxr import Tf

    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as e:
        try:
            text = str(e)
        except UnicodeDecodeError:  # pxr's message can quote undecodable bytes of the file
            text = ""
        quoted = re.findall(r": '(.*?)'\s*$", text, flags=re.M)
        reason = quoted[0] if quoted else "not a USD layer"
        raise FormatError(path, f"could not open the USD stage ({reason[:120]})") from None
    if stage is None:
        raise FormatError(path, "could not open the USD stage")
    return stage


def _corrupt(path, e):
    # crate/text data is read lazily: corrupt values surface here
    return FormatError(path, f"corrupt USD data ({type(e).__name__})")


def read_usd(path, faces=None, fps=None, prim: str | None = None, local: bool = False) -> MeshSequence:
    """Read a USD stage's mesh as a sequence.

    Parameters
    ----------
    prim : str, optional
        Path of the Mesh prim (default: the first one in traversal order).
    local : bool
        Return points in the prim's own space instead of world space.

    Raises
    ------
    FormatError
        The stage cannot be opened, has no Mesh (or ``prim`` is not one), or
        the topology changes over time.
    """
    path = Path(path)
    stage = _open_stage(path)  # first: a missing usd-core is a UsageError naming the extra
    from pxr import Tf

    try:
        Vs, F, file_fps, name, groups, attrs = _read_mesh(stage, path, prim, local)
    except FormatError:
        raise
    except (Tf.ErrorException, TypeError, ValueError, UnicodeDecodeError) as e:
        raise _corrupt(path, e) from None
    return finish(Vs, F, path, fps=fps, file_fps=file_fps, name=name, groups=groups or None, **attrs)


class _Mesh:
    """A stage's Mesh prim: topology, time codes, and the points at one of them (world space unless local)."""

    def __init__(self, stage, path, prim, local):
        Gf, Sdf, Usd, UsdGeom, Vt = _pxr()
        if prim is not None:
            p = stage.GetPrimAtPath(prim) if Sdf.Path.IsValidPathString(prim) else None
            if not p or not p.IsA(UsdGeom.Mesh):
                raise FormatError(path, f"prim {prim!r}: expected a Mesh prim, got {p.GetTypeName() if p else 'nothing'}")
        else:
            p = next((q for q in stage.Traverse() if q.IsA(UsdGeom.Mesh)), None)
            if p is None:
                raise FormatError(path, "expected a UsdGeom.Mesh prim, found none")
        mesh = UsdGeom.Mesh(p)
        counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or [], np.int64)
        idx = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], np.int64)
        if counts.size == 0:
            raise FormatError(path, f"{p.GetPath()}: expected faceVertexCounts, got none")
        left = mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded
        if left:
            idx = reverse_polygons(counts, idx, f"{path}:{p.GetPath()}")
        self.F = fan_triangulate(counts, idx, f"{path}:{p.GetPath()}")
        self.corners = triangle_corners(counts, f"{path}:{p.GetPath()}", reverse=left)
        self.counts, self.prim, self.mesh, self.path, self.local, self.stage = counts, p, mesh, path, local, stage
        self.pts = mesh.GetPointsAttr()
        self.times = self.pts.GetTimeSamples()
        self.codes = list(self.times) if self.times else [Usd.TimeCode.Default()]
        self.xf = UsdGeom.Xformable(p)
        self._Usd = Usd

    def points(self, k: int) -> np.ndarray:
        tc = self.codes[k]
        code = self._Usd.TimeCode(tc) if self.times else tc
        P = self.pts.Get(code)
        if P is None:
            raise FormatError(self.path, f"{self.prim.GetPath()}: points have no value at time {tc}")
        P = np.asarray(P, np.float64)
        if not self.local:
            M = np.asarray(self.xf.ComputeLocalToWorldTransform(code), np.float64)
            if not np.allclose(M, np.eye(4)):
                P = P @ M[:3, :3] + M[3, :3]
        return P

    def check(self, k: int, P: np.ndarray, n: int) -> None:
        if P.ndim != 2 or P.shape != (n, 3):
            raise FormatError(self.path, f"{self.prim.GetPath()}: time {self.codes[k]}: {P.shape[0]} points, "
                              f"expected {n} as at the first time")

    def scene(self):
        """``(file fps, groups, name, attributes)``."""
        Gf, Sdf, Usd, UsdGeom, Vt = _pxr()
        stage, p, codes, times = self.stage, self.prim, self.codes, self.times
        file_fps = stage.GetTimeCodesPerSecond() if stage.HasAuthoredTimeCodeRange() or times else None
        if len(codes) >= 2:
            dt = float(np.mean(np.diff(np.asarray(codes, float))))
            # frames are the samples; fps in frames per second = timeCodesPerSecond / spacing
            file_fps = stage.GetTimeCodesPerSecond() / dt
        groups = {}
        for attr in p.GetAttributes():
            nm = attr.GetName()
            if nm.startswith(_GROUP_PREFIX):
                v = attr.Get()
                if v is not None and len(v):
                    groups[nm[len(_GROUP_PREFIX):]] = np.asarray(v, np.int64)
        name = p.GetCustomDataByKey("meshseq:name")
        up = p.GetCustomDataByKey("meshseq:up") or up_from_token(UsdGeom.GetStageUpAxis(stage))
        dt = float(np.mean(np.diff(np.asarray(codes, float)))) if len(codes) >= 2 else 1.0
        attrs = dict(up=up, meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)),
                     start_frame=float(codes[0]) / dt if times else 0.0)
        return file_fps, groups, name if isinstance(name, str) and name else p.GetName(), attrs


def _read_mesh(stage, path, prim, local):
    Gf, Sdf, Usd, UsdGeom, Vt = _pxr()
    m = _Mesh(stage, path, prim, local)
    frames = [m.points(k) for k in range(len(m.codes))]
    n = frames[0].shape[0]
    for k, P in enumerate(frames):
        m.check(k, P, n)
    file_fps, groups, name, attrs = m.scene()
    attrs.update(_read_corner_arrays(UsdGeom, m.mesh, m.codes if m.times else None, m.corners, m.F, m.counts, len(frames)))
    return np.stack(frames), m.F, file_fps, name, groups, attrs


class UsdFrames:
    """Frame source over a Mesh prim's time-sampled points: a frame range reads those time codes only."""

    def __init__(self, mesh: _Mesh, n: int):
        self.m = mesh
        self.n_frames, self.n_vertices = len(mesh.codes), int(n)
        self.dtype = np.dtype(np.float64)
        self.chunk_frames = 16

    def read(self, a: int, b: int) -> np.ndarray:
        from pxr import Tf

        out = np.empty((b - a, self.n_vertices, 3))
        try:
            for k in range(a, b):
                P = self.m.points(k)
                self.m.check(k, P, self.n_vertices)
                out[k - a] = P
        except (Tf.ErrorException, TypeError, ValueError, UnicodeDecodeError) as e:
            raise _corrupt(self.m.path, e) from None
        return out


def open_usd(path, faces=None, fps=None, prim: str | None = None, local: bool = False):
    """A stage's mesh as a :class:`~meshseq.streaming.LazySequence`: the topology, groups and UVs are read
    up front, the points of a frame range when asked for (per-frame normals are not carried)."""
    from pxr import Tf

    Gf, Sdf, Usd, UsdGeom, Vt = _pxr()
    path = Path(path)
    stage = _open_stage(path)
    try:
        m = _Mesh(stage, path, prim, local)
        n = m.points(0).shape[0]
        file_fps, groups, name, attrs = m.scene()
        uvs = _read_corner_arrays(UsdGeom, m.mesh, None, m.corners, m.F, m.counts, -1).get("uvs")
    except FormatError:
        raise
    except (Tf.ErrorException, TypeError, ValueError, UnicodeDecodeError) as e:
        raise _corrupt(path, e) from None
    return LazySequence(UsdFrames(m, n), m.F, fps=fps or file_fps or 30.0, name=name, groups=groups or None,
                        uvs=uvs, **attrs)


def _read_corner_arrays(UsdGeom, mesh, codes, corners, F, counts, n_frames) -> dict:
    """UVs (the ``st`` primvar, else the first texCoord2f one) and normals, one value per triangle corner."""
    from pxr import Usd

    out = {}
    pv_api = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    pvs = [pv for pv in pv_api.GetPrimvars() if str(pv.GetTypeName()).startswith(("texCoord2", "float2"))]
    pvs.sort(key=lambda pv: pv.GetPrimvarName() != "st")
    if pvs:
        uv = pvs[0].ComputeFlattened(Usd.TimeCode.Default()) or pvs[0].ComputeFlattened(Usd.TimeCode.EarliestTime())
        if uv is not None and len(uv):
            out["uvs"] = expand(np.asarray(uv), pvs[0].GetInterpolation(), corners, F, counts)
    n_attr = mesh.GetNormalsAttr()
    interp = mesh.GetNormalsInterpolation()
    npv = pv_api.GetPrimvar("normals")
    if npv and npv.HasAuthoredValue():
        n_attr, interp = npv, npv.GetInterpolation()
    if n_attr and n_attr.HasAuthoredValue():
        times = codes if codes is not None else [Usd.TimeCode.Default()]
        get = n_attr.ComputeFlattened if hasattr(n_attr, "ComputeFlattened") else n_attr.Get
        per = []
        for tc in times:
            N = get(Usd.TimeCode(tc) if codes is not None else tc)
            e = expand(np.asarray(N), interp, corners, F, counts) if N is not None and len(N) else None
            if e is None:
                per = []
                break
            per.append(e)
        if len(per) == n_frames:
            out["normals"] = np.stack(per)
    return {k: v for k, v in out.items() if v is not None}


def _prim_name(name: str | None) -> str:
    s = re.sub(r"[^A-Za-z0-9_]", "_", name or "mesh")
    if not s or s[0].isdigit():
        s = "m_" + s
    return s


def _define(stage, like, n_frames: int):
    """The Mesh of ``like`` on ``stage`` with everything but its per-frame values: stage metadata (up axis,
    units, fps, time codes), topology, UVs, groups, name."""
    Gf, Sdf, Usd, UsdGeom, Vt = _pxr("writing")
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if like.up == "+Z" else UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, like.meters_per_unit)
    t0 = like.start_frame
    stage.SetTimeCodesPerSecond(like.fps)
    stage.SetFramesPerSecond(like.fps)
    stage.SetStartTimeCode(t0)
    stage.SetEndTimeCode(t0 + n_frames - 1)
    mesh = UsdGeom.Mesh.Define(stage, "/" + _prim_name(like.name))
    stage.SetDefaultPrim(mesh.GetPrim())
    if like.name:
        mesh.GetPrim().SetCustomDataByKey("meshseq:name", like.name)  # the prim name is sanitized
    if like.up not in ("+Y", "+Z"):
        mesh.GetPrim().SetCustomDataByKey("meshseq:up", like.up)  # upAxis holds Y or Z only
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(like.n_faces, 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(like.faces.astype(np.int32).ravel()))
    if like.uvs is not None:
        st = UsdGeom.PrimvarsAPI(mesh.GetPrim()).CreatePrimvar(
            "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
        st.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(like.uvs.reshape(-1, 2), np.float32)))
    for g, ids in (like.groups or {}).items():
        a = mesh.GetPrim().CreateAttribute(_GROUP_PREFIX + _prim_name(g), Sdf.ValueTypeNames.IntArray, custom=True)
        a.Set(Vt.IntArray.FromNumpy(np.asarray(ids, np.int32)))
    return mesh


def _set_points(mesh, Vs: np.ndarray, t0: float) -> None:
    """``points`` and ``extent`` of ``mesh`` at time codes ``t0, t0 + 1, ...`` (float32 frames ``Vs``)."""
    Gf, Sdf, Usd, UsdGeom, Vt = _pxr("writing")
    pts, ext = mesh.CreatePointsAttr(), mesh.CreateExtentAttr()
    for k in range(Vs.shape[0]):
        pts.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(Vs[k])), Usd.TimeCode(t0 + k))
        box = np.stack([Vs[k].min(0), Vs[k].max(0)])
        ext.Set(Vt.Vec3fArray.FromNumpy(box), Usd.TimeCode(t0 + k))


def _new_stage(tmp: Path, path: Path):
    Gf, Sdf, Usd, UsdGeom, Vt = _pxr("writing")
    tmp.unlink(missing_ok=True)  # CreateNew refuses an existing file
    stage = Usd.Stage.CreateNew(str(tmp))
    if stage is None:
        raise UsageError(f"{path}: usd-core could not create the stage")
    return stage


def save_usd(
    seq: MeshSequence,
    path,
    overwrite: bool = True,
    inputs=(),
    *,
    overwrite_hint: str = OVERWRITE_HINT,
):
    """Save as USD (format by extension: ``.usda`` text, ``.usdc``/``.usd`` crate binary)."""
    Gf, Sdf, Usd, UsdGeom, Vt = _pxr("writing")
    path = Path(path)
    check_output(path, overwrite, inputs, overwrite_hint)
    Vs = float32_frames(seq, path)
    with atomic_path(path) as tmp:
        stage = _new_stage(tmp, path)
        mesh = _define(stage, seq, seq.n_frames)
        t0 = seq.start_frame
        _set_points(mesh, Vs, t0)
        if seq.normals is not None:
            nrm = mesh.CreateNormalsAttr()
            mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
            for k in range(seq.n_frames):
                nrm.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(seq.normals[k].reshape(-1, 3), np.float32)),
                        Usd.TimeCode(t0 + k))
        stage.GetRootLayer().Save()
        del stage
    return [path]


def clips_folder(path) -> Path:
    """Where :class:`UsdWriter` puts the value clips of ``path``: ``<name>.clips`` beside it."""
    path = Path(path)
    return path.with_name(path.name + ".clips")


class UsdWriter(AppendingWriter):
    """Append frames to a new USD file as *value clips* (USD's own way to split a long cache): each chunk of
    frames is a crate layer ``<name>.clips/<stem>.<k>.usdc`` written and released as it comes (a USD layer
    holds its time samples in memory until it is saved, so one layer of every frame would hold the
    sequence); the file itself holds the topology, UVs, groups, stage metadata and the clip list
    (``clipAssetPaths``, ``clipActive``, ``clipTimes``, a manifest of ``points`` and ``extent``).  Any
    USD reader composes them: :func:`read_usd` / :func:`open_usd` read the same frames as from
    :func:`save_usd`.  The file and its folder appear together on :meth:`close` (atomically); per-frame
    normals are not written (a lazy sequence carries none)."""

    def __init__(self, path, like, n_frames: int, overwrite: bool = True, inputs=(), *,
                 overwrite_hint: str = OVERWRITE_HINT):
        _pxr("writing")
        self.path = Path(path)
        check_output(self.path, overwrite, inputs, overwrite_hint)
        self.folder = clips_folder(self.path)
        check_output(self.folder, overwrite, inputs, overwrite_hint)
        self.n_frames, self.n_vertices, self.where = int(n_frames), int(like.n_vertices), str(self.path)
        if self.n_frames < 1:
            raise UsageError(f"{self.path}: expected at least one frame to write, got {self.n_frames}")
        self.like, self.t0, self.prim = like, float(like.start_frame), "/" + _prim_name(like.name)
        self._dir_ctx = atomic_dir(self.folder)
        self._dir = Path(self._dir_ctx.__enter__())
        self._clips: list[tuple[str, float]] = []  # (asset path relative to the file, first time code)
        self.files = [self.path, self.folder]

    def append(self, V) -> None:
        Gf, Sdf, Usd, UsdGeom, Vt = _pxr("writing")
        V = np.asarray(self._frames(V), np.float32)
        if V.shape[0] == 0:
            return
        name = f"{self.path.stem}.{len(self._clips):05d}.usdc"
        layer = _new_stage(self._dir / name, self.path)
        t = self.t0 + self._given - V.shape[0]
        _set_points(UsdGeom.Mesh.Define(layer, self.prim), V, t)
        layer.GetRootLayer().Save()
        del layer
        self._clips.append((f"./{self.folder.name}/{name}", t))

    def _manifest(self) -> str:
        Gf, Sdf, Usd, UsdGeom, Vt = _pxr("writing")
        name = f"{self.path.stem}.manifest.usda"
        layer = Sdf.Layer.CreateNew(str(self._dir / name))
        spec = Sdf.CreatePrimInLayer(layer, self.prim)
        spec.specifier = Sdf.SpecifierOver
        Sdf.AttributeSpec(spec, "points", Sdf.ValueTypeNames.Point3fArray)
        Sdf.AttributeSpec(spec, "extent", Sdf.ValueTypeNames.Float3Array)
        layer.Save()
        return f"./{self.folder.name}/{name}"

    def close(self) -> list:
        self._check_count()
        Gf, Sdf, Usd, UsdGeom, Vt = _pxr("writing")
        try:
            manifest = self._manifest()
            with atomic_path(self.path) as tmp:
                stage = _new_stage(tmp, self.path)
                _define(stage, self.like, self.n_frames)
                stage.GetRootLayer().Save()
                del stage
                # the clip list on the layer itself (Sdf, no stage): a stage would try to open the clips, which
                # are not at their final path until the folder is renamed
                layer = Sdf.Layer.FindOrOpen(str(tmp))
                end = self.t0 + self.n_frames - 1
                layer.GetPrimAtPath(self.prim).SetInfo("clips", {"default": {
                    "assetPaths": Sdf.AssetPathArray([Sdf.AssetPath(p) for p, _ in self._clips]),
                    "primPath": self.prim,
                    "active": Vt.Vec2dArray([(t, float(i)) for i, (_, t) in enumerate(self._clips)]),
                    "times": Vt.Vec2dArray([(self.t0, self.t0), (end, end)] if end > self.t0 else [(self.t0, self.t0)]),
                    "manifestAssetPath": Sdf.AssetPath(manifest)}})
                layer.Save()
                del layer
                self._dir_ctx.__exit__(None, None, None)  # the clips first: the file names them
        except BaseException:
            self.abort()
            raise
        return self.files

    def abort(self) -> None:
        try:
            self._dir_ctx.__exit__(RuntimeError, RuntimeError("aborted"), None)
        except (RuntimeError, ValueError):
            pass
