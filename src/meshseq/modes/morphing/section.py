"""The ``morph`` section's runner: references read, then :func:`.blend.morph`."""

from __future__ import annotations

import numpy as np

from ...core.errors import SpecError
from ...correspond import SurfaceMap
from .._refs import check_names, load_sequence_ref, resolve
from .blend import morph, read_correspondence

__all__ = ["run"]


def run(seq, spec, handles, options=None, base_dir=None, progress=None):
    """The registered runner of the ``morph`` section (it reconstructs itself: no Editor options)."""
    m = spec.morph
    tgt = load_sequence_ref(m.target, base_dir, key="morph.target")
    corr = read_correspondence(resolve(m.correspondence, base_dir), seq.n_vertices) if m.correspondence else None
    if m.surface_map and m.correspondence:
        raise SpecError("expected surface_map or correspondence, not both", key="morph.surface_map")
    smap = SurfaceMap.load(resolve(m.surface_map, base_dir)) if m.surface_map else None
    check_names(m.feet, handles, "morph.feet")
    cons = []
    for i, c in enumerate(m.constraints):
        if c.handle not in handles:
            raise SpecError(f"unknown handle {c.handle!r}", key=f"morph.constraints[{i}].handle")
        cons.append((handles[c.handle], c.frames))
    align = m.align if isinstance(m.align, str) else np.asarray(m.align, float)
    return morph(seq, tgt, m.source_interval, m.target_interval, m.frames, align, corr,
                 {n: handles[n] for n in m.feet}, m.detect.model_dump(), cons, m.laplacian,
                 surface_map=smap, time_pairs=m.time_pairs, blend=m.blend)
