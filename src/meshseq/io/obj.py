"""Wavefront OBJ: one file is one frame; a folder, glob or printf pattern of files is a sequence.

Positions and faces come from ``v`` and ``f`` records; ``vt``/``vn`` with the
``/vt/vn`` parts of face corners give per-corner UVs and normals, ``g``/``o``
names give :attr:`MeshSequence.groups` (the vertices of their faces); negative
(relative) indices are resolved, and polygons are fan-triangulated with a
:class:`~meshseq.MeshWarning`.  Parsing
is done on whole blocks of lines with numpy, so a 48-file, 8k-vertex sequence
loads in about a second.
"""

from __future__ import annotations

import glob as _glob
import os
import re
import warnings
from pathlib import Path

import numpy as np

from ..core._fileutil import atomic_dir, atomic_path, check_output, make_dirs, remove_on_commit
from ..core.errors import FormatError, UsageError
from ..core.sequence import MeshSequence
from ..core.lazy import LazySequence
from ._common import OVERWRITE_HINT, AppendingWriter, fan_triangulate, finish

__all__ = [
    "read_obj",
    "parse_obj",
    "write_obj",
    "read_obj_sequence",
    "write_obj_sequence",
    "sequence_files",
    "check_sequence_output",
    "is_pattern",
    "is_printf",
    "natural_key",
    "open_obj_sequence",
    "ObjSequenceWriter",
]

_GENERIC_FOLDERS = {"obj", "objs", "frames", "meshes", "mesh", "sequence", "seq"}
_PRINTF = re.compile(r"%(0?)(\d*)d")
_GLOB_CHARS = set("*?[")
#: significant digits written by default: 17 round-trips every float64 exactly
DEFAULT_PRECISION = 17


def natural_key(name: str):
    """Sort key putting ``frame2`` before ``frame10``."""
    return [(0, int(t), "") if t.isdigit() else (1, 0, t.lower()) for t in re.split(r"(\d+)", str(name))]


def is_pattern(path) -> bool:
    """Whether ``path`` is a glob (``*?[``) or printf (``%04d``) pattern rather than one file."""
    s = os.fspath(path)
    return bool(_PRINTF.search(Path(s).name)) or any(c in s for c in _GLOB_CHARS)


def is_printf(path) -> bool:
    """Whether the file name of ``path`` holds a printf field (``frame_%04d.obj``)."""
    return bool(_PRINTF.search(Path(os.fspath(path)).name))


def _decode(data: bytes) -> str:
    return data.decode("utf-8", errors="replace")


def _line_of(lines, prefix, k) -> int:
    """1-based line number of the k-th line starting with ``prefix``."""
    seen = -1
    for i, line in enumerate(lines):
        if line[:2] in prefix:
            seen += 1
            if seen == k:
                return i + 1
    return len(lines)


_V = ("v ", "v\t")
_INDENTED = re.compile(r"^[ \t]+[vf][ \t]", re.M)
_F = ("f ", "f\t")


def _parse_vertices(vb, lines, path) -> np.ndarray:
    tokens = " ".join(vb).split()
    try:
        if len(tokens) == 3 * len(vb):
            return np.array(tokens, dtype=np.float64).reshape(-1, 3)
    except ValueError:
        pass
    # slow path: extra values (w, colours) or a bad number somewhere
    V = np.empty((len(vb), 3))
    for k, body in enumerate(vb):
        parts = body.split()
        if len(parts) < 3:
            raise FormatError(path, f"vertex: expected 3 coordinates, got {len(parts)}", line=_line_of(lines, _V, k))
        try:
            V[k] = [float(p) for p in parts[:3]]
        except ValueError:
            raise FormatError(
                path, f"vertex: expected numbers, got {body.strip()[:40]!r}", line=_line_of(lines, _V, k)
            ) from None
    return V


