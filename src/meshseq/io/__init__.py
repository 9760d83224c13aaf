"""Reading and writing mesh sequences; the format is chosen by the extension.

>>> import meshseq
>>> seq = meshseq.load("walk/")                          # doctest: +SKIP
>>> seq = meshseq.load("crane.pc2")                      # faces from crane.obj beside it  # doctest: +SKIP
>>> meshseq.save(seq, "out/frame_%04d.obj")              # doctest: +SKIP

============================  ==========================================  =======
path                          format                                      module
============================  ==========================================  =======
folder, ``*.obj`` glob,       OBJ sequence (one file per frame)           obj
``frame_%04d.obj``
``.obj`` ``.off`` ``.ply``    one mesh = one frame                        obj/off/ply
``.pc2`` ``.mdd``             point caches (+ faces from an OBJ)          pointcache
``.npz``                      native: vertices, faces, fps, name, groups  npz
``.usd`` ``.usda`` ``.usdc``  USD mesh with time-sampled points           usd
``.gltf`` ``.glb``            glTF 2.0, one morph target per frame        gltf
``.abc``                      Alembic PolyMesh                            alembic
``.zarr`` (a folder)          zarr v3 store, chunks of frames, lazy       zarr_store
============================  ==========================================  =======

Every reader ends in :func:`meshseq.sequence.validate_mesh` (with warnings);
every writer goes through :func:`meshseq._fileutil.atomic_path` /
``atomic_dir``.  Details and precision per format: ``docs/formats.md``.
"""

from __future__ import annotations

import contextlib
import importlib
import inspect
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core._fileutil import transaction
from ..core.errors import FormatError, UsageError
from ..core.sequence import MeshSequence

__all__ = [
    "load",
    "save",
    "Format",
    "FORMATS",
    "supported_extensions",
    "format_for",
    "files_read",
    "check_sequence_output",
]

#: formats whose faces come from elsewhere (``faces=`` or the OBJ of the same stem beside the file)
_POINT_CACHES = ("pc2", "mdd")


