"""meshseq.core.numba_cache: cached kernels load without numba's context refresh, and fall back to numba's
own path on a miss or an error (issue 15: the command line's start-up)."""

from __future__ import annotations

import importlib
import sys
import textwrap

import numpy as np
import pytest

numba = pytest.importorskip("numba")

from meshseq.core import numba_cache  # noqa: E402


@pytest.fixture
def light(monkeypatch):
    """numba_cache installed for this test only: numba's Cache.load_overload and the module state restored after."""
    from numba.core import caching

    monkeypatch.setattr(caching.Cache, "load_overload", caching.Cache.load_overload)
    monkeypatch.setattr(numba_cache, "_state", {"requested": False, "installed": False})
    assert numba_cache.request() is True and numba_cache.installed()
    return caching.Cache


def _kernel_module(tmp_path, name):
    (tmp_path / f"{name}.py").write_text(textwrap.dedent("""
        import numba, numpy as np

        @numba.njit(cache=True)
        def kern(x):
            out = np.empty_like(x)   # NRT allocation: the cached code needs the runtime symbols
            for i in range(x.size):
                out[i] = x[i] * x[i] + 1.0
            return out
    """))
    sys.path.insert(0, str(tmp_path))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(tmp_path))


def _fresh(mod):
    sys.modules.pop(mod.__name__, None)
    sys.path.insert(0, str(mod.__file__).rsplit("/", 1)[0])
    try:
        return importlib.import_module(mod.__name__)
    finally:
        sys.path.pop(0)


def test_a_cached_kernel_loads_light_and_a_miss_compiles(light, tmp_path, monkeypatch):
    calls = []
    full = light.load_overload.__wrapped__
    monkeypatch.setattr(light.load_overload, "__wrapped__", full)
    x = np.arange(5.0)
    first = _kernel_module(tmp_path, "ms_light_kern")
    assert first.kern(x).tolist() == (x * x + 1).tolist()  # a miss: numba's path, compiled, saved
    assert first.kern.stats.cache_misses and not first.kern.stats.cache_hits
    again = _fresh(first)  # a new dispatcher of the same function: its call is a cache load
    real_load = light._load_overload

    def spy(self, sig, ctx):
        calls.append(sig)
        return real_load(self, sig, ctx)

    monkeypatch.setattr(light, "_load_overload", spy)
    assert again.kern(x).tolist() == (x * x + 1).tolist()
    assert again.kern.stats.cache_hits and calls  # loaded, by the light path


def test_an_error_in_the_light_load_falls_back_to_numbas_own(light, tmp_path, monkeypatch):
    x = np.arange(4.0)
    first = _kernel_module(tmp_path, "ms_light_kern2")
    first.kern(x)
    again = _fresh(first)
    real_load = light._load_overload
    seen = []

    def broken_once(self, sig, ctx):
        if not seen:
            seen.append(sig)
            raise RuntimeError("simulated")
        return real_load(self, sig, ctx)

    monkeypatch.setattr(light, "_load_overload", broken_once)
    assert again.kern(x).tolist() == (x * x + 1).tolist()
    assert seen and again.kern.stats.cache_hits  # numba's own load (second call of _load_overload) found it