def _parse_faces(fb, lines, n_vertices, path, warn) -> np.ndarray:
    if not fb:
        return np.zeros((0, 3), np.int64)
    text = "\n".join(fb)
    if "/" in text:
        text = re.sub(r"/\S*", "", text)
        fb = text.split("\n")
    counts = np.fromiter((len(b.split()) for b in fb), dtype=np.int64, count=len(fb))
    try:
        idx = np.array(text.split(), dtype=np.int64)
    except (ValueError, OverflowError):
        for k, body in enumerate(fb):
            try:
                [int(t) for t in body.split()]
            except ValueError:
                raise FormatError(
                    path, f"face: expected integer indices, got {body.strip()[:40]!r}", line=_line_of(lines, _F, k)
                ) from None
        raise FormatError(path, "face: index too large") from None
    if np.any(counts < 3):
        k = int(np.flatnonzero(counts < 3)[0])
        raise FormatError(path, f"face: expected at least 3 corners, got {int(counts[k])}", line=_line_of(lines, _F, k))
    if np.any(idx == 0):
        k = int(np.searchsorted(np.cumsum(counts), int(np.flatnonzero(idx == 0)[0]), side="right"))
        raise FormatError(path, "face: index 0 (OBJ indices start at 1)", line=_line_of(lines, _F, k))
    if np.any(idx < 0):
        # relative indices: -1 is the last vertex defined before this face line
        nv_before = np.empty(len(fb), np.int64)
        c = j = 0
        for line in lines:
            h = line[:2]
            if h in _V:
                c += 1
            elif h in _F:
                nv_before[j] = c
                j += 1
        per_corner = np.repeat(nv_before, counts)
        idx = np.where(idx < 0, per_corner + idx, idx - 1)
    else:
        idx = idx - 1
    return fan_triangulate(counts, idx, str(path), warn=warn)


def parse_obj(data: bytes | str, path="input", warn: bool = True, faces_like=None):
    """Parse OBJ text into positions and triangles (no validation).

    Parameters
    ----------
    data : bytes or str
    path : str
        For messages.
    warn : bool
        Warn when polygons are triangulated.
    faces_like : tuple (key, F), optional
        Faces of an earlier file; when this file's face block is the same text
        they are reused without parsing.

    Returns
    -------
    V : (n, 3) float64
    F : (m, 3) int64
    key : str
        The raw face block (to compare files cheaply).
    """
    if isinstance(data, str):
        data = data.encode("utf-8", errors="replace")
    data = bytes(data)
    fast = _parse_fast(data, path, warn, faces_like)
    if fast is not None:
        return fast
    return _parse_slow(_decode(data), path, warn, faces_like)


def _parse_slow(text: str, path, warn: bool, faces_like):
    """Line by line (with numpy on the collected blocks): any layout, exact line numbers in errors."""
    lines = text.splitlines()
    if _INDENTED.search(text):
        lines = [ln.lstrip() for ln in lines]
    vb = [ln[2:] for ln in lines if ln[:2] in _V]
    fb = [ln[2:] for ln in lines if ln[:2] in _F]
    V = _parse_vertices(vb, lines, path)
    key = "\n".join(ln for ln in lines if ln[:2] in _F)  # the same key as the fast path's
    if faces_like is not None and faces_like[0] == key and "-" not in key:
        return V, faces_like[1], key
    F = _parse_faces(fb, lines, V.shape[0], path, warn)
    return V, F, key


_SLASH_PART = re.compile(rb"/\S*")


def _block(data: bytes, starts, ends, rows):
    """The bytes of consecutive lines ``rows`` (None when they are not one contiguous run)."""
    if rows.size == 0 or rows[-1] - rows[0] + 1 != rows.size:
        return None
    return data[starts[rows[0]] : ends[rows[-1]]]


