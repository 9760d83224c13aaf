"""Old import path of :mod:`meshseq.core.sequence` (kept so ``import meshseq.sequence`` goes on working).

The module object is the same one, so attributes read, set or patched here are the core module's.
"""

import sys

from .core import sequence as _module

sys.modules[__name__] = _module
