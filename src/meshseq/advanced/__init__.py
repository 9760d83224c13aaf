"""Compatibility alias of the old ``meshseq.advanced`` paths; the §4 modes live in :mod:`meshseq.modes`.

``meshseq.advanced.<module>`` is the module it became (the same module object, so patching one
patches the other): ``footprints`` = :mod:`meshseq.modes.footprints.detect`, ``planting``,
``terrain`` (under :mod:`meshseq.modes.footprints`), ``path`` = :mod:`meshseq.modes.path.edit`,
``curves``, ``mixing`` = :mod:`meshseq.modes.mixing.transfer`, ``filtering`` =
:mod:`meshseq.modes.filtering.filter`, ``morphing`` = :mod:`meshseq.modes.morphing.blend`,
``schema`` = :mod:`meshseq.modes.sections`, ``transforms``, ``signal``, ``_solve``;
``apply`` = :func:`meshseq.spec.run_sections`.  New code imports the new paths.  This package sits
with the CLI and the studio, above :mod:`meshseq.pipeline` (it imports the spec layer for ``apply``).
"""

import sys

from ..modes import _solve, sections as schema, signal, transforms
from ..modes._refs import load_sequence_ref
from ..modes.filtering import filter as filtering
from ..modes.footprints import detect as footprints, planting, terrain
from ..modes.footprints.locomotion import locomotion
from ..modes.mixing import transfer as mixing
from ..modes.morphing import blend as morphing
from ..modes.path import curves, edit as path
from ..spec.lowering import run_sections as apply

__all__ = ["apply", "locomotion", "load_sequence_ref"]

for _name, _mod in {"_solve": _solve, "schema": schema, "signal": signal, "transforms": transforms,
                    "filtering": filtering, "footprints": footprints, "planting": planting, "terrain": terrain,
                    "mixing": mixing, "morphing": morphing, "curves": curves, "path": path}.items():
    sys.modules[f"{__name__}.{_name}"] = _mod