def _parse_fast(data: bytes, path, warn: bool, faces_like):
    """The usual layout (one block of ``v`` lines, one of ``f`` lines, ``\n`` endings, no relative
    indices) parsed with numpy alone; returns None to fall back to :func:`_parse_slow`."""
    if b"\r" in data or b"\n " in data or b"\n\t" in data or data[:1] in (b" ", b"\t") or not data:
        return None
    buf = np.frombuffer(data, np.uint8)
    nl = np.flatnonzero(buf == 10)
    starts = np.concatenate([[0], nl + 1])
    ends = np.concatenate([nl, [buf.size]])
    keep = starts < buf.size
    starts, ends = starts[keep], ends[keep]
    c0 = buf[starts]
    c1 = buf[np.minimum(starts + 1, buf.size - 1)]
    sep = (c1 == 32) | (c1 == 9)
    vrows = np.flatnonzero((c0 == ord("v")) & sep)
    frows = np.flatnonzero((c0 == ord("f")) & sep)
    vblock = _block(data, starts, ends, vrows)
    fblock = _block(data, starts, ends, frows)
    if vblock is None or fblock is None:
        return None
    nv, nf = vrows.size, frows.size
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # fromstring stopping early is checked by size
        try:
            V = np.fromstring(vblock.replace(b"v", b" "), dtype=np.float64, sep=" ")
        except ValueError:
            return None
    if V.size != 3 * nv:
        return None  # extra values (w, colours) or a bad number: the slow path says which line
    V = V.reshape(nv, 3)
    key = fblock.decode("utf-8", errors="replace")
    if faces_like is not None and faces_like[0] == key and "-" not in key:
        return V, faces_like[1], key
    if b"-" in fblock:
        return None  # relative indices need the vertex count before each face line
    body = _SLASH_PART.sub(b"", fblock) if b"/" in fblock else fblock
    body = body.replace(b"f", b" ")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        try:
            idx = np.fromstring(body, dtype=np.int64, sep=" ")
        except ValueError:
            return None
    # corners per line: token starts in each line, minus the leading "f"
    fb = np.frombuffer(fblock if b"/" not in fblock else _SLASH_PART.sub(b"", fblock), np.uint8)
    space = (fb == 32) | (fb == 9) | (fb == 10)
    tok = np.flatnonzero(~space & np.concatenate([[True], space[:-1]]))
    line_starts = np.concatenate([[0], np.flatnonzero(fb == 10) + 1])
    counts = np.bincount(np.searchsorted(line_starts, tok, side="right") - 1, minlength=nf)[:nf] - 1
    if idx.size != counts.sum() or np.any(counts < 3) or np.any(idx < 1):
        return None  # a bad token, a short face or index 0: the slow path reports the line
    return V, fan_triangulate(counts, idx - 1, str(path), warn=warn), key


_EXTRA_HEADS = (b"vt", b"vn", b"g", b"o")
_GROUP_COMMENT = "# meshseq:group "


def has_extras(data: bytes) -> bool:
    """Whether OBJ text holds UVs, normals, groups/objects or meshseq group comments (substring scans only)."""
    if _GROUP_COMMENT.encode() in data:
        return True
    text = data
    if b"\r" in text or b"\t" in text or b"\n " in text or text[:1] == b" ":
        text = re.sub(rb"(?m)^[ \t]+", b"", text.replace(b"\r", b"\n").replace(b"\t", b" "))
    return any(text.startswith(h + b" ") or b"\n" + h + b" " in text for h in _EXTRA_HEADS)


