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


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """A cache=True kernel in a module of its own, called once (a miss: numba compiles it and fills the cache)."""
    mod = _kernel_module(tmp_path_factory.mktemp("kern"), "ms_light_kern")
    x = np.arange(5.0)
    assert mod.kern(x).tolist() == (x * x + 1).tolist()
    assert mod.kern.stats.cache_misses and not mod.kern.stats.cache_hits
    return mod


def test_a_cached_kernel_loads_light(light, compiled, monkeypatch):
    again = _fresh(compiled)  # a new dispatcher of the same function: its first call is a cache load
    real_load, calls = light._load_overload, []

    def spy(self, sig, ctx):
        calls.append(sig)
        return real_load(self, sig, ctx)

    monkeypatch.setattr(light, "_load_overload", spy)
    x = np.arange(5.0)
    assert again.kern(x).tolist() == (x * x + 1).tolist()
    assert again.kern.stats.cache_hits and len(calls) == 1  # loaded once, by the light path (no second try)
    y = np.arange(3, dtype=np.float32)  # a signature not in the cache: a miss, numba's path compiles it
    assert again.kern(y).tolist() == (y * y + 1).tolist() and again.kern.stats.cache_misses


def test_an_error_in_the_light_load_falls_back_to_numbas_own(light, compiled, monkeypatch):
    again = _fresh(compiled)
    real_load, seen = light._load_overload, []

    def broken_once(self, sig, ctx):
        seen.append(sig)
        if len(seen) == 1:
            raise RuntimeError("simulated")
        return real_load(self, sig, ctx)

    monkeypatch.setattr(light, "_load_overload", broken_once)
    x = np.arange(4.0)
    assert again.kern(x).tolist() == (x * x + 1).tolist()
    assert len(seen) == 2 and again.kern.stats.cache_hits  # numba's own load (the second call) found it
