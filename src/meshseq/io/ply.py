"""PLY (Stanford polygon file): one mesh, ascii or binary (little or big endian).

Reads the ``vertex`` element's ``x, y, z`` and the ``face`` element's
``vertex_indices`` (or ``vertex_index``) list; other elements and properties
are skipped.  Writes binary little endian (``ascii=True`` for text) with
float64 coordinates (``float32=True`` for single precision).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core._fileutil import atomic_path, check_output
from ..core.errors import FormatError, UsageError
from ..core.sequence import MeshSequence
from ._common import OVERWRITE_HINT, fan_triangulate, finish

__all__ = ["read_ply", "parse_ply", "write_ply", "save_ply"]

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


def _type(name, path, line):
    try:
        return _TYPES[name]
    except KeyError:
        raise FormatError(path, f"unknown property type {name!r}", line=line) from None


def _header(data: bytes, path):
    if not data.startswith(b"ply"):
        raise FormatError(path, f"expected the magic 'ply', got {data[:3]!r}")
    end = data.find(b"end_header")
    if end < 0:
        raise FormatError(path, "expected 'end_header', got end of file")
    nl = data.find(b"\n", end)
    body_start = len(data) if nl < 0 else nl + 1
    head = data[:end].decode("ascii", errors="replace").splitlines()
    fmt = None
    elements = []
    for i, line in enumerate(head[1:], start=2):
        t = line.split()
        if not t or t[0] in ("comment", "obj_info"):
            continue
        if t[0] == "format":
            if len(t) < 2 or t[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise FormatError(path, f"expected format ascii/binary_little_endian/binary_big_endian, got {line!r}", line=i)
            fmt = t[1]
        elif t[0] == "element":
            try:
                count = int(t[2])
                if count < 0:
                    raise ValueError
            except (ValueError, IndexError):
                raise FormatError(path, f"expected 'element <name> <count>', got {line!r}", line=i) from None
            elements.append((t[1], count, []))
        elif t[0] == "property":
            if not elements:
                raise FormatError(path, "property before any element", line=i)
            if len(t) >= 5 and t[1] == "list":
                elements[-1][2].append((t[4], "list", _type(t[2], path, i), _type(t[3], path, i)))
            elif len(t) >= 3:
                elements[-1][2].append((t[2], _type(t[1], path, i)))
            else:
                raise FormatError(path, f"bad property line {line!r}", line=i)
        else:
            raise FormatError(path, f"unexpected header line {line!r}", line=i)
    if fmt is None:
        raise FormatError(path, "expected a 'format' line in the header")
    return fmt, elements, body_start


def _read_binary(data, offset, elements, endian, path):
    out = {}
    for name, count, props in elements:
        has_list = any(p[1] == "list" for p in props)
        if not has_list:
            dt = np.dtype([(p[0], endian + p[1]) for p in props])
            need = dt.itemsize * count
            if offset + need > len(data):
                raise FormatError(path, f"element {name!r}: {count} rows need {need} bytes, {len(data) - offset} left")
            out[name] = np.frombuffer(data, dt, count=count, offset=offset)
            offset += need
            continue
        # fast path: every list has 3 items
        fields = []
        for p in props:
            if p[1] == "list":
                fields += [(p[0] + "__n", endian + p[2]), (p[0], endian + p[3], (3,))]
            else:
                fields.append((p[0], endian + p[1]))
        dt = np.dtype(fields)
        if offset + dt.itemsize * count <= len(data) and count:
            rows = np.frombuffer(data, dt, count=count, offset=offset)
            if all(np.all(rows[p[0] + "__n"] == 3) for p in props if p[1] == "list"):
                out[name] = {p[0]: (np.full(count, 3), rows[p[0]].reshape(-1)) for p in props if p[1] == "list"}
                offset += dt.itemsize * count
                continue
        lists = {p[0]: ([], []) for p in props if p[1] == "list"}
        for r in range(count):
            for p in props:
                if p[1] == "list":
                    cs = np.dtype(endian + p[2])
                    if offset + cs.itemsize > len(data):
                        raise FormatError(path, f"element {name!r}: truncated at row {r} of {count}")
                    n = int(np.frombuffer(data, cs, count=1, offset=offset)[0])
                    offset += cs.itemsize
                    it = np.dtype(endian + p[3])
                    if n < 0 or offset + n * it.itemsize > len(data):
                        raise FormatError(path, f"element {name!r}: truncated at row {r} of {count}")
                    lists[p[0]][0].append(n)
                    lists[p[0]][1].append(np.frombuffer(data, it, count=n, offset=offset))
                    offset += n * it.itemsize
                else:
                    sz = np.dtype(p[1]).itemsize
                    if offset + sz > len(data):
                        raise FormatError(path, f"element {name!r}: truncated at row {r} of {count}")
                    offset += sz
        out[name] = {
            k: (np.array(c, np.int64), np.concatenate(v) if v else np.zeros(0, np.int64)) for k, (c, v) in lists.items()
        }
    return out


def _read_ascii(data, offset, elements, path):
    lines = [ln for ln in data[offset:].decode("ascii", errors="replace").splitlines() if ln.strip()]
    out = {}
    pos = 0
    for name, count, props in elements:
        rows = lines[pos : pos + count]
        if len(rows) < count:
            raise FormatError(path, f"element {name!r}: header says {count} rows, {len(rows)} lines left")
        pos += count
        has_list = any(p[1] == "list" for p in props)
        if not has_list:
            tok = " ".join(rows).split()
            if len(tok) != count * len(props):
                raise FormatError(path, f"element {name!r}: expected {len(props)} values per row")
            try:
                arr = np.array(tok, dtype=np.float64).reshape(count, len(props))
            except ValueError:
                raise FormatError(path, f"element {name!r}: expected numbers") from None
            # a float property printed with 9 digits comes back exactly when read as float32
            out[name] = {p[0]: arr[:, j].astype(p[1]) if p[1].startswith("f") else arr[:, j] for j, p in enumerate(props)}
            continue
        lists = {p[0]: ([], []) for p in props if p[1] == "list"}
        for r, row in enumerate(rows):
            t = row.split()
            j = 0
            try:
                for p in props:
                    if p[1] == "list":
                        n = int(t[j])
                        if n < 0 or j + 1 + n > len(t):
                            raise ValueError
                        lists[p[0]][0].append(n)
                        lists[p[0]][1].extend(int(x) for x in t[j + 1 : j + 1 + n])
                        j += 1 + n
                    else:
                        float(t[j])
                        j += 1
            except (ValueError, IndexError):
                raise FormatError(path, f"element {name!r} row {r}: expected {row[:40]!r} to match the properties") from None
        out[name] = {k: (np.array(c, np.int64), np.array(v, np.int64)) for k, (c, v) in lists.items()}
    return out


def parse_ply(data: bytes, path="input"):
    """Parse PLY bytes into ``V (n, 3) float64`` and ``F (m, 3) int64``."""
    fmt, elements, offset = _header(data, path)
    if fmt == "ascii":
        out = _read_ascii(data, offset, elements, path)
    else:
        out = _read_binary(data, offset, elements, "<" if fmt == "binary_little_endian" else ">", path)
    if "vertex" not in out:
        raise FormatError(path, "expected a 'vertex' element")
    vert = out["vertex"]
    names = vert.dtype.names if isinstance(vert, np.ndarray) else tuple(vert)
    if names is None or not {"x", "y", "z"} <= set(names):
        raise FormatError(path, f"vertex: expected properties x, y, z, got {names}")
    V = np.stack([np.asarray(vert[c], np.float64) for c in "xyz"], axis=1)
    face = out.get("face")
    if not isinstance(face, dict) or not ({"vertex_indices", "vertex_index"} & set(face)):
        raise FormatError(path, "expected a 'face' element with a 'vertex_indices' list")
    counts, idx = face["vertex_indices"] if "vertex_indices" in face else face["vertex_index"]
    if counts.size == 0:
        return V, np.zeros((0, 3), np.int64)
    return V, fan_triangulate(counts, idx.astype(np.int64), str(path))


def read_ply(path, faces=None, fps=None) -> MeshSequence:
    """Read a PLY file as a one-frame sequence."""
    path = Path(path)
    V, F = parse_ply(path.read_bytes(), path)
    return finish(V, F, path, fps=fps)


def write_ply(path, V, F, ascii: bool = False, float32: bool = False) -> None:
    """Write one mesh as PLY, atomically.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    ascii : bool
        Text instead of binary little endian.
    float32 : bool
        Store coordinates as float instead of double.
    """
    V = np.asarray(V, np.float64)
    if float32:
        V = V.astype(np.float32).astype(np.float64)
    F = np.asarray(F, np.int64)
    vt = "float" if float32 else "double"
    head = (
        f"ply\nformat {'ascii' if ascii else 'binary_little_endian'} 1.0\ncomment written by meshseq\n"
        f"element vertex {V.shape[0]}\nproperty {vt} x\nproperty {vt} y\nproperty {vt} z\n"
        f"element face {F.shape[0]}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(head.encode("ascii"))
            if ascii:
                vfmt = "%.9g %.9g %.9g\n" if float32 else "%.17g %.17g %.17g\n"
                f.write(((vfmt * V.shape[0]) % tuple(V.ravel().tolist())).encode("ascii"))
                f.write((("3 %d %d %d\n" * F.shape[0]) % tuple(F.ravel().tolist())).encode("ascii"))
            else:
                f.write(V.astype("<f4" if float32 else "<f8").tobytes())
                rows = np.zeros(F.shape[0], np.dtype([("n", "u1"), ("i", "<i4", (3,))]))
                rows["n"] = 3
                rows["i"] = F
                f.write(rows.tobytes())


def save_ply(
    seq: MeshSequence,
    path,
    overwrite: bool = True,
    inputs=(),
    ascii: bool = False,
    float32: bool = False,
    *,
    overwrite_hint: str = OVERWRITE_HINT,
):
    """Save a one-frame sequence as PLY."""
    if seq.n_frames != 1:
        raise UsageError(f"{path}: a .ply file holds one frame but the sequence has {seq.n_frames}; save seq[k]")
    check_output(path, overwrite, inputs, overwrite_hint)
    write_ply(path, seq.vertices[0], seq.faces, ascii=ascii, float32=float32)
    return [Path(path)]