def parse_extras(data: bytes | str, path, F: np.ndarray, normals_only: bool = False) -> dict:
    """UVs, normals and groups of OBJ text whose faces ``F`` were parsed by :func:`parse_obj`.

    Returns a dict with (when the file has them) ``uvs`` (m, 3, 2) and ``normals`` (m, 3, 3) per
    triangle corner, and ``groups`` {name: vertex ids}: each ``g``/``o`` name gets the vertices of its
    faces (``g a b`` puts the following faces in both), a ``# meshseq:group name i j ...`` comment
    gives a vertex set that is not a union of faces.  Corners without ``vt`` (or ``vn``) give no
    UVs (normals) for the file.
    """
    text = data.decode("utf-8", errors="replace") if isinstance(data, bytes) else data
    vt, vn, counts, t_idx, n_idx = [], [], [], [], []
    face_groups, current, comments = [], (), {}
    missing_t = missing_n = False
    for raw in text.splitlines():
        line = raw.strip()
        head, _, body = line.partition(" ")
        if head == "vt" and not normals_only:
            parts = body.split()
            vt.append([float(x) for x in parts[:2]] if len(parts) >= 2 else [float(parts[0]), 0.0])
        elif head == "vn":
            vn.append([float(x) for x in body.split()[:3]])
        elif head in ("g", "o") and not normals_only:
            current = tuple(n for n in body.split() if n != "default")
        elif head == "f":
            corners = body.split()
            counts.append(len(corners))
            face_groups.append(current)
            for c in corners:
                parts = c.split("/")
                t = int(parts[1]) if len(parts) > 1 and parts[1] else 0
                n = int(parts[2]) if len(parts) > 2 and parts[2] else 0
                missing_t |= t == 0
                missing_n |= n == 0
                t_idx.append(t - 1 if t > 0 else len(vt) + t)
                n_idx.append(n - 1 if n > 0 else len(vn) + n)
        elif line.startswith(_GROUP_COMMENT) and not normals_only:
            parts = line[len(_GROUP_COMMENT):].split()
            if parts:
                comments[parts[0]] = np.array([int(i) for i in parts[1:]], np.int64)
    out: dict = {}
    if not counts:
        return out
    counts_a = np.asarray(counts, np.int64)
    corners = fan_triangulate(counts_a, np.arange(int(counts_a.sum())), str(path), warn=False)
    if corners.shape[0] != F.shape[0]:
        return out  # a layout the face parser read differently: no corner data rather than wrong data
    try:
        if vt and not missing_t:
            out["uvs"] = np.asarray(vt, np.float64)[np.asarray(t_idx)[corners]]
        if vn and not missing_n:
            out["normals"] = np.asarray(vn, np.float64)[np.asarray(n_idx)[corners]]
    except IndexError:
        raise FormatError(path, "face: a vt or vn index is out of range") from None
    if not normals_only:
        tri_groups = np.repeat(np.arange(len(counts)), counts_a - 2)
        names = list(dict.fromkeys(n for g in face_groups for n in g))
        groups = {}
        for name in names:
            polys = np.array([name in g for g in face_groups])
            groups[name] = np.unique(F[polys[tri_groups]])
        groups.update(comments)
        if groups:
            out["groups"] = groups
    return out


def read_obj(path, faces=None, fps=None) -> MeshSequence:
    """Read one OBJ file as a one-frame sequence (with its UVs, normals and groups)."""
    path = Path(path)
    data = path.read_bytes()
    V, F, _ = parse_obj(data, path)
    extra = parse_extras(data, path, F) if has_extras(data) else {}
    groups = extra.pop("groups", None)
    return finish(V, F, path, fps=fps, groups=groups, **extra)


def _format_obj(V: np.ndarray, F: np.ndarray, precision: int, comment: str | None = None,
                uvs=None, normals=None, groups=None) -> str:
    p = int(precision)
    head = f"# {comment}\n" if comment else ""
    vfmt = f"v %.{p}g %.{p}g %.{p}g\n"
    vs = (vfmt * V.shape[0]) % tuple(V.ravel().tolist())
    if uvs is None and normals is None and not groups:
        fs = ("f %d %d %d\n" * F.shape[0]) % tuple((F + 1).ravel().tolist())
        return head + vs + fs
    cols = [F + 1]
    if uvs is not None:
        table, inv = np.unique(uvs.reshape(-1, 2), axis=0, return_inverse=True)
        vs += (f"vt %.{p}g %.{p}g\n" * table.shape[0]) % tuple(table.ravel().tolist())
        cols.append(inv.reshape(-1, 3) + 1)
    if normals is not None:  # one vn per corner, so every frame's face lines are the same text
        vs += (f"vn %.{p}g %.{p}g %.{p}g\n" * normals.shape[0] * 3) % tuple(normals.ravel().tolist())
        cols.append(np.arange(1, F.size + 1).reshape(-1, 3))
    if uvs is not None and normals is not None:
        corner = "%d/%d/%d"
    elif uvs is not None:
        corner = "%d/%d"
    elif normals is not None:
        corner = "%d//%d"
    else:
        corner = "%d"
    per_face = np.stack(cols, axis=2).reshape(F.shape[0], -1)
    lines = (("f " + " ".join([corner] * 3) + "\n") * F.shape[0]) % tuple(per_face.ravel().tolist())
    lines = lines.splitlines(keepends=True)
    face_sets, extra = _face_groups(F, V.shape[0], groups or {})
    out, current = [], ()
    for j, line in enumerate(lines):
        if face_sets[j] != current:
            current = face_sets[j]
            out.append("g " + " ".join(current) + "\n" if current else "g default\n")
        out.append(line)
    cm = "".join(_GROUP_COMMENT + n + " " + " ".join(map(str, ids.tolist())) + "\n" for n, ids in extra.items())
    return head + cm + vs + "".join(out)


