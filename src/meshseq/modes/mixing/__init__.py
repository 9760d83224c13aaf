"""Motion mixing (paper §4.3): handles of a source sequence drive handles of the edited one.

Registers the ``mixing`` spec section (runs alone).  The functions are imported on first use
(:func:`.._registry.lazy_exports`).
"""

from .._registry import lazy_exports, register_section
from ..sections import MixingSpec

__all__ = ["align_trajectory", "mix", "mixing_targets", "resample_trajectory", "run"]

__getattr__ = lazy_exports(__name__, {".transfer": ("align_trajectory", "mix", "mixing_targets", "resample_trajectory"), ".section": (("_run_section", "run"),)})


def run(seq, spec, handles, options=None, base_dir=None, progress=None):
    """The registered runner of the ``mixing`` section (:func:`.section.run`, imported on first use)."""
    return __getattr__("_run_section")(seq, spec, handles, options, base_dir, progress)


register_section("mixing", MixingSpec, run, alone=True)
