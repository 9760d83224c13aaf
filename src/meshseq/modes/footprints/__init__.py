"""Footprint editing (paper §4.1): detection, planting on edited footprints and terrains.

Registers the ``footprints`` spec section; its runner (:func:`.locomotion.run`) also runs the
``path`` section, which joins it.  The functions below are imported on first use (:func:`.._registry.lazy_exports`):
a plain ``[[keyframes]]`` edit reads the section models only, not the modes' dependencies (scipy.ndimage,
the built-in datasets).
"""

from .._registry import lazy_exports, register_section
from ..sections import FootprintsSpec

__all__ = ["Footprint", "detect_all", "detect_footprints", "footprint_frames", "handle_trajectory", "still_intervals",
           "locomotion", "edit_footprints", "ground_height", "place_on_terrain", "plant", "make_terrain", "run"]

__getattr__ = lazy_exports(__name__, {
    ".detect": ("Footprint", "detect_all", "detect_footprints", "footprint_frames", "handle_trajectory", "still_intervals"),
    ".planting": ("edit_footprints", "ground_height", "place_on_terrain", "plant"),
    ".terrain": ("make_terrain",),
    ".locomotion": ("locomotion", ("_run_section", "run")),
})


def run(seq, spec, handles, options, base_dir=None, progress=None):
    """The registered runner of the ``footprints`` section (and of ``path``, which joins it)."""
    # imports .locomotion on first use and binds its function ``locomotion`` over the submodule attribute
    return __getattr__("_run_section")(seq, spec, handles, options, base_dir, progress)


register_section("footprints", FootprintsSpec, run)