def _obj_name(name: str) -> str:
    return "_".join(str(name).split()) or "_"


def _face_groups(F: np.ndarray, n_vertices: int, groups: dict) -> tuple[list, dict]:
    """Per face the names of the groups holding all its corners, and the groups faces cannot express.

    A group read from ``g`` lines is the vertex set of its faces, so it comes back exactly; any other
    vertex set (a single handle vertex) is written as a ``# meshseq:group`` comment.
    """
    sets = [()] * F.shape[0]
    member = {}
    extra = {}
    for name, ids in groups.items():
        mask = np.zeros(n_vertices, bool)
        mask[ids] = True
        inside = mask[F].all(axis=1)
        if np.array_equal(np.unique(F[inside]), np.unique(ids)):
            member[_obj_name(name)] = inside
        else:
            extra[_obj_name(name)] = np.asarray(ids)
    if member:
        names = list(member)
        M = np.stack([member[n] for n in names], axis=1)
        sets = [tuple(n for n, on in zip(names, row) if on) for row in M]
    return sets, extra


def write_obj(path, V, F, precision: int = DEFAULT_PRECISION, comment: str | None = "written by meshseq",
              uvs=None, normals=None, groups=None) -> None:
    """Write one mesh as OBJ, atomically.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    precision : int
        Significant digits per coordinate (17 = exact float64 round trip).
    uvs : (m, 3, 2) float64, optional
        Per-corner UVs (``vt``, deduplicated).
    normals : (m, 3, 3) float64, optional
        Per-corner normals (``vn``, one per corner).
    groups : dict of str to (k,) int, optional
        Written as ``g`` lines (a group that is not a union of faces: a ``# meshseq:group`` comment).
    """
    if not 1 <= int(precision) <= 17:
        raise UsageError(f"precision: expected 1..17 significant digits, got {precision!r}")
    text = _format_obj(np.asarray(V, float), np.asarray(F, np.int64), precision, comment, uvs, normals, groups)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="ascii")


# -- sequences ---------------------------------------------------------------


def _pattern_regex(name: str):
    parts = _PRINTF.split(name)
    # split gives [lit, zero, width, lit, zero, width, lit ...]
    rx = ""
    for i in range(0, len(parts), 3):
        rx += re.escape(parts[i])
        if i + 2 < len(parts):
            rx += r"(\d+)"
    return re.compile("^" + rx + "$")


def sequence_files(spec) -> list[Path]:
    """The files of an OBJ sequence given as a folder, a glob or a printf pattern, sorted naturally.

    Raises
    ------
    FormatError
        Nothing matches (an empty folder, a pattern with no files).
    """
    s = os.fspath(spec)
    p = Path(s)
    if p.is_dir():
        files = [q for q in p.iterdir() if q.suffix.lower() == ".obj" and q.is_file()]
        what = "folder"
    elif _PRINTF.search(p.name):
        folder = p.parent if str(p.parent) else Path(".")
        rx = _pattern_regex(p.name)
        matched = []
        if folder.is_dir():
            for q in folder.iterdir():
                m = rx.match(q.name)
                if m and q.is_file():
                    matched.append((tuple(int(g) for g in m.groups()), q))
        files = [q for _, q in sorted(matched)]
        what = "pattern"
    elif any(c in s for c in _GLOB_CHARS):
        files = [Path(q) for q in _glob.glob(s) if Path(q).is_file()]
        what = "glob"
    else:
        raise FormatError(s, "expected a folder of .obj files, a glob (frames/*.obj) or a pattern (frame_%04d.obj)")
    if what != "pattern":
        files.sort(key=lambda q: natural_key(q.name))
    if what != "folder":
        other = [q for q in files if q.suffix.lower() != ".obj"]
        if other:
            raise FormatError(s, f"a {what} sequence must match .obj files only, it matches {other[0].name}")
    if not files:
        raise FormatError(s, f"no .obj files found (an empty {what})")
    return files


