"""numba availability, in one place: every kernel module asks here whether its numba path runs.

numba is an optional extra; every numba kernel has a numpy path giving the same numbers.
``MESHSEQ_NO_NUMBA=1`` (read at call time) forces the numpy paths.
"""

from __future__ import annotations

import os

__all__ = ["HAVE_NUMBA", "nb", "use_numba"]

try:
    import numba as nb

    HAVE_NUMBA = True
except ImportError:  # numba is an optional extra
    nb = None
    HAVE_NUMBA = False


def use_numba() -> bool:
    """Whether the numba kernels run (numba importable and ``MESHSEQ_NO_NUMBA`` unset or 0)."""
    return HAVE_NUMBA and os.environ.get("MESHSEQ_NO_NUMBA", "0") in ("", "0")
