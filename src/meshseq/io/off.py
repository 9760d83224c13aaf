"""OFF (Object File Format): one mesh, read as a one-frame sequence; written from one frame.

Accepts the ``OFF``/``COFF``/``NOFF`` headers (extra per-vertex values such as
colours or normals are ignored), counts on the header line or the next one,
``#`` comments, and polygons (fan-triangulated with a warning).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core._fileutil import atomic_path, check_output
from ..core.errors import FormatError, UsageError
from ..core.sequence import MeshSequence
from ._common import OVERWRITE_HINT, fan_triangulate, finish

__all__ = ["read_off", "parse_off", "write_off", "save_off"]


def parse_off(data: bytes | str, path="input"):
    """Parse OFF text.

    Returns
    -------
    V : (n, 3) float64
    F : (m, 3) int64
    """
    text = data.decode("utf-8", errors="replace") if isinstance(data, (bytes, bytearray)) else data
    lines = []
    for i, raw in enumerate(text.splitlines()):
        body = raw.split("#", 1)[0].strip()
        if body:
            lines.append((i + 1, body))
    if not lines:
        raise FormatError(path, "expected an OFF header, got an empty file")
    ln, head = lines[0]
    tokens = head.split()
    if not tokens[0].upper().endswith("OFF") or tokens[0].upper() not in ("OFF", "COFF", "NOFF", "CNOFF", "NCOFF"):
        raise FormatError(path, f"expected the header 'OFF', got {tokens[0][:20]!r}", line=ln)
    rest = lines[1:]
    counts = tokens[1:]
    if len(counts) < 2:
        if not rest:
            raise FormatError(path, "expected vertex and face counts after the header, got end of file")
        ln, body = rest[0]
        counts = body.split()
        rest = rest[1:]
    try:
        nv, nf = int(counts[0]), int(counts[1])
    except (ValueError, IndexError):
        raise FormatError(path, f"expected 'vertices faces edges' counts, got {' '.join(counts)[:40]!r}", line=ln) from None
    if nv < 0 or nf < 0:
        raise FormatError(path, f"expected non-negative counts, got {nv} vertices and {nf} faces", line=ln)
    if len(rest) < nv + nf:
        raise FormatError(
            path, f"header says {nv} vertices and {nf} faces ({nv + nf} lines) but {len(rest)} lines follow"
        )
    vl = rest[:nv]
    fl = rest[nv : nv + nf]
    V = np.empty((nv, 3))
    tok = " ".join(b for _, b in vl).split()
    ok = False
    if len(tok) == 3 * nv:
        try:
            V = np.array(tok, dtype=np.float64).reshape(nv, 3)
            ok = True
        except ValueError:
            ok = False
    if not ok:
        for k, (ln, b) in enumerate(vl):
            parts = b.split()
            try:
                if len(parts) < 3:
                    raise ValueError
                V[k] = [float(x) for x in parts[:3]]
            except ValueError:
                raise FormatError(path, f"vertex: expected 3 numbers, got {b[:40]!r}", line=ln) from None
    fc = np.empty(nf, np.int64)
    fi = []
    for k, (ln, b) in enumerate(fl):
        parts = b.split()
        try:
            c = int(parts[0])
            if c < 1 or len(parts) < c + 1:
                raise ValueError
            fi.extend(int(x) for x in parts[1 : c + 1])
        except ValueError:
            raise FormatError(path, f"face: expected a count and that many indices, got {b[:40]!r}", line=ln) from None
        fc[k] = c
    F = fan_triangulate(fc, np.array(fi, dtype=np.int64), str(path)) if nf else np.zeros((0, 3), np.int64)
    return V, F


def read_off(path, faces=None, fps=None) -> MeshSequence:
    """Read an OFF file as a one-frame sequence."""
    path = Path(path)
    V, F = parse_off(path.read_bytes(), path)
    return finish(V, F, path, fps=fps)


def write_off(path, V, F, precision: int = 17) -> None:
    """Write one mesh as OFF (``%.{precision}g`` coordinates), atomically.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
    """
    V = np.asarray(V, float)
    F = np.asarray(F, np.int64)
    p = int(precision)
    text = f"OFF\n{V.shape[0]} {F.shape[0]} 0\n"
    text += (f"%.{p}g %.{p}g %.{p}g\n" * V.shape[0]) % tuple(V.ravel().tolist())
    text += ("3 %d %d %d\n" * F.shape[0]) % tuple(F.ravel().tolist())
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="ascii")


def save_off(
    seq: MeshSequence,
    path,
    overwrite: bool = True,
    inputs=(),
    precision: int = 17,
    *,
    overwrite_hint: str = OVERWRITE_HINT,
):
    """Save a one-frame sequence as OFF."""
    if seq.n_frames != 1:
        raise UsageError(f"{path}: an .off file holds one frame but the sequence has {seq.n_frames}; save seq[k]")
    if not 1 <= int(precision) <= 17:
        raise UsageError(f"precision: expected 1..17 significant digits, got {precision!r}")
    check_output(path, overwrite, inputs, overwrite_hint)
    write_off(path, seq.vertices[0], seq.faces, precision)
    return [Path(path)]
