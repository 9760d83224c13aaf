"""Old import path of :mod:`meshseq.core.interop` (kept so ``import meshseq.interop`` goes on working).

The module object is the same one, so attributes read, set or patched here are the core module's.
"""

import sys

from .core import interop as _module

sys.modules[__name__] = _module
