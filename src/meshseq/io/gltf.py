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

Read: the first mesh's first (triangle) primitive, frames rebuilt as
``base + sum_j w_kj * target_j`` at each key time of the weights animation
(``fps = 1 / key spacing``); without such an animation, one frame with the
default weights.  Node transforms are not applied.  Positions are float32,
so frames come back to float32 precision (frame ``k`` is the float32 base
plus a float32 displacement).
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

from .._fileutil import atomic_path
from ..errors import FormatError, UsageError
from ..sequence import MeshSequence
from ._common import check_target, finish, float32_frames, require

__all__ = ["read_gltf", "save_gltf"]

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
_COMPONENT = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _lib():
    return require("pygltflib", ".gltf/.glb", "gltf", "pygltflib")


# -- reading -----------------------------------------------------------------


def _buffers(g, path: Path) -> list[bytes]:
    out = []
    for i, b in enumerate(g.buffers or []):
        uri = b.uri
        if uri is None:
            blob = g.binary_blob()
            if blob is None:
                raise FormatError(path, f"buffer {i}: no uri and no GLB binary chunk")
            data = bytes(blob)
        elif uri.startswith("data:"):
            try:
                data = base64.b64decode(uri.split(",", 1)[1], validate=False)
            except (IndexError, ValueError):
                raise FormatError(path, f"buffer {i}: expected a base64 data URI") from None
        else:
            f = path.parent / uri
            if not f.is_file():
                raise FormatError(path, f"buffer {i}: external file {uri!r} not found")
            data = f.read_bytes()
        if b.byteLength is not None and len(data) < b.byteLength:
            raise FormatError(path, f"buffer {i}: byteLength {b.byteLength} but {len(data)} bytes came")
        out.append(data)
    return out


def _accessor(g, bufs, i, path) -> np.ndarray:
    try:
        acc = g.accessors[i]
    except (IndexError, TypeError):
        raise FormatError(path, f"accessor {i} does not exist") from None
    if acc.componentType not in _COMPONENT or acc.type not in _NCOMP or acc.count is None or acc.count < 0:
        raise FormatError(path, f"accessor {i}: unsupported componentType {acc.componentType} / type {acc.type}")
    dt = np.dtype(_COMPONENT[acc.componentType])
    nc = _NCOMP[acc.type]
    if acc.bufferView is None:
        arr = np.zeros((acc.count, nc), dt)
    else:
        try:
            bv = g.bufferViews[acc.bufferView]
            data = bufs[bv.buffer]
        except (IndexError, TypeError):
            raise FormatError(path, f"accessor {i}: bufferView {acc.bufferView} or its buffer does not exist") from None
        start = (bv.byteOffset or 0) + (acc.byteOffset or 0)
        stride = bv.byteStride or dt.itemsize * nc
        end = start + (stride * (acc.count - 1) + dt.itemsize * nc if acc.count else 0)
        if end > min(len(data), (bv.byteOffset or 0) + bv.byteLength):
            raise FormatError(path, f"accessor {i}: needs bytes up to {end}, its bufferView/buffer is shorter")
        arr = np.ndarray((acc.count, nc), dt, buffer=data, offset=start, strides=(stride, dt.itemsize)).copy()
    if acc.sparse is not None:
        sp = acc.sparse
        ii = _raw(g, bufs, sp.indices.bufferView, sp.indices.byteOffset, _COMPONENT.get(sp.indices.componentType), sp.count, 1, path)
        vv = _raw(g, bufs, sp.values.bufferView, sp.values.byteOffset, _COMPONENT[acc.componentType], sp.count, nc, path)
        ii = ii.ravel().astype(np.int64)
        if ii.size and (ii.min() < 0 or ii.max() >= acc.count):
            raise FormatError(path, f"accessor {i}: sparse index out of range")
        arr = arr.copy()
        arr[ii] = vv
    return arr


def _raw(g, bufs, view, offset, dtype, count, nc, path):
    if dtype is None:
        raise FormatError(path, "sparse accessor: bad index componentType")
    dt = np.dtype(dtype)
    try:
        bv = g.bufferViews[view]
        data = bufs[bv.buffer]
    except (IndexError, TypeError):
        raise FormatError(path, "sparse accessor: bufferView does not exist") from None
    start = (bv.byteOffset or 0) + (offset or 0)
    if start + dt.itemsize * nc * count > len(data):
        raise FormatError(path, "sparse accessor: data past the end of its buffer")
    return np.frombuffer(data, dt, count=count * nc, offset=start).reshape(count, nc)


