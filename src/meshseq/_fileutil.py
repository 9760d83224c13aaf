"""Old import path of :mod:`meshseq.core._fileutil` (kept so ``import meshseq._fileutil`` goes on working).

The module object is the same one, so attributes read, set or patched here are the core module's.
"""

import sys

from .core import _fileutil as _module

sys.modules[__name__] = _module