def read_obj_sequence(spec, faces=None, fps=None) -> MeshSequence:
    """Read a sequence of OBJ files (folder, glob or printf pattern); all must share the faces of the first.

    Raises
    ------
    FormatError
        No files; a file whose vertex count or faces (count or indices) differ from the first file's.
    """
    files = sequence_files(spec)
    first = files[0]
    data0 = first.read_bytes()
    V0, F0, key0 = parse_obj(data0, first)
    extra = parse_extras(data0, first, F0) if has_extras(data0) else {}
    normals = [extra["normals"]] if "normals" in extra else None
    Vs = np.empty((len(files),) + V0.shape)
    Vs[0] = V0
    for t, f in enumerate(files[1:], start=1):
        data = f.read_bytes()
        V, F, key = parse_obj(data, f, warn=False, faces_like=(key0, F0))
        if normals is not None:
            n_t = parse_extras(data, f, F, normals_only=True).get("normals")
            normals = normals + [n_t] if n_t is not None and n_t.shape == normals[0].shape else None
        _same_as_first(f, V, F, first, V0, F0)
        Vs[t] = V
    name = _sequence_name(spec)
    extra.pop("normals", None)
    if normals is not None:
        extra["normals"] = np.stack(normals)
    groups = extra.pop("groups", None)
    return finish(Vs, F0, os.fspath(spec), fps=fps, name=name or None, groups=groups, **extra)


def _same_as_first(f: Path, V, F, first: Path, V0, F0) -> None:
    """Refuse a frame file whose vertex count or faces differ from the first file's."""
    if V.shape[0] != V0.shape[0]:
        raise FormatError(f, f"{V.shape[0]} vertices, expected {V0.shape[0]} as in the first file {first.name}")
    if F is not F0:
        if F.shape[0] != F0.shape[0]:
            raise FormatError(f, f"faces differ from the first file {first.name}: {F.shape[0]} faces, expected {F0.shape[0]}")
        diff = np.flatnonzero(np.any(F != F0, axis=1))
        if diff.size:
            j = int(diff[0])
            raise FormatError(
                f,
                f"faces differ from the first file {first.name}: face {j} has indices {F[j].tolist()}, "
                f"expected {F0[j].tolist()}",
            )


def _sequence_name(spec) -> str:
    p = Path(os.fspath(spec))
    folder = p if p.is_dir() else p.parent
    name = folder.resolve().name
    if name.lower() in _GENERIC_FOLDERS:  # horse_gallop/obj -> "horse_gallop"
        name = folder.resolve().parent.name or name
    return name


class _ObjFrames:
    """Frame source over the files of an OBJ sequence: a range reads (and checks) only its own files."""

    def __init__(self, files, first_parsed):
        self.files = files
        self.V0, self.F0, self.key0 = first_parsed
        self.n_frames, self.n_vertices = len(files), int(self.V0.shape[0])
        self.dtype = np.dtype(np.float64)
        self.chunk_frames = 8

    def read(self, a: int, b: int) -> np.ndarray:
        out = np.empty((b - a, self.n_vertices, 3))
        for t in range(a, b):
            f = self.files[t]
            V, F, _ = parse_obj(f.read_bytes(), f, warn=False, faces_like=(self.key0, self.F0))
            _same_as_first(f, V, F, self.files[0], self.V0, self.F0)
            out[t - a] = V
        return out


def open_obj_sequence(spec, faces=None, fps=None):
    """An OBJ sequence as a :class:`~meshseq.streaming.LazySequence`: only the first file is read here,
    a frame range reads the files of that range.  UVs and groups come from the first file; per-frame
    normals are not carried (use :func:`read_obj_sequence` for them)."""
    files = sequence_files(spec)
    first = files[0]
    data0 = first.read_bytes()
    parsed = parse_obj(data0, first)
    extra = parse_extras(data0, first, parsed[1]) if has_extras(data0) else {}
    extra.pop("normals", None)
    groups = extra.pop("groups", None)
    return LazySequence(_ObjFrames(files, parsed), parsed[1], fps=fps or 30.0, name=_sequence_name(spec) or None,
                        groups=groups, **extra)


