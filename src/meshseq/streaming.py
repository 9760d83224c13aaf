"""Sequences too big to hold: frames read on demand, and writers that append chunks of frames.

This module gathers what lives in two layers: the lazy sequence itself (:mod:`meshseq.core.lazy`:
:class:`LazySequence`, :class:`ArrayFrames`, :func:`as_frames`) and what knows the file formats
(:mod:`meshseq.io.stream`: :func:`open_sequence`, :func:`open_writer`, :func:`stream_copy`).
Details: ``docs/scale.md``.

>>> import numpy as np, meshseq
>>> seq = meshseq.datasets.load("twist_bar", frames=8)
>>> lazy = LazySequence(ArrayFrames(seq.vertices.astype(np.float32)), seq.faces, fps=seq.fps)
>>> lazy.n_frames, lazy.read(2, 5).shape, lazy.read(2, 5).dtype
(8, (3, 834, 3), dtype('float32'))
"""

from __future__ import annotations

from .core.lazy import (
    CHUNK_BYTES,
    DEFAULT_CHUNK_FRAMES,
    ArrayFrames,
    FrameSource,
    LazySequence,
    as_frames,
    chunk_frames_for,
)
from .io._common import AppendingWriter
from .io.stream import STREAM_FORMATS, open_sequence, open_writer, stream_copy

__all__ = [
    "FrameSource",
    "ArrayFrames",
    "LazySequence",
    "as_frames",
    "open_sequence",
    "open_writer",
    "stream_copy",
    "DEFAULT_CHUNK_FRAMES",
    "CHUNK_BYTES",
    "chunk_frames_for",
    "AppendingWriter",
    "STREAM_FORMATS",
]
