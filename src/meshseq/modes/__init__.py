"""The §4 editing modes of the paper, one package per mode, each lowered onto the spacetime Editor.

:mod:`.footprints` (footprint editing, terrains), :mod:`.path` (path editing), :mod:`.mixing`,
:mod:`.filtering` (deformation filtering), :mod:`.morphing`.  Shared pieces: :mod:`.transforms`
(rigid/similarity fits, rotations), :mod:`.signal` (1-D filters), :mod:`.sections` (the pydantic
models of the spec sections), :mod:`._solve` (the one seam to the Editor: keyframe targets ->
propagation) and :mod:`._refs` (sequences and files named in a section).

Each mode package registers its spec section (:mod:`._registry`): importing this package fills
:data:`SECTIONS`, which the spec layer (:mod:`meshseq.spec`) reads; it never names a mode.
``path`` and ``footprints`` combine (one runner: the path transform, footprint edits and terrain
placement, then one solve: the paper's Fig. 1); ``mixing``, ``filter`` and ``morph`` run alone.
"""

from . import footprints, path, mixing, filtering, morphing  # noqa: F401 -- registration order = section order
from ._registry import SECTIONS, Section, lazy_exports, register_section

# the runners' seam to the Editor (scipy.ndimage and the spacetime pipeline): imported on first use
__getattr__ = lazy_exports(__name__, {"._solve": ("editor_options", "solve_targets")})

__all__ = ["SECTIONS", "Section", "register_section", "solve_targets", "editor_options", "footprints", "path",
           "mixing", "filtering", "morphing"]
