"""meshseq: gradient-domain editing of deforming mesh sequences.

After Xu, Zhou, Yu, Tan, Peng and Guo, "Gradient Domain Editing of Deforming
Mesh Sequences", ACM SIGGRAPH 2007.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .core.errors import ConstraintError, FormatError, MeshseqError, SpecError, UsageError

if TYPE_CHECKING:  # imported on first use (numpy is slow to import; ``meshseq --version`` needs none of it)
    from .core.sequence import MeshSequence, MeshWarning, validate_mesh

__version__ = "0.1.0"

__all__ = [
    "MeshSequence",
    "MeshWarning",
    "MeshseqError",
    "FormatError",
    "SpecError",
    "ConstraintError",
    "UsageError",
    "validate_mesh",
    "load",
    "save",
    "edit",
    "__version__",
]


def load(path, faces=None, fps: float | None = None) -> MeshSequence:
    """Read a sequence; the format is chosen by the extension (see :mod:`meshseq.io`)."""
    from .io import load as _load

    return _load(path, faces=faces, fps=fps)


def save(seq: MeshSequence, path, **options) -> list:
    """Write a sequence atomically; the format is chosen by the extension (see :mod:`meshseq.io`).

    Returns the list of files written (``list[Path]``), as :func:`meshseq.io.save` does.
    """
    from .io import save as _save

    return _save(seq, path, **options)


def edit(seq: MeshSequence, spec, **options) -> MeshSequence:
    """Edit a whole sequence from an edit spec (path, dict or parsed spec); see :func:`meshseq.pipeline.edit`."""
    from .pipeline import edit as _edit

    return _edit(seq, spec, **options)


_SUBPACKAGES = ("advanced", "datasets", "deform", "geometry", "io", "linalg", "modes", "pipeline", "render", "rotations",
                "spacetime", "spec", "studio")


_FROM_SEQUENCE = ("MeshSequence", "MeshWarning", "validate_mesh")


def __getattr__(name: str):
    """Import subpackages on first use (``meshseq.datasets.load(...)`` without an explicit import),
    and the names of :mod:`meshseq.sequence`."""
    if name in _FROM_SEQUENCE:
        from .core import sequence

        value = getattr(sequence, name)
        globals()[name] = value
        return value
    if name in _SUBPACKAGES:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
