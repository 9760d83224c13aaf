"""Deformation transfer / morphing (paper §4.5): blended Laplacian coordinates of two sequences.

Registers the ``morph`` spec section (runs alone).  The functions are imported on first use
(:func:`.._registry.lazy_exports`).
"""

from .._registry import lazy_exports, register_section
from ..sections import MorphSpec

__all__ = ["MorphSolver", "blend_frame", "blend_weights", "check_compatible", "morph", "read_correspondence",
           "sample_at", "sample_frames", "time_warp", "run"]

__getattr__ = lazy_exports(__name__, {".blend": ("MorphSolver", "blend_frame", "blend_weights", "check_compatible", "morph",
                                                 "read_correspondence", "sample_at", "sample_frames", "time_warp"), ".section": (("_run_section", "run"),)})


def run(seq, spec, handles, options=None, base_dir=None, progress=None):
    """The registered runner of the ``morphing`` section (:func:`.section.run`, imported on first use)."""
    return __getattr__("_run_section")(seq, spec, handles, options, base_dir, progress)


register_section("morph", MorphSpec, run, alone=True)