@dataclass(frozen=True)
class Format:
    """One file format: its extensions and where its reader and writer live (imported on use)."""

    name: str
    extensions: tuple[str, ...]
    reader: str
    writer: str
    description: str

    def _get(self, spec: str):
        mod, func = spec.split(":")
        return getattr(importlib.import_module(f"{__name__}.{mod}"), func)

    def read_func(self):
        return self._get(self.reader)

    def write_func(self):
        return self._get(self.writer)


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
_OBJ_SEQUENCE = Format(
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
    from .obj import is_pattern, is_printf

    s = os.fspath(path)
    if _ext(s.rstrip("/" + os.sep)) == ".zarr":  # a zarr store is a folder
        return next(f for f in FORMATS if f.name == "zarr")
    folder_like = s.endswith(("/", os.sep)) or Path(s).is_dir()
    if writing:
        pattern = is_printf(s)  # writing knows printf patterns only: "take[1].obj" is one file
    else:
        pattern = is_pattern(s) and not Path(s).is_file()  # an existing "take[1].obj" is a file
    if pattern or folder_like or (writing and _ext(s) == ""):
        return _OBJ_SEQUENCE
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
    from .obj import sequence_files

    s = os.fspath(path)
    p = Path(s)
    try:
        fmt = format_for(s)
    except UsageError:
        fmt = None  # an unknown extension: reading will say so
    out: list[Path] = []
    if fmt is _OBJ_SEQUENCE:
        try:
            files = sequence_files(s)
        except FormatError:
            files = []  # the read itself reports it
        folders = sorted({f.parent for f in files} | ({p} if p.is_dir() else set()))
        out += files + folders
    else:
        out.append(p)
        if fmt is not None and fmt.name in _POINT_CACHES:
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
    if format_for(path, writing=True) is _OBJ_SEQUENCE:
        from .obj import check_sequence_output as _check

        _check(path, _expand_inputs(inputs))


def _expand_inputs(inputs) -> list:
    """``inputs`` with every OBJ-sequence spec (folder, glob, pattern) replaced by what it reads."""
    out = []
    for src in inputs or ():
        if src is None:
            continue
        if isinstance(src, (str, os.PathLike)):
            try:
                seq_spec = format_for(src) is _OBJ_SEQUENCE
            except UsageError:
                seq_spec = False
            if seq_spec:
                out += files_read(src) or [Path(os.fspath(src))]
                continue
        out.append(src)
    return out


def _check_options(func, options: dict, path, fixed: tuple[str, ...]) -> None:
    params = inspect.signature(func).parameters
    allowed = [p for p in params if p not in fixed and params[p].kind is not inspect.Parameter.VAR_KEYWORD]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise UsageError(
            f"{path}: unknown option(s) {', '.join(unknown)} for this format; expected {', '.join(allowed) or 'none'}"
        )


def load(path, faces=None, fps: float | None = None, **options) -> MeshSequence:
    """Read a mesh sequence; the format is chosen by the extension.

    Parameters
    ----------
    path : str or Path
        A file, a folder of ``.obj`` files, a glob (``frames/*.obj``) or a
        printf pattern (``frame_%04d.obj``).
    faces : None, str, Path, (m, 3) array_like or MeshSequence
        Triangles for point caches (PC2, MDD); default: the OBJ of the same
        stem beside the cache.
    fps : float, optional
        Frames per second, overriding what the file says (default 30 where it
        says nothing).
    **options
        Format options: ``prim=`` (USD), ``local=`` (USD, Alembic).

    Returns
    -------
    MeshSequence

    Raises
    ------
    UsageError
        Unknown extension or option, bad ``fps``, missing optional dependency.
    FormatError
        The file is missing, malformed or inconsistent.
    """
    if fps is not None:
        try:
            ok = np.isfinite(float(fps)) and float(fps) > 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise UsageError(f"fps: expected a positive number, got {fps!r}")
        fps = float(fps)
    s = os.fspath(path)
    fmt = format_for(s)
    if fmt is not _OBJ_SEQUENCE and fmt.name != "zarr" and not Path(s).is_file():
        raise FormatError(s, "no such file" if not Path(s).exists() else "expected a file, got a folder")
    func = fmt.read_func()
    _check_options(func, options, s, ("path", "spec", "faces", "fps"))
    with _native_errors(s, "reading"):
        return func(s, faces=faces, fps=fps, **options)


def save(seq: MeshSequence, path, **options) -> list[Path]:
    """Write a sequence atomically; the format is chosen by the extension.

    Parameters
    ----------
    seq : MeshSequence
    path : str or Path
        A file; for OBJ sequences a folder or a printf pattern
        (``out/frame_%04d.obj``).
    **options
        ``overwrite=True`` (False: UsageError if a target exists),
        ``inputs=()`` (paths never to write over; an OBJ-sequence output
        never replaces or deletes them either; a folder, glob or pattern
        stands for the files it reads, see :func:`files_read`),
        ``overwrite_hint="pass overwrite=True"`` (how the caller allows
        replacing, for that UsageError: the command line says ``use --force``),
        and per format:
        ``precision`` (OBJ/OFF), ``start`` (OBJ sequence), ``ascii``/``float32``
        (PLY), ``write_obj`` (PC2/MDD), ``sidecar`` (PC2), ``compressed`` (NPZ),
        ``binary`` (glTF: .gltf with an embedded buffer or not).

    Returns
    -------
    list of Path
        The files written.
    """
    lazy = getattr(seq, "is_lazy", False)
    if not isinstance(seq, MeshSequence) and not lazy:
        raise UsageError(f"save: expected a MeshSequence, got {type(seq).__name__}")
    s = os.fspath(path)
    fmt = format_for(s, writing=True)
    func = fmt.write_func()
    _check_options(func, options, s, ("seq", "path"))
    if options.get("inputs"):
        options["inputs"] = _expand_inputs(options["inputs"])
    if lazy:  # frames read on demand: formats with an appending writer stream them (meshseq.streaming)
        from ..streaming import STREAM_FORMATS, stream_copy

        if fmt.name in STREAM_FORMATS:
            with transaction(), _native_errors(s, "writing"):  # the writers refuse NaN / inf chunk by chunk
                return stream_copy(seq, s, **options)
        seq = seq.to_memory()
    bad = ~np.isfinite(seq.vertices)
    if bad.any():  # the arrays were validated at construction, but they can be changed in place
        t, i, _ = np.argwhere(bad)[0]
        raise UsageError(f"{s}: refusing to write NaN or inf (frame {t}, vertex {i} of {seq.name or 'the sequence'})")
    with transaction(), _native_errors(s, "writing"):  # a .pc2 and its .obj: both or neither
        return func(seq, s, **options)


@contextlib.contextmanager
def _native_errors(path: str, verb: str):
    """A C++ library's exception (USD's ``Tf.ErrorException``, Alembic's) as one FormatError line."""
    try:
        yield
    except RuntimeError as e:
        if type(e).__module__.split(".")[0] in ("meshseq", "builtins"):
            raise
        text = " ".join(str(e).split())
        for known in ("File too large", "No space left on device", "Permission denied", "Read-only file system"):
            if known in text:
                text = known
                break
        raise FormatError(path, f"{verb} failed in {type(e).__module__.split('.')[0]}: "
                                f"{text[:160] or type(e).__name__}") from None
