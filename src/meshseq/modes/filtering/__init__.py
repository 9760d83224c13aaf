"""Deformation filtering (paper §4.4): cartoon / Gaussian filters of the handles' motion in a hierarchy.

Registers the ``filter`` spec section (runs alone).  The functions are imported on first use
(:func:`.._registry.lazy_exports`).
"""

from .._registry import lazy_exports, register_section
from ..sections import FilterSpec

__all__ = ["filter_sequence", "filter_trajectories", "hierarchy_order", "root_trajectory", "to_parent_frames",
           "to_world", "run"]

__getattr__ = lazy_exports(__name__, {".filter": ("filter_sequence", "filter_trajectories", "hierarchy_order",
                                                  "root_trajectory", "to_parent_frames", "to_world"), ".section": (("_run_section", "run"),)})


def run(seq, spec, handles, options=None, base_dir=None, progress=None):
    """The registered runner of the ``filter`` section (:func:`.section.run`, imported on first use)."""
    return __getattr__("_run_section")(seq, spec, handles, options, base_dir, progress)


register_section("filter", FilterSpec, run, alone=True)
