"""Deformation filtering (paper §4.4): cartoon / Gaussian filters of the handles' motion in a hierarchy.

Registers the ``filter`` spec section (runs alone).  The functions are imported on first use
(:func:`.._registry.lazy_exports`).
"""

from .._registry import lazy_exports, register_section
from ..sections import FilterSpec

__all__ = ["filter_sequence", "filter_trajectories", "hierarchy_order", "root_trajectory", "to_parent_frames",
           "to_world", "run"]

__getattr__ = lazy_exports(__name__, {".filter": ("filter_sequence", "filter_trajectories", "hierarchy_order",
                                                  "root_trajectory", "to_parent_frames", "to_world")})


def run(seq, spec, handles, options, base_dir=None, progress=None):
    """The registered runner of the ``filter`` section."""
    from .._refs import check_names
    from .filter import filter_sequence

    f = spec.filter
    names = f.handles if f.handles is not None else list(handles)
    check_names(names, handles, "filter.handles")
    check_names(f.feet, handles, "filter.feet")
    for n in f.feet:
        if n not in names:
            names.append(n)
    return filter_sequence(seq, {n: handles[n] for n in names}, kind=f.kind, sigma=f.sigma, strength=f.strength,
                           parents=f.parents, feet=f.feet, detect=f.detect.model_dump(), filter_root=f.filter_root,
                           filter_rotations=f.filter_rotations, blend_frames=f.blend_frames, options=options,
                           progress=progress)


register_section("filter", FilterSpec, run, alone=True)
