"""The format table: names, extensions, the reader and writer of each, and what a path's format is.

Below every reader (the table names them as ``"module:function"``); :mod:`meshseq.io._load` holds
the functions.  Also what a load reads (:func:`files_read`) and the OBJ-sequence output guard.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..core.errors import FormatError, UsageError
from . import obj

__all__ = ["Format", "FORMATS", "OBJ_SEQUENCE", "POINT_CACHES", "supported_extensions", "format_for", "files_read",
           "check_sequence_output", "expand_inputs"]

#: formats whose faces come from elsewhere (``faces=`` or the OBJ of the same stem beside the file)
POINT_CACHES = ("pc2", "mdd")


@dataclass(frozen=True)
class Format:
    """One file format: its extensions and its reader and writer (``"module:function"`` in meshseq.io,
    looked up in the table of :mod:`meshseq.io._load`)."""

    name: str
    extensions: tuple[str, ...]
    reader: str
    writer: str
    description: str


FORMATS: tuple[Format, ...] = (
    Format("obj", (".obj",), "obj:read_obj", "obj:save_obj", "Wavefront OBJ (one frame; folders/patterns are sequences)"),
    Format("off", (".off",), "off:read_off", "off:save_off", "OFF (one frame)"),
    Format("ply", (".ply",), "ply:read_ply", "ply:save_ply", "PLY ascii / binary (one frame)"),
    Format("pc2", (".pc2",), "pointcache:read_pc2", "pointcache:save_pc2", "PC2 point cache (+ OBJ for faces)"),
    Format("mdd", (".mdd",), "pointcache:read_mdd", "pointcache:save_mdd", "MDD point cache (+ OBJ for faces)"),
    Format("npz", (".npz",), "npz:read_npz", "npz:save_npz", "native numpy archive"),
    Format("usd", (".usd", ".usda", ".usdc"), "usd:read_usd", "usd:save_usd", "USD mesh, time-sampled points"),
    Format("gltf", (".gltf", ".glb"), "gltf:read_gltf", "gltf:save_gltf", "glTF 2.0, morph target per frame"),
    Format("abc", (".abc",), "alembic:read_abc", "alembic:save_abc", "Alembic PolyMesh"),
    Format("zarr", (".zarr",), "zarr_store:read_zarr", "zarr_store:save_zarr", "zarr v3 store, frames read on demand"),
)
OBJ_SEQUENCE = Format(
    "obj-sequence", (), "obj:read_obj_sequence", "obj:write_obj_sequence", "OBJ sequence (folder, glob, printf pattern)"
)


def supported_extensions() -> list[str]:
    """All file extensions :func:`load` and :func:`save` understand."""
    return [e for f in FORMATS for e in f.extensions]


def _ext(path: str) -> str:
    return Path(path).suffix.lower()


def format_for(path, writing: bool = False) -> Format:
    """The format of ``path``: a folder or pattern is an OBJ sequence, else by extension.

    Raises
    ------
    UsageError
        The extension is unknown.
    """
    s = os.fspath(path)
    if _ext(s.rstrip("/" + os.sep)) == ".zarr":  # a zarr store is a folder
        return next(f for f in FORMATS if f.name == "zarr")
    folder_like = s.endswith(("/", os.sep)) or Path(s).is_dir()
    if writing:
        pattern = obj.is_printf(s)  # writing knows printf patterns only: "take[1].obj" is one file
    else:
        pattern = obj.is_pattern(s) and not Path(s).is_file()  # an existing "take[1].obj" is a file
    if pattern or folder_like or (writing and _ext(s) == ""):
        return OBJ_SEQUENCE
    ext = _ext(s)
    for f in FORMATS:
        if ext in f.extensions:
            return f
    raise UsageError(
        f"{s}: unknown extension {ext or '(none)'!r}; expected one of {', '.join(supported_extensions())}"
        " or a folder / pattern of .obj files"
    )


def files_read(path, faces=None) -> list[Path]:
    """Every file and folder that ``load(path, faces=faces)`` reads, so that no output can be one of them.

    An OBJ sequence gives its files, the folders holding them and the folder itself; a point
    cache gives the cache, the OBJ beside it when ``faces`` is not given and the fps sidecar
    of a PC2 (when there is one); a ``faces`` path is added.  Nothing is read or validated: a
    path that does not resolve to files (an unknown extension, a pattern matching nothing)
    just gives fewer entries, and :func:`load` reports the problem.

    Parameters
    ----------
    path : str or Path
        What :func:`load` is given.
    faces : None, str, Path, (m, 3) array_like or MeshSequence
        Only a path counts.

    Returns
    -------
    list of Path

    Examples
    --------
    >>> [str(p) for p in files_read("crane.pc2")]
    ['crane.pc2', 'crane.obj']
    >>> [str(p) for p in files_read("crane.mdd", faces="rest.obj")]
    ['crane.mdd', 'rest.obj']
    """
    s = os.fspath(path)
    p = Path(s)
    try:
        fmt = format_for(s)
    except UsageError:
        fmt = None  # an unknown extension: reading will say so
    out: list[Path] = []
    if fmt is OBJ_SEQUENCE:
        try:
            files = obj.sequence_files(s)
        except FormatError:
            files = []  # the read itself reports it
        folders = sorted({f.parent for f in files} | ({p} if p.is_dir() else set()))
        out += files + folders
    else:
        out.append(p)
        if fmt is not None and fmt.name in POINT_CACHES:
            if faces is None:
                out.append(p.with_suffix(".obj"))
            side = p.with_name(p.name + ".json")
            if fmt.name == "pc2" and side.is_file():
                out.append(side)
    if isinstance(faces, (str, os.PathLike)):
        out.append(Path(faces))
    return out


def check_sequence_output(path, inputs=()) -> None:
    """Refuse an OBJ-sequence output (folder or pattern) that would replace or delete one of ``inputs``.

    A no-op for every other output.  :func:`save` does this check itself; a command calls it
    before any reading to fail early.  Details: :func:`meshseq.io.obj.check_sequence_output`.

    Raises
    ------
    UsageError
        The output would write into or over an input; ``path`` has an unknown extension.
    """
    if format_for(path, writing=True) is OBJ_SEQUENCE:
        obj.check_sequence_output(path, expand_inputs(inputs))


def expand_inputs(inputs) -> list:
    """``inputs`` with every OBJ-sequence spec (folder, glob, pattern) replaced by what it reads."""
    out = []
    for src in inputs or ():
        if src is None:
            continue
        if isinstance(src, (str, os.PathLike)):
            try:
                seq_spec = format_for(src) is OBJ_SEQUENCE
            except UsageError:
                seq_spec = False
            if seq_spec:
                out += files_read(src) or [Path(os.fspath(src))]
                continue
        out.append(src)
    return out
