"""Writing renders: a PNG of one frame, a filmstrip PNG, a GIF or MP4 video; all atomic."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..core._fileutil import atomic_path
from ..core.errors import UsageError
from .camera import pick_frames, video_size
from .scene import DEFAULT_SIZE, Renderer, _as_list

__all__ = ["save_image", "save_filmstrip", "save_video", "compare", "render_to_file", "filmstrip",
           "FILMSTRIP_GAP", "VIDEO_EXTENSIONS", "IMAGE_EXTENSIONS"]

#: pixels of separator between the tiles of a filmstrip
FILMSTRIP_GAP = 4
FILMSTRIP_GAP_COLOR = (200, 200, 200)
#: default number of frames in a filmstrip PNG
FILMSTRIP_FRAMES = 5
VIDEO_EXTENSIONS = (".gif", ".mp4")
IMAGE_EXTENSIONS = (".png",)


def _ext(path) -> str:
    ext = Path(path).suffix.lower()
    if ext not in VIDEO_EXTENSIONS + IMAGE_EXTENSIONS:
        raise UsageError(f"{path}: expected an output ending in .png, .gif or .mp4, got {ext or 'no extension'!r}")
    return ext


def _write_png(path, image: np.ndarray) -> Path:
    import imageio.v3 as iio

    path = Path(path)
    with atomic_path(path) as tmp:
        iio.imwrite(tmp, image, extension=".png")
    return path


def filmstrip(tiles: Sequence[Sequence[np.ndarray]], gap: int = FILMSTRIP_GAP) -> np.ndarray:
    """Lay out tiles ``tiles[row][col]`` (each ``(H, W, 3)``) in a grid with grey separators.

    Returns
    -------
    (rows H + (rows-1) gap, cols W + (cols-1) gap, 3) uint8
    """
    rows = len(tiles)
    cols = len(tiles[0])
    h, w = tiles[0][0].shape[:2]
    out = np.empty((rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), np.uint8)
    out[:] = FILMSTRIP_GAP_COLOR
    for r, row in enumerate(tiles):
        for c, tile in enumerate(row):
            y, x = r * (h + gap), c * (w + gap)
            out[y:y + h, x:x + w] = tile
    return out


def save_image(seqs, path, frame: int = 0, size=DEFAULT_SIZE, labels=None, **options) -> Path:
    """Write one frame as a PNG; several sequences are side by side (width ``k W``).

    Parameters
    ----------
    seqs : MeshSequence or sequence of MeshSequence
    path : path-like
        ``.png``, replaced atomically.
    frame : int
    size : (int, int)
        One panel's width and height.
    labels : sequence of str, optional
    **options
        Passed to :class:`~meshseq.render.Renderer`.
    """
    with Renderer(seqs, size=size, labels=labels, **options) as r:
        img = r.render(frame)
    return _write_png(path, img)


def save_filmstrip(seqs, path, frames: Sequence[int], size=DEFAULT_SIZE, labels=None,
                   progress: Callable[[int], None] | None = None, **options) -> Path:
    """Write a filmstrip PNG: one row per sequence, one column per frame.

    Parameters
    ----------
    seqs : MeshSequence or sequence of MeshSequence
        Rows from top to bottom (the original above the edited one).
    path : path-like
        ``.png``, replaced atomically.
    frames : sequence of int
        Columns, left to right.
    size : (int, int)
        One tile's width and height; the strip is
        ``(k H + (k-1) gap, n W + (n-1) gap, 3)`` with ``gap =`` :data:`FILMSTRIP_GAP`.
    labels : sequence of str, optional
        Written on each row's first tile.
    progress : callable, optional
        Called with ``1`` after each frame.
    """
    seqs = _as_list(seqs)
    frames = list(frames)
    if not frames:
        raise UsageError("filmstrip: expected at least one frame, got none")
    rows = [[] for _ in seqs]
    with Renderer(seqs, size=size, labels=labels, **options) as r:
        for c, k in enumerate(frames):
            img = r.render(k, show_labels=(c == 0))
            for j, panel in enumerate(r.panels(img)):
                rows[j].append(panel)
            if progress is not None:
                progress(1)
    return _write_png(path, filmstrip(rows))


def save_video(seqs, path, frames: Sequence[int] | None = None, size=DEFAULT_SIZE, labels=None,
               fps: float | None = None, progress: Callable[[int], None] | None = None, **options) -> Path:
    """Write a GIF or MP4 of a sequence (several side by side), one video frame per sequence frame.

    Parameters
    ----------
    seqs : MeshSequence or sequence of MeshSequence
    path : path-like
        ``.gif`` (imageio + Pillow) or ``.mp4`` (imageio-ffmpeg, H.264), replaced atomically.
    frames : sequence of int, optional
        Default: all frames.
    size : (int, int)
        One panel's width and height.  For MP4 both are rounded to multiples
        of 16 (:func:`~meshseq.render.camera.video_size`), as encoders need.
    labels : sequence of str, optional
    fps : float, optional
        Playback rate; default the first sequence's ``fps``.
    progress : callable, optional
        Called with ``1`` after each frame.
    """
    import imageio.v2 as iio2

    seqs = _as_list(seqs)
    ext = _ext(path)
    if ext not in VIDEO_EXTENSIONS:
        raise UsageError(f"{path}: expected a video ending in .gif or .mp4, got {ext!r}")
    fps = float(seqs[0].fps if fps is None else fps)
    if not np.isfinite(fps) or fps <= 0:
        raise UsageError(f"--fps: expected a positive number, got {fps!r}")
    if ext == ".mp4":
        rounded = video_size(size)
        if tuple(rounded) != (int(size[0]), int(size[1])):
            warnings.warn(f"{path}: panel size {size[0]}x{size[1]} rounded up to {rounded[0]}x{rounded[1]} "
                          "(MP4 frame sides must be multiples of 16)", stacklevel=2)
        size = rounded
    frames = list(range(seqs[0].n_frames)) if frames is None else list(frames)
    if not frames:
        raise UsageError("video: expected at least one frame, got none")
    path = Path(path)
    with Renderer(seqs, size=size, labels=labels, **options) as r, atomic_path(path) as tmp:
        if ext == ".gif":
            # GIF delays are whole centiseconds; Pillow takes milliseconds
            writer = iio2.get_writer(tmp, format="GIF", mode="I", duration=1000.0 / fps, loop=0)
        else:
            writer = iio2.get_writer(tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                     quality=7, pixelformat="yuv420p", macro_block_size=16,
                                     ffmpeg_log_level="error")
        try:
            for k in frames:
                writer.append_data(r.render(k))
                if progress is not None:
                    progress(1)
        finally:
            writer.close()
    return path


def render_to_file(seqs, path, frames: Sequence[int] | None = None, size=DEFAULT_SIZE, labels=None,
                   fps: float | None = None, progress: Callable[[int], None] | None = None, **options) -> Path:
    """Render to a file chosen by extension.

    ``.png``: one frame if ``frames`` has one entry, else a filmstrip of
    ``frames`` (default :data:`FILMSTRIP_FRAMES` spread over the sequence).
    ``.gif`` / ``.mp4``: a video of ``frames`` (default all).
    """
    seqs = _as_list(seqs)
    ext = _ext(path)
    if ext == ".png":
        if frames is None:
            frames = pick_frames(seqs[0].n_frames, count=FILMSTRIP_FRAMES)
        frames = list(frames)
        if len(frames) == 1:
            return save_image(seqs, path, frames[0], size=size, labels=labels, **options)
        return save_filmstrip(seqs, path, frames, size=size, labels=labels, progress=progress, **options)
    return save_video(seqs, path, frames, size=size, labels=labels, fps=fps, progress=progress, **options)


def compare(original, edited, path, frames: Sequence[int] | None = None, size=DEFAULT_SIZE,
            labels: Sequence[str] = ("original", "edited"), fps: float | None = None,
            progress: Callable[[int], None] | None = None, **options) -> Path:
    """Before/after render of two sequences with one shared camera.

    A ``.gif``/``.mp4`` shows them side by side (width ``2 W``); a ``.png``
    is one side-by-side frame when ``frames`` has one entry, else a filmstrip
    with the original row above the edited row.

    Parameters
    ----------
    original, edited : MeshSequence
        Same number of frames.
    path : path-like
        ``.png``, ``.gif`` or ``.mp4``.
    frames, size, fps, progress
        As in :func:`render_to_file`.
    labels : (str, str)

    Raises
    ------
    UsageError
        Different numbers of frames, a bad extension.
    """
    return render_to_file([original, edited], path, frames=frames, size=size, labels=labels, fps=fps,
                          progress=progress, **options)
