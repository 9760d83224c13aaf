"""glTF 2.0 (``.gltf`` with an embedded base64 buffer, ``.glb`` binary) through pygltflib.

Written: one node with one mesh whose base ``POSITION`` is frame 0, one morph
target per frame (its ``POSITION`` is the displacement of frame ``k`` from
frame 0; target 0 is zero), ``mesh.weights`` all zero (the rest pose shows
frame 0), ``mesh.extras.targetNames`` (``frame_0000`` ...), and one animation
whose ``STEP`` sampler sets the weights to the unit vector ``e_k`` at time
``k / fps``.  Accessors carry min/max where the specification asks
(POSITION, animation input), every byte offset is 4-aligned and bufferViews of
vertex data and indices carry their ``target``.  Groups go to
``mesh.extras.meshseq_groups``.

Read (plain JSON, no pygltflib needed): the first mesh's first (triangle) primitive, frames rebuilt as
``base + sum_j w_kj * target_j`` at each key time of the weights animation
(``fps = 1 / key spacing``); without such an animation, one frame with the
default weights.  Node transforms are not applied.  Positions are float32,
so frames come back to float32 precision (frame ``k`` is the float32 base
plus a float32 displacement).
"""

from __future__ import annotations

import base64
import binascii
import json
import struct
import warnings
from pathlib import Path

import numpy as np

from ..core._fileutil import atomic_path, check_output
from ..core.errors import FormatError, UsageError
from ..core.sequence import MeshSequence, MeshWarning
from ._common import OVERWRITE_HINT, finish, float32_frames, require
from ._corners import per_vertex, y_up

__all__ = ["read_gltf", "save_gltf"]

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
_COMPONENT = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _lib():
    return require("pygltflib", ".gltf/.glb", "gltf", "pygltflib", "writing")


# -- reading -----------------------------------------------------------------
#
# Reading works on the plain JSON document (no pygltflib), so that any
# malformed structure becomes a FormatError naming what was wrong.

_GLB_MAGIC = b"glTF"
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942


class _Bad(Exception):
    """Internal: a structural problem, turned into FormatError with the path."""


def _split_glb(data: bytes, path):
    if len(data) < 20:
        raise FormatError(path, f"GLB header needs 20 bytes, file has {len(data)}")
    magic, version, length = struct.unpack_from("<4sII", data)
    if version != 2:
        raise FormatError(path, f"expected GLB version 2, got {version}")
    if length > len(data):
        raise FormatError(path, f"GLB header says {length} bytes, file has {len(data)} (truncated)")
    jlen, jtype = struct.unpack_from("<II", data, 12)
    if jtype != _CHUNK_JSON or 20 + jlen > length:
        raise FormatError(path, "expected a JSON chunk first in the GLB")
    doc = data[20 : 20 + jlen]
    blob = None
    off = 20 + jlen
    off += -off % 4
    if off + 8 <= length:
        blen, btype = struct.unpack_from("<II", data, off)
        if btype == _CHUNK_BIN:
            if off + 8 + blen > length:
                raise FormatError(path, f"GLB binary chunk says {blen} bytes, only {length - off - 8} left (truncated)")
            blob = data[off + 8 : off + 8 + blen]
    return doc, blob


def _obj(x, what) -> dict:
    if not isinstance(x, dict):
        raise _Bad(f"{what}: expected an object")
    return x


def _int(d: dict, key: str, what: str, default=None, minimum: int = 0):
    v = d.get(key, default)
    if v is None and default is None and key not in d:
        return None
    if not isinstance(v, int) or isinstance(v, bool) or v < minimum:
        raise _Bad(f"{what}.{key}: expected an integer >= {minimum}, got {v!r}"[:120])
    return v


def _item(lst, i, what):
    if not isinstance(lst, list) or not isinstance(i, int) or isinstance(i, bool) or not 0 <= i < len(lst):
        raise _Bad(f"{what} {i!r} does not exist")
    return _obj(lst[i], f"{what} {i}")


