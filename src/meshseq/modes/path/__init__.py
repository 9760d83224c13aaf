"""Path editing (paper §4.2): a new ground path for the whole motion, footprints carried along.

Registers the ``path`` spec section; it joins ``footprints`` (one pipeline, that section's runner).
"""

from .._registry import register_section
from ..sections import PathSpec
from .curves import GroundPath, frame_transforms, read_points
from .edit import PathTransform, edit_path, fit_original_path, transform_along_path, transform_footprints

__all__ = ["GroundPath", "frame_transforms", "read_points", "PathTransform", "edit_path", "fit_original_path",
           "transform_along_path", "transform_footprints"]

register_section("path", PathSpec, joins="footprints")
