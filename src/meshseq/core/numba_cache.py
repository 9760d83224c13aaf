"""Loading numba's cached kernels without numba's whole-context refresh (the command line's start-up).

numba's ``Cache.load_overload`` -- what the first call of a ``cache=True`` kernel runs -- first calls
``target_context.refresh()``: it imports ~70 numba modules (``numba.np.arraymath``, the random
generators, typed containers, ...) and builds ~1,000 typing templates, everything numba needs to
*compile* any function.  Loading compiled code from the cache needs none of it but the NRT (numba's
runtime: the symbols the cached object code links against).  In a fresh ``meshseq edit`` process that
refresh is 0.27 CPU-s (horse gallop x 420: of ~4 CPU-s), paid once per process, whatever the kernel.

:func:`request` (the command line calls it before any kernel runs: the process is its own) makes a
cache load initialise the NRT and load; anything else falls back to numba's own path: a cache miss (the
kernel is then compiled, and numba's compiler refreshes the context itself), any error, or a numba
without the internals this relies on.  Library users keep numba's behaviour: nothing here runs unless
asked.  This module does not import numba; :mod:`meshseq.core.jit` applies the request when it does.
"""

from __future__ import annotations

import sys

__all__ = ["request", "requested", "installed"]

_state = {"requested": False, "installed": False}


def request() -> bool:
    """Ask for light cache loads in this process; applied now if numba is imported, else when
    :mod:`meshseq.core.jit` imports it.  True when they are in place."""
    _state["requested"] = True
    if "numba" in sys.modules:
        return install()
    return False


def requested() -> bool:
    return _state["requested"]


def installed() -> bool:
    """Whether light cache loads are in place in this process."""
    return _state["installed"]


def install() -> bool:
    """Replace ``numba.core.caching.Cache.load_overload`` by the light load (idempotent).  False (numba's
    own load kept) when numba lacks what it relies on."""
    if _state["installed"]:
        return True
    try:
        from numba.core import caching
        from numba.core.runtime import nrt
    except ImportError:
        return False
    cache = getattr(caching, "Cache", None)
    full = getattr(cache, "load_overload", None)
    if (full is None or not hasattr(cache, "_load_overload") or not hasattr(cache, "_guard_against_spurious_io_errors")
            or not hasattr(getattr(nrt, "rtsys", None), "initialize")):
        return False

    def load_overload(self, sig, target_context):
        try:
            nrt.rtsys.initialize(target_context)  # the runtime symbols the cached code links against
            with self._guard_against_spurious_io_errors():
                data = self._load_overload(sig, target_context)
        except Exception:  # noqa: BLE001 -- anything unexpected: numba's own path decides
            data = None
        if data is None:  # a miss (or the above failed): numba's refresh, then its own load or a compile
            return full(self, sig, target_context)
        return data

    load_overload.__wrapped__ = full
    cache.load_overload = load_overload
    _state["installed"] = True
    return True