class ObjSequenceWriter(AppendingWriter):
    """Append frames to an OBJ sequence (a folder or a printf pattern), one file per frame as they come.

    A folder output is built beside the target and renamed into place on :meth:`close`; a pattern
    output writes each frame file atomically and removes stale frames of the pattern on close
    (as :func:`write_obj_sequence` does).  ``n_frames`` fixes the file names up front.
    """

    def __init__(self, path, like, n_frames: int, precision: int = DEFAULT_PRECISION, start: int = 0,
                 overwrite: bool = True, inputs=(), *, overwrite_hint: str = OVERWRITE_HINT):
        s = os.fspath(path)
        p = Path(s)
        self.like, self.precision, self.n_frames = like, precision, int(n_frames)
        self.n_vertices, self.where, self.float32 = int(like.n_vertices), s, False
        if not 1 <= int(precision) <= 17:
            raise UsageError(f"precision: expected 1..17 significant digits, got {precision!r}")
        folder, rx = _sequence_target(p)
        self._ctx, self.stale = None, []
        if rx is not None:
            if p.suffix.lower() != ".obj":
                raise UsageError(f"{p}: a printf pattern writes OBJ files, expected it to end in .obj")
            check_sequence_output(p, inputs)
            names = _frame_names(self.n_frames, start, p.name, "")
            self.stale = [q for q in folder.iterdir() if rx.match(q.name) and q.name not in set(names)] if folder.is_dir() else []
            self.targets = [folder / n for n in names]
            for q in self.targets + self.stale:
                check_output(q, overwrite, inputs, overwrite_hint)
            make_dirs(folder)
            self._dir = None
        else:
            if p.exists() and not p.is_dir():
                raise UsageError(f"{p}: expected a folder or a pattern such as frame_%04d.obj for a sequence, got a file")
            check_sequence_output(p, inputs)
            if p.is_dir() and any(p.iterdir()):
                others = [q for q in p.iterdir() if not (q.is_file() and q.suffix.lower() == ".obj")]
                if others:
                    raise UsageError(f"{p}: folder holds other files ({others[0].name}); write to a new or empty folder")
                check_output(p, overwrite, (), overwrite_hint)
            names = _frame_names(self.n_frames, start, None, "frame")
            self._ctx = atomic_dir(p)
            self._dir = self._ctx.__enter__()
            self.targets = [p / n for n in names]
        self.files = list(self.targets)

    def append(self, V) -> None:
        first = self._given
        V = self._frames(V)
        normals = getattr(self.like, "normals", None)  # an eager sequence's per-frame normals
        for k, V1 in enumerate(V):
            t = first + k
            q = self.targets[t]
            extras = dict(uvs=self.like.uvs, normals=None if normals is None else normals[t], groups=self.like.groups)
            if self._dir is None:
                write_obj(q, V1, self.like.faces, self.precision, **extras)
            else:
                text = _format_obj(np.asarray(V1, np.float64), self.like.faces, self.precision, "written by meshseq", **extras)
                (self._dir / q.name).write_text(text, encoding="ascii")

    def close(self) -> list:
        self._check_count()
        if self._ctx is not None:
            self._ctx.__exit__(None, None, None)
        for q in self.stale:
            remove_on_commit(q)
        return self.files

    def abort(self) -> None:
        if self._ctx is not None:
            try:
                self._ctx.__exit__(RuntimeError, RuntimeError("aborted"), None)
            except RuntimeError:
                pass
            self._ctx = None


def _frame_extras(seq: MeshSequence, k: int) -> dict:
    """What frame ``k``'s OBJ carries besides positions and faces: UVs, that frame's normals, groups."""
    return dict(uvs=seq.uvs, normals=None if seq.normals is None else seq.normals[k], groups=seq.groups)


