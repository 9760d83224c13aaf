"""Offscreen rendering of mesh sequences (pyvista): frames, side-by-side comparisons, filmstrips, videos.

A fixed camera frames the bounding box of the whole sequence (+Y up) over a
ground grid at its lowest point, so motion is visible; one plotter is built
per call and its points are moved in place frame after frame.

>>> from meshseq import render                                     # doctest: +SKIP
>>> render.compare(original, edited, "before_after.mp4")           # doctest: +SKIP
>>> render.save_filmstrip(seq, "strip.png", frames=[0, 10, 20])    # doctest: +SKIP
"""

from .camera import CameraPose, fit_camera, parse_size, pick_frames, video_size
from .output import compare, filmstrip, render_to_file, save_filmstrip, save_image, save_video
from .scene import DEFAULT_SIZE, Renderer, offscreen_available, render_frames

__all__ = [
    "Renderer",
    "render_frames",
    "offscreen_available",
    "save_image",
    "save_filmstrip",
    "save_video",
    "compare",
    "render_to_file",
    "filmstrip",
    "CameraPose",
    "fit_camera",
    "pick_frames",
    "parse_size",
    "video_size",
    "DEFAULT_SIZE",
]
