"""Footprint editing (paper §4.1): detection, planting on edited footprints and terrains.

Registers the ``footprints`` spec section; its runner (:func:`.locomotion.run`) also runs the
``path`` section, which joins it.
"""

from .._registry import register_section
from ..sections import FootprintsSpec
from .detect import Footprint, detect_all, detect_footprints, footprint_frames, handle_trajectory, still_intervals
from .planting import edit_footprints, ground_height, place_on_terrain, plant
from .terrain import make_terrain


def run(seq, spec, handles, options, base_dir=None, progress=None):
    """The registered runner of the ``footprints`` section (and of ``path``, which joins it)."""
    return locomotion_run(seq, spec, handles, options, base_dir, progress)


register_section("footprints", FootprintsSpec, run)  # before .locomotion imports (and registers) path

from .locomotion import locomotion, run as locomotion_run  # noqa: E402 -- after the registration above

__all__ = ["Footprint", "detect_all", "detect_footprints", "footprint_frames", "handle_trajectory", "still_intervals",
           "locomotion", "edit_footprints", "ground_height", "place_on_terrain", "plant", "make_terrain", "run"]
