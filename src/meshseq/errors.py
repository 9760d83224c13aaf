"""Old import path of :mod:`meshseq.core.errors` (kept so ``import meshseq.errors`` goes on working).

The module object is the same one, so attributes read, set or patched here are the core module's.
"""

import sys

from .core import errors as _module

sys.modules[__name__] = _module
