"""Correspondence between meshes of different connectivity (paper §4.5's compatible remeshing).

- :mod:`.markers`: marker files (named source/target vertex pairs, TOML or JSON);
- :mod:`.closest`: exact closest points on a triangle mesh;
- :mod:`.register`: marker-guided non-rigid registration (deformation transfer's correspondence step);
- :mod:`.untangle`: fold repair of a map (tangential smoothing of the folded groups on the target);
- :mod:`.surface_map`: :class:`SurfaceMap` (triangle + barycentric coordinates per source vertex),
  :func:`correspond` (markers → map), :func:`resample` (a target sequence on the source connectivity).
"""

from .markers import Markers, read_markers, write_markers
from .surface_map import SurfaceMap, correspond, count_folds, resample

__all__ = ["Markers", "read_markers", "write_markers", "SurfaceMap", "correspond", "count_folds", "resample"]