def _buffers(doc: dict, blob, path: Path) -> list[bytes]:
    out = []
    bufs = doc.get("buffers", [])
    if not isinstance(bufs, list):
        raise _Bad("buffers: expected a list")
    for i, b in enumerate(bufs):
        b = _obj(b, f"buffer {i}")
        uri = b.get("uri")
        if uri is None:
            if blob is None:
                raise _Bad(f"buffer {i}: no uri and no GLB binary chunk")
            data = bytes(blob)
        elif not isinstance(uri, str):
            raise _Bad(f"buffer {i}: uri must be a string")
        elif uri.startswith("data:"):
            if "," not in uri:
                raise _Bad(f"buffer {i}: expected a base64 data URI")
            try:
                data = base64.b64decode(uri.split(",", 1)[1], validate=True)
            except (ValueError, binascii.Error):
                raise _Bad(f"buffer {i}: bad base64 in the data URI") from None
        else:
            f = path.parent / uri
            if not f.is_file():
                raise _Bad(f"buffer {i}: external file {uri!r} not found")
            data = f.read_bytes()
        n = _int(b, "byteLength", f"buffer {i}", default=len(data))
        if len(data) < n:
            raise _Bad(f"buffer {i}: byteLength {n} but {len(data)} bytes came")
        out.append(data)
    return out


def _view_bytes(doc, bufs, vi, what):
    bv = _item(doc.get("bufferViews"), vi, "bufferView")
    bi = _int(bv, "buffer", what, default=0)
    if bi >= len(bufs):
        raise _Bad(f"{what}: buffer {bi} does not exist")
    off = _int(bv, "byteOffset", what, default=0)
    ln = _int(bv, "byteLength", what, default=-1, minimum=1)
    if off + ln > len(bufs[bi]):
        raise _Bad(f"{what}: bufferView {vi} ends at byte {off + ln}, its buffer has {len(bufs[bi])}")
    stride = bv.get("byteStride")
    if stride is not None and (not isinstance(stride, int) or isinstance(stride, bool) or stride < 1):
        raise _Bad(f"{what}: bad byteStride {stride!r}")
    return bufs[bi][off : off + ln], stride


def _accessor(doc, bufs, i) -> np.ndarray:
    what = f"accessor {i}"
    acc = _item(doc.get("accessors"), i, "accessor")
    ctype = acc.get("componentType")
    typ = acc.get("type")
    if ctype not in _COMPONENT or typ not in _NCOMP:
        raise _Bad(f"{what}: unsupported componentType {ctype!r} / type {typ!r}"[:120])
    count = _int(acc, "count", what, default=-1, minimum=1)
    dt = np.dtype(_COMPONENT[ctype])
    nc = _NCOMP[typ]
    if "bufferView" not in acc:
        arr = np.zeros((count, nc), dt)
    else:
        data, stride = _view_bytes(doc, bufs, acc["bufferView"], what)
        start = _int(acc, "byteOffset", what, default=0)
        stride = stride or dt.itemsize * nc
        end = start + stride * (count - 1) + dt.itemsize * nc
        if end > len(data):
            raise _Bad(f"{what}: needs bytes up to {end}, its bufferView has {len(data)}")
        arr = np.ndarray((count, nc), dt, buffer=data, offset=start, strides=(stride, dt.itemsize)).copy()
    sp = acc.get("sparse")
    if sp is not None:
        sp = _obj(sp, f"{what}.sparse")
        n = _int(sp, "count", f"{what}.sparse", default=-1, minimum=1)
        ind = _obj(sp.get("indices"), f"{what}.sparse.indices")
        val = _obj(sp.get("values"), f"{what}.sparse.values")
        if ind.get("componentType") not in (5121, 5123, 5125):
            raise _Bad(f"{what}.sparse.indices: bad componentType")
        idt = np.dtype(_COMPONENT[ind["componentType"]])
        idata, _ = _view_bytes(doc, bufs, ind.get("bufferView"), what)
        vdata, _ = _view_bytes(doc, bufs, val.get("bufferView"), what)
        io_, vo = _int(ind, "byteOffset", what, default=0), _int(val, "byteOffset", what, default=0)
        if io_ + n * idt.itemsize > len(idata) or vo + n * nc * dt.itemsize > len(vdata):
            raise _Bad(f"{what}.sparse: data past the end of its bufferView")
        ii = np.frombuffer(idata, idt, count=n, offset=io_).astype(np.int64)
        vv = np.frombuffer(vdata, dt, count=n * nc, offset=vo).reshape(n, nc)
        if ii.max() >= count:
            raise _Bad(f"{what}.sparse: index out of range")
        arr[ii] = vv
    return arr


