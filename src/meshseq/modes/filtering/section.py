"""The ``filter`` section's runner: the parsed section lowered onto :func:`.filter.filter_sequence`."""

from __future__ import annotations

from .._refs import check_names
from .filter import filter_sequence

__all__ = ["run"]


def run(seq, spec, handles, options, base_dir=None, progress=None):
    """The registered runner of the ``filter`` section."""
    f = spec.filter
    names = f.handles if f.handles is not None else list(handles)
    check_names(names, handles, "filter.handles")
    check_names(f.feet, handles, "filter.feet")
    for n in f.feet:
        if n not in names:
            names.append(n)
    return filter_sequence(seq, {n: handles[n] for n in names}, kind=f.kind, sigma=f.sigma, strength=f.strength,
                           parents=f.parents, feet=f.feet, detect=f.detect.model_dump(), filter_root=f.filter_root,
                           filter_rotations=f.filter_rotations, blend_frames=f.blend_frames, keep_spread=f.keep_spread,
                           options=options,
                           progress=progress)