def _frame_names(n_frames: int, start: int, pattern: str | None, stem: str) -> list[str]:
    if pattern is not None:
        try:
            return [pattern % (start + k) for k in range(n_frames)]
        except (TypeError, ValueError):
            raise UsageError(f"{pattern}: expected one printf field such as %04d") from None
    digits = max(4, len(str(start + n_frames - 1)))
    return [f"{stem}_{start + k:0{digits}d}.obj" for k in range(n_frames)]


def _sequence_target(path) -> tuple[Path, "re.Pattern | None"]:
    """The folder an OBJ-sequence output writes into and, for a printf pattern, the names it owns."""
    p = Path(os.fspath(path))
    if _PRINTF.search(p.name):
        return (p.parent if str(p.parent) else Path(".")), _pattern_regex(p.name)
    return p, None


def check_sequence_output(path, inputs=()) -> None:
    """Refuse an OBJ-sequence output that would replace or delete a file that is read.

    A folder output replaces the whole folder; a pattern output writes its frames and deletes
    older files matching the pattern.  So neither may be an input folder, and a folder output
    may hold no input, a pattern output may match no input.

    Parameters
    ----------
    path : str or Path
        A folder or a printf pattern (``out/frame_%04d.obj``).
    inputs : iterable of str or Path or None
        Files and folders that are read (see :func:`meshseq.io.files_read`).

    Raises
    ------
    UsageError
        The output would write into or over one of ``inputs``.
    """
    folder, rx = _sequence_target(path)
    folder = folder.resolve()
    for src in inputs or ():
        if src is None:
            continue
        f = Path(src).resolve()
        inside = folder in f.parents and (rx is None or (f.parent == folder and rx.match(f.name)))
        if f == folder or inside:
            raise UsageError(f"{os.fspath(path)}: refusing to write into or over the input ({f.name} is read)")


def write_obj_sequence(
    seq: MeshSequence,
    path,
    precision: int = DEFAULT_PRECISION,
    start: int = 0,
    overwrite: bool = True,
    inputs=(),
    *,
    overwrite_hint: str = OVERWRITE_HINT,
) -> list[Path]:
    """Write one OBJ per frame, to a folder or to a printf pattern (``out/frame_%04d.obj``).

    Parameters
    ----------
    seq : MeshSequence
    path : str or Path
        A folder (files ``frame_0000.obj`` ...) or a printf pattern.
    precision : int
        Significant digits (17 = exact float64).
    start : int
        Number of the first file.
    overwrite : bool
        Replace existing outputs.  A folder that holds anything besides
        ``.obj`` files is never replaced; stale frames of a longer earlier
        write that match the pattern are removed.
    inputs : iterable of str or Path
        Files and folders that are read: never written over, deleted or replaced
        (:func:`check_sequence_output`).
    overwrite_hint : str
        How the caller allows replacing, for the message of an existing output.

    Returns
    -------
    list of Path
        The files written.
    """
    with ObjSequenceWriter(path, seq, seq.n_frames, precision=precision, start=start, overwrite=overwrite,
                           inputs=inputs, overwrite_hint=overwrite_hint) as w:
        w.append(seq.vertices)
    return w.files


def save_obj(
    seq: MeshSequence,
    path,
    overwrite: bool = True,
    inputs=(),
    precision: int = DEFAULT_PRECISION,
    start: int = 0,
    *,
    overwrite_hint: str = OVERWRITE_HINT,
):
    """Save to ``.obj``: one frame to a file; several frames need a folder or printf pattern."""
    if is_printf(path):
        return write_obj_sequence(
            seq, path, precision=precision, start=start, overwrite=overwrite, inputs=inputs, overwrite_hint=overwrite_hint
        )
    if seq.n_frames != 1:
        raise UsageError(
            f"{path}: a single .obj holds one frame but the sequence has {seq.n_frames}; "
            "give a folder or a pattern such as frames/frame_%04d.obj (or save seq[k])"
        )
    check_output(path, overwrite, inputs, overwrite_hint)
    write_obj(path, seq.vertices[0], seq.faces, precision, **_frame_extras(seq, 0))
    return [Path(path)]