def read_gltf(path, faces=None, fps=None) -> MeshSequence:
    """Read a glTF/GLB mesh (morph-target animation becomes frames).

    Raises
    ------
    FormatError
        Unreadable file, no mesh, a non-triangle primitive, accessors that
        point outside their buffers, targets of another vertex count.
    """
    lib = _lib()
    path = Path(path)
    try:
        g = lib.GLTF2().load(str(path))
    except (ValueError, KeyError, TypeError, AttributeError, OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise FormatError(path, f"could not parse glTF ({type(e).__name__}: {str(e)[:80]})") from None
    if g is None or not g.meshes:
        raise FormatError(path, "expected at least one mesh, got none")
    bufs = _buffers(g, path)
    mesh_index = 0
    mesh = g.meshes[mesh_index]
    if not mesh.primitives:
        raise FormatError(path, "mesh 0: expected a primitive, got none")
    prim = mesh.primitives[0]
    if prim.mode not in (None, 4):
        raise FormatError(path, f"mesh 0 primitive 0: expected triangles (mode 4), got mode {prim.mode}")
    if prim.attributes.POSITION is None:
        raise FormatError(path, "mesh 0 primitive 0: expected a POSITION attribute")
    base = _accessor(g, bufs, prim.attributes.POSITION, path).astype(np.float64)
    if base.shape[1] != 3:
        raise FormatError(path, "POSITION: expected VEC3")
    n = base.shape[0]
    if prim.indices is not None:
        F = _accessor(g, bufs, prim.indices, path).astype(np.int64).reshape(-1)
    else:
        F = np.arange(n, dtype=np.int64)
    if F.size % 3:
        raise FormatError(path, f"indices: {F.size} is not a multiple of 3")
    F = F.reshape(-1, 3)
    targets = []
    for j, t in enumerate(prim.targets or []):
        pos = t.get("POSITION") if isinstance(t, dict) else getattr(t, "POSITION", None)
        if pos is None:
            targets.append(np.zeros_like(base))
            continue
        D = _accessor(g, bufs, pos, path).astype(np.float64)
        if D.shape != base.shape:
            raise FormatError(path, f"morph target {j}: {D.shape[0]} positions, expected {n}")
        targets.append(D)
    D = np.stack(targets) if targets else np.zeros((0, n, 3))
    # the weights animation of a node showing this mesh
    nodes = [k for k, nd in enumerate(g.nodes or []) if nd.mesh == mesh_index]
    times = W = None
    for anim in g.animations or []:
        for ch in anim.channels or []:
            if ch.target is not None and ch.target.path == "weights" and (ch.target.node in nodes or not nodes):
                try:
                    smp = anim.samplers[ch.sampler]
                except (IndexError, TypeError):
                    raise FormatError(path, f"animation channel: sampler {ch.sampler} does not exist") from None
                times = _accessor(g, bufs, smp.input, path).astype(np.float64).ravel()
                W = _accessor(g, bufs, smp.output, path).astype(np.float64).ravel()
                per = 3 if smp.interpolation == "CUBICSPLINE" else 1
                if len(D) == 0 or W.size != times.size * len(D) * per:
                    raise FormatError(
                        path, f"weights animation: {W.size} values for {times.size} keys x {len(D)} targets"
                    )
                W = W.reshape(times.size, per, len(D))[:, per // 2]
                break
        if times is not None:
            break
    if times is None:
        w = np.asarray(mesh.weights or [0.0] * len(D), np.float64)
        if len(D) and w.size != len(D):
            raise FormatError(path, f"mesh.weights: {w.size} values for {len(D)} targets")
        Vs = (base + np.tensordot(w, D, axes=1))[None] if len(D) else base[None]
        file_fps = None
    else:
        Vs = base[None] + np.tensordot(W, D, axes=1)
        file_fps = None
        if times.size >= 2:
            dt = np.diff(times)
            if np.all(np.isfinite(dt)) and np.all(dt > 0):
                file_fps = float(f"{1.0 / float(dt.mean()):.6g}")
    groups = None
    extras = mesh.extras if isinstance(mesh.extras, dict) else {}
    if isinstance(extras.get("meshseq_groups"), dict):
        try:
            groups = {str(k): np.asarray(v, np.int64) for k, v in extras["meshseq_groups"].items()}
        except (TypeError, ValueError):
            raise FormatError(path, "mesh.extras.meshseq_groups: expected lists of vertex ids") from None
    return finish(Vs, F, path, fps=fps, file_fps=file_fps, name=mesh.name or path.stem, groups=groups)


# -- writing -----------------------------------------------------------------


def _pad4(b: bytes) -> bytes:
    return b + b"\0" * (-len(b) % 4)


def save_gltf(seq: MeshSequence, path, overwrite: bool = True, inputs=(), binary: bool | None = None):
    """Save as glTF 2.0: ``.glb`` binary, ``.gltf`` JSON with an embedded base64 buffer.

    Parameters
    ----------
    binary : bool, optional
        Force GLB (True) or JSON (False); default from the extension.
    """
    lib = _lib()
    path = Path(path)
    check_target(path, overwrite, inputs)
    if binary is None:
        binary = path.suffix.lower() == ".glb"
    Vs = float32_frames(seq, path)
    T, n = Vs.shape[:2]
    base = Vs[0]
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
    targets = []
    weights = []
    anims = []
    extras = {}
    if T > 1:
        for k in range(T):
            # one bufferView per target: vertex views shared by accessors would need a byteStride
            tview = view(disp[k].astype("<f4").tobytes(), ARRAY_BUFFER)
            a = accessor(tview, 5126, n, "VEC3", disp[k].min(0).tolist(), disp[k].max(0).tolist())
            targets.append(lib.Attributes(POSITION=a))
        weights = [0.0] * T
        extras["targetNames"] = [f"frame_{k:04d}" for k in range(T)]
        times = (np.arange(T) / seq.fps).astype(np.float32)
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
    prim = lib.Primitive(attributes=lib.Attributes(POSITION=pos_acc), indices=idx_acc, mode=4, targets=targets or None)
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
