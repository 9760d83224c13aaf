"""The process's memory allocator, for long streamed runs (issue 13; docs/scale.md, "the allocator")."""

from __future__ import annotations

import ctypes
import os
import platform

__all__ = ["MALLOC_ARENAS", "limit_malloc_arenas"]

#: glibc arenas a streamed edit lets its process make (``MALLOC_ARENA_MAX``); see :func:`limit_malloc_arenas`
MALLOC_ARENAS = 2
_M_ARENA_MAX = -8  # mallopt parameter number in glibc's malloc.h


def limit_malloc_arenas(n: int = MALLOC_ARENAS) -> bool:
    """Cap the glibc malloc arenas of this process at ``n`` (``mallopt(M_ARENA_MAX, n)``), unless
    ``MALLOC_ARENA_MAX`` is set in the environment (the user's choice wins).  True when the cap was set.

    Why: a streamed edit's threads (zarr's decoder pool, numba's workers) each get an arena of their
    own by default (up to 8 per core); freed chunk-sized blocks stay in them, and the peak resident
    memory then wanders from run to run and grows with the length of the run (docs/scale.md,
    "the allocator").  glibc fixes its arena limit only once 8 arenas exist, so a cap set here, before
    the edit reads anything, stops new arenas even though threads started at import time have theirs.
    Not glibc (macOS, Windows, musl): nothing is done, False."""
    if os.environ.get("MALLOC_ARENA_MAX"):
        return False
    if platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL(None)
        return bool(libc.mallopt(ctypes.c_int(_M_ARENA_MAX), ctypes.c_int(int(n))))
    except (OSError, AttributeError):
        return False
