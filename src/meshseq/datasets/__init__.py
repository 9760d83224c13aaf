"""Built-in procedural deforming mesh sequences: no download, deterministic, numpy + scipy only.

========== ============================================== ===========================
name       what                                           default size
========== ============================================== ===========================
twist_bar  box bar twisting about its long axis (Fig. 3)  834 v / 1664 f, 20 frames
cloth      flag on a pole, travelling waves, wrinkles     2601 v / 5000 f, 87 frames
walker     skinned 2/4/6-legged creature, planted feet    6774 v / 13544 f, 160 frames
========== ============================================== ===========================

Examples
--------
>>> from meshseq import datasets
>>> datasets.names()
['cloth', 'twist_bar', 'walker']
>>> datasets.load("twist_bar", frames=5).n_frames
5
"""

from __future__ import annotations

from ._registry import load, names, params
from .cloth import cloth
from .twist_bar import twist_bar
from .walker import walker, walker_leg_names, walker_stance

__all__ = ["load", "names", "params", "twist_bar", "cloth", "walker", "walker_stance", "walker_leg_names"]
