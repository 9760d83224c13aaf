"""Path editing (paper §4.2): a new ground path for the whole motion, footprints carried along.

Registers the ``path`` spec section; it joins ``footprints`` (one pipeline, that section's runner).
The functions below are imported on first use (:func:`.._registry.lazy_exports`).
"""

from .._registry import lazy_exports, register_section
from ..sections import PathSpec

__all__ = ["GroundPath", "frame_transforms", "read_points", "PathTransform", "edit_path", "fit_original_path",
           "transform_along_path", "transform_footprints"]

__getattr__ = lazy_exports(__name__, {
    ".curves": ("GroundPath", "frame_transforms", "read_points"),
    ".edit": ("PathTransform", "edit_path", "fit_original_path", "transform_along_path", "transform_footprints"),
})

register_section("path", PathSpec, joins="footprints")