def _interpret(doc: dict, bufs):
    meshes = doc.get("meshes")
    if not isinstance(meshes, list) or not meshes:
        raise _Bad("expected at least one mesh, got none")
    mesh = _obj(meshes[0], "mesh 0")
    prims = mesh.get("primitives")
    if not isinstance(prims, list) or not prims:
        raise _Bad("mesh 0: expected a primitive, got none")
    prim = _obj(prims[0], "mesh 0 primitive 0")
    if prim.get("mode", 4) != 4:
        raise _Bad(f"mesh 0 primitive 0: expected triangles (mode 4), got mode {prim.get('mode')!r}")
    attrs = _obj(prim.get("attributes"), "mesh 0 primitive 0 attributes")
    if "POSITION" not in attrs:
        raise _Bad("mesh 0 primitive 0: expected a POSITION attribute")
    base = _accessor(doc, bufs, attrs["POSITION"]).astype(np.float64)
    if base.shape[1] != 3:
        raise _Bad("POSITION: expected VEC3")
    n = base.shape[0]
    if "indices" in prim:
        F = _accessor(doc, bufs, prim["indices"]).astype(np.int64).reshape(-1)
    else:
        F = np.arange(n, dtype=np.int64)
    if F.size % 3:
        raise _Bad(f"indices: {F.size} is not a multiple of 3")
    targets = prim.get("targets", [])
    if not isinstance(targets, list):
        raise _Bad("targets: expected a list")
    D = np.zeros((len(targets), n, 3))
    base_n = _accessor(doc, bufs, attrs["NORMAL"]).astype(np.float64) if "NORMAL" in attrs else None
    if base_n is not None and base_n.shape != base.shape:
        raise _Bad(f"NORMAL: {base_n.shape[0]} normals, expected {n} VEC3")
    Dn = np.zeros((len(targets), n, 3)) if base_n is not None else None
    for j, t in enumerate(targets):
        t = _obj(t, f"morph target {j}")
        for key, into in (("POSITION", D), ("NORMAL", Dn)):
            if key in t and into is not None:
                d = _accessor(doc, bufs, t[key]).astype(np.float64)
                if d.shape != base.shape:
                    raise _Bad(f"morph target {j}: {d.shape[0]} {key} values, expected {n}")
                into[j] = d
    extra = {}
    if "TEXCOORD_0" in attrs:
        uv = _accessor(doc, bufs, attrs["TEXCOORD_0"]).astype(np.float64)
        if uv.shape != (n, 2):
            raise _Bad(f"TEXCOORD_0: expected {n} VEC2 values, got shape {uv.shape}")
        extra["uv"] = uv * [1.0, -1.0] + [0.0, 1.0]  # glTF's v runs down from the top
    nodes = doc.get("nodes", [])
    showing = [k for k, nd in enumerate(nodes if isinstance(nodes, list) else []) if isinstance(nd, dict) and nd.get("mesh") == 0]
    times = W = None
    anims = doc.get("animations", [])
    for ai, anim in enumerate(anims if isinstance(anims, list) else []):
        anim = _obj(anim, f"animation {ai}")
        for ch in anim.get("channels", []) or []:
            ch = _obj(ch, f"animation {ai} channel")
            tgt = _obj(ch.get("target", {}), f"animation {ai} channel target")
            if tgt.get("path") != "weights" or (showing and tgt.get("node") not in showing):
                continue
            smp = _item(anim.get("samplers"), ch.get("sampler"), f"animation {ai} sampler")
            times = _accessor(doc, bufs, smp.get("input")).astype(np.float64).ravel()
            W = _accessor(doc, bufs, smp.get("output")).astype(np.float64).ravel()
            per = 3 if smp.get("interpolation") == "CUBICSPLINE" else 1
            if len(D) == 0 or W.size != times.size * len(D) * per:
                raise _Bad(f"weights animation: {W.size} values for {times.size} keys x {len(D)} targets")
            W = W.reshape(times.size, per, len(D))[:, per // 2]
            break
        if times is not None:
            break
    file_fps = None
    if times is None:
        w = mesh.get("weights", [0.0] * len(D))
        try:
            w = np.asarray(w, np.float64).ravel()
        except (TypeError, ValueError):
            raise _Bad("mesh.weights: expected numbers") from None
        if w.size != len(D):
            raise _Bad(f"mesh.weights: {w.size} values for {len(D)} targets")
        Vs = (base + np.tensordot(w, D, axes=1))[None]
        if base_n is not None:
            extra["normals"] = (base_n + np.tensordot(w, Dn, axes=1))[None]
    else:
        Vs = base[None] + np.tensordot(W, D, axes=1)
        if base_n is not None:
            extra["normals"] = base_n[None] + np.tensordot(W, Dn, axes=1)
        extra["start"] = float(times[0])
        if times.size >= 2:
            dt = np.diff(times)
            if np.all(np.isfinite(dt)) and np.all(dt > 0):
                file_fps = float(f"{1.0 / float(dt.mean()):.6g}")
    groups = None
    extras = mesh.get("extras")
    if isinstance(extras, dict) and isinstance(extras.get("meshseq_groups"), dict):
        groups = {}
        for k, v in extras["meshseq_groups"].items():
            if not isinstance(v, list) or not all(isinstance(x, int) and not isinstance(x, bool) for x in v):
                raise _Bad(f"mesh.extras.meshseq_groups.{k}: expected a list of vertex ids")
            groups[str(k)] = np.asarray(v, np.int64)
    name = mesh.get("name") if isinstance(mesh.get("name"), str) else None
    return Vs, F.reshape(-1, 3), file_fps, name, groups, extra


def read_gltf(path, faces=None, fps=None) -> MeshSequence:
    """Read a glTF/GLB mesh (a morph-target weights animation becomes frames).

    Raises
    ------
    FormatError
        Not glTF JSON / GLB, no mesh, a non-triangle primitive, accessors that
        point outside their buffers, targets of another vertex count.
    """
    path = Path(path)
    data = path.read_bytes()
    blob = None
    if data[:4] == _GLB_MAGIC:
        data, blob = _split_glb(data, path)
    try:
        doc = json.loads(data)
    except (ValueError, UnicodeDecodeError) as e:
        raise FormatError(path, f"could not parse glTF JSON ({str(e)[:80]})") from None
    try:
        doc = _obj(doc, "document")
        bufs = _buffers(doc, blob, path)
        Vs, F, file_fps, name, groups, extra = _interpret(doc, bufs)
    except _Bad as e:
        raise FormatError(path, str(e)) from None
    attrs = {"up": "+Y"}  # glTF is Y up
    if F.size and F.max() < Vs.shape[1]:
        if "uv" in extra:
            attrs["uvs"] = extra["uv"][F]
        if "normals" in extra:
            attrs["normals"] = extra["normals"][:, F]
    if "start" in extra:
        attrs["start_frame"] = float(np.round(extra["start"] * (fps or file_fps or 30.0), 4))
    return finish(Vs, F, path, fps=fps, file_fps=file_fps, name=name or path.stem, groups=groups, **attrs)


# -- writing -----------------------------------------------------------------


def _pad4(b: bytes) -> bytes:
    return b + b"\0" * (-len(b) % 4)


def save_gltf(
    seq: MeshSequence,
    path,
    overwrite: bool = True,
    inputs=(),
    binary: bool | None = None,
    *,
    overwrite_hint: str = OVERWRITE_HINT,
):
    """Save as glTF 2.0: ``.glb`` binary, ``.gltf`` JSON with an embedded base64 buffer.

    Parameters
    ----------
    binary : bool, optional
        Force GLB (True) or JSON (False); default from the extension.
    """
    lib = _lib()
    path = Path(path)
    check_output(path, overwrite, inputs, overwrite_hint)
    if binary is None:
        binary = path.suffix.lower() == ".glb"
    Vs, normals = y_up(seq, float32_frames(seq, path))  # glTF is Y up
    T, n = Vs.shape[:2]
    base = Vs[0]
    uv_v = per_vertex(seq.uvs, seq.faces, n) if seq.uvs is not None else None
    if seq.uvs is not None and uv_v is None:
        warnings.warn(f"{path}: UVs not written: glTF holds one UV per vertex and these have seams", MeshWarning, stacklevel=3)
    nrm_v = None
    if normals is not None:
        per = [per_vertex(normals[k], seq.faces, n) for k in range(T)]
        unit = all(p is not None and np.allclose(np.linalg.norm(p, axis=1), 1.0, atol=1e-3) for p in per)
        nrm_v = np.stack(per).astype(np.float32) if unit else None
        if nrm_v is None:
            warnings.warn(f"{path}: normals not written: glTF needs one unit normal per vertex", MeshWarning, stacklevel=3)
    disp = (Vs.astype(np.float64) - base.astype(np.float64)).astype(np.float32)
    blob = bytearray()
    views = []
    accessors = []

    def view(data: bytes, target=None) -> int:
        off = len(blob)
        blob.extend(_pad4(data))
        views.append(lib.BufferView(buffer=0, byteOffset=off, byteLength=len(data), target=target))
        return len(views) - 1

    def accessor(v, ctype, count, typ, mn=None, mx=None, offset=0) -> int:
        accessors.append(
            lib.Accessor(bufferView=v, byteOffset=offset, componentType=ctype, count=count, type=typ, min=mn, max=mx)
        )
        return len(accessors) - 1

    idx_view = view(seq.faces.astype("<u4").tobytes(), ELEMENT_ARRAY_BUFFER)
    idx_acc = accessor(idx_view, 5125, seq.n_faces * 3, "SCALAR")
    pos_view = view(base.astype("<f4").tobytes(), ARRAY_BUFFER)
    pos_acc = accessor(pos_view, 5126, n, "VEC3", base.min(0).tolist(), base.max(0).tolist())
    base_attrs = {"POSITION": pos_acc}
    if uv_v is not None:
        uv_gl = (uv_v * [1.0, -1.0] + [0.0, 1.0]).astype("<f4")  # glTF's v runs down from the top
        base_attrs["TEXCOORD_0"] = accessor(view(uv_gl.tobytes(), ARRAY_BUFFER), 5126, n, "VEC2")
    if nrm_v is not None:
        base_attrs["NORMAL"] = accessor(view(nrm_v[0].astype("<f4").tobytes(), ARRAY_BUFFER), 5126, n, "VEC3")
    targets = []
    weights = []
    anims = []
    extras = {}
    if T > 1:
        for k in range(T):
            # one bufferView per target: vertex views shared by accessors would need a byteStride
            tview = view(disp[k].astype("<f4").tobytes(), ARRAY_BUFFER)
            a = accessor(tview, 5126, n, "VEC3", disp[k].min(0).tolist(), disp[k].max(0).tolist())
            t_attrs = {"POSITION": a}
            if nrm_v is not None:
                dn = (nrm_v[k].astype(np.float64) - nrm_v[0]).astype("<f4")
                t_attrs["NORMAL"] = accessor(view(dn.tobytes(), ARRAY_BUFFER), 5126, n, "VEC3")
            targets.append(lib.Attributes(**t_attrs))
        weights = [0.0] * T
        extras["targetNames"] = [f"frame_{k:04d}" for k in range(T)]
        times = ((max(seq.start_frame, 0.0) + np.arange(T)) / seq.fps).astype(np.float32)
        if np.any(np.diff(times) <= 0):
            raise UsageError(f"{path}: fps {seq.fps:g} too high for float32 key times over {T} frames")
        in_view = view(times.astype("<f4").tobytes())
        in_acc = accessor(in_view, 5126, T, "SCALAR", [float(times[0])], [float(times[-1])])
        out_view = view(np.eye(T, dtype="<f4").tobytes())
        out_acc = accessor(out_view, 5126, T * T, "SCALAR")
        anims.append(
            lib.Animation(
                name="frames",
                samplers=[lib.AnimationSampler(input=in_acc, output=out_acc, interpolation="STEP")],
                channels=[lib.AnimationChannel(sampler=0, target=lib.AnimationChannelTarget(node=0, path="weights"))],
            )
        )
    if seq.groups:
        extras["meshseq_groups"] = {g: np.asarray(v).tolist() for g, v in seq.groups.items()}
    prim = lib.Primitive(attributes=lib.Attributes(**base_attrs), indices=idx_acc, mode=4, targets=targets or None)
    mesh = lib.Mesh(name=seq.name or "mesh", primitives=[prim], weights=weights or None, extras=extras or None)
    data = bytes(blob)
    buf = lib.Buffer(byteLength=len(data))
    if not binary:
        buf.uri = "data:application/octet-stream;base64," + base64.b64encode(data).decode("ascii")
    g = lib.GLTF2(
        asset=lib.Asset(version="2.0", generator="meshseq"),
        scene=0,
        scenes=[lib.Scene(nodes=[0])],
        nodes=[lib.Node(mesh=0, name=seq.name or "mesh")],
        meshes=[mesh],
        accessors=accessors,
        bufferViews=views,
        buffers=[buf],
        animations=anims,
    )
    with atomic_path(path) as tmp:
        if binary:
            g.set_binary_blob(data)
            g.save_binary(str(tmp))
        else:
            g.save_json(str(tmp))
    return [path]
