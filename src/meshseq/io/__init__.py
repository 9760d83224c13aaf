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

import os
from pathlib import Path

import numpy as np

from ..core._fileutil import transaction
from ..core.errors import UsageError
from ..core.sequence import MeshSequence
from ._common import native_errors
from ._formats import FORMATS, Format, check_sequence_output, expand_inputs, files_read, format_for, supported_extensions
from ._load import check_options, load, writer
from ._input import load_input
from .stream import STREAM_FORMATS, stream_copy

__all__ = [
    "load",
    "save",
    "Format",
    "FORMATS",
    "supported_extensions",
    "format_for",
    "files_read",
    "check_sequence_output",
    "read_control_mesh",
    "load_input",
]


def read_control_mesh(source):
    """A control mesh as ``(Vc, Fc)`` arrays: a path is read (its frame 0), a ``(Vc, Fc)`` pair is returned as
    given (``meshseq.deform`` validates it).  What the Editor and the spec's ``solver.control_mesh`` go through."""
    if isinstance(source, (str, os.PathLike)):
        seq = load(source)
        return seq.vertices[0], seq.faces
    return source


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
    func = writer(fmt)
    check_options(func, options, s, ("seq", "path"))
    if options.get("inputs"):
        options["inputs"] = expand_inputs(options["inputs"])
    if lazy:  # frames read on demand: formats with an appending writer stream them (meshseq.streaming)
        if fmt.name in STREAM_FORMATS:
            with transaction(), native_errors(s, "writing"):  # the writers refuse NaN / inf chunk by chunk
                return stream_copy(seq, s, **options)
        seq = seq.to_memory()
    bad = ~np.isfinite(seq.vertices)
    if bad.any():  # the arrays were validated at construction, but they can be changed in place
        t, i, _ = np.argwhere(bad)[0]
        raise UsageError(f"{s}: refusing to write NaN or inf (frame {t}, vertex {i} of {seq.name or 'the sequence'})")
    with transaction(), native_errors(s, "writing"):  # a .pc2 and its .obj: both or neither
        return func(seq, s, **options)
