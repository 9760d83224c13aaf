"""numba availability, in one place: every kernel module asks here whether its numba path runs.

numba is an optional extra; every numba kernel has a numpy path giving the same numbers.
``MESHSEQ_NO_NUMBA=1`` (read at call time) forces the numpy paths.
"""

from __future__ import annotations

import os
import sys

__all__ = ["HAVE_NUMBA", "nb", "use_numba"]


def _import_numba():
    """``import numba``, without numba importing ``coverage`` when no coverage run is under way.

    numba imports ``coverage`` (when installed) only to tell a running coverage session which lines of
    jitted code it compiled; that import is ~50 ms CPU of every command's start-up (a fifth of numba's own
    import, in a venv with the test extras).  A coverage run (``coverage run``, pytest-cov) imports coverage
    before meshseq, so numba still finds it then; otherwise it is hidden during numba's import only.
    """
    hide = "coverage" not in sys.modules
    if hide:
        sys.modules["coverage"] = None  # ``import coverage`` raises ImportError, which numba expects
    try:
        import numba
    finally:
        if hide and sys.modules.get("coverage", 0) is None:
            del sys.modules["coverage"]
    return numba


try:
    nb = _import_numba()
    HAVE_NUMBA = True
except ImportError:  # numba is an optional extra
    nb = None
    HAVE_NUMBA = False
else:
    from . import numba_cache

    if numba_cache.requested():  # the command line asked before numba was imported
        numba_cache.install()


def use_numba() -> bool:
    """Whether the numba kernels run (numba importable and ``MESHSEQ_NO_NUMBA`` unset or 0)."""
    return HAVE_NUMBA and os.environ.get("MESHSEQ_NO_NUMBA", "0") in ("", "0")
