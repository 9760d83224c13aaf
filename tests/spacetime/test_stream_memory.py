"""The streamed edit's memory between and around its passes (issue 13): the path smoothing's transient is a
window's band of columns and a core of frames, whatever T is; the process's glibc arenas are capped."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import tracemalloc

import numpy as np
import pytest

from meshseq.core.allocator import MALLOC_ARENAS
from meshseq.spacetime.paths import PATH_SMOOTHING, RotationPaths
from meshseq.spec import stream as stream_mod
from meshseq.spec.stream import _Rows, _settle, _smoothing_margin


def _case(T, k=400, seed=0):
    rng = np.random.default_rng(seed)
    P0 = rng.normal(size=(k, 3))
    P = np.broadcast_to(P0, (T, k, 3)) + 0.01 * rng.normal(size=(T, k, 3))
    curve = P + 0.05 * rng.normal(size=(T, k, 3))
    dev = 0.02 * rng.normal(size=(T, k, 3))
    todo = np.ones(T, bool)
    todo[[0, T // 3, T - 1]] = False  # keyframes / unreached frames: deviation held at 0
    paths = RotationPaths.__new__(RotationPaths)
    paths.slices = [slice(0, k // 2), slice(k // 2, k)]
    return paths, P, curve, dev, todo


def _run(T, blk, monkeypatch, trace=False):
    paths, P, curve, dev, todo = _case(T)
    k = P.shape[1]
    rows = {}
    for name, X in (("P", P), ("W", curve), ("dev", dev)):
        r = rows[name] = _Rows(T, (k, 3), limit=0)  # every array in a file, as at a million vertices
        r.write(0, X)
    margin = _smoothing_margin(PATH_SMOOTHING)
    # bands of a tenth of the columns (at a million vertices a 141-frame window of 81,593 vertices is 8 bands)
    monkeypatch.setattr(stream_mod, "WINDOW_ELEMENTS", (max(blk, margin) + 2 * margin) * 3 * k // 10)
    if trace:
        tracemalloc.start()
        tracemalloc.reset_peak()
    _settle(paths, rows["P"], rows["W"], rows["dev"], todo, blk)
    peak = tracemalloc.get_traced_memory()[1] if trace else None
    if trace:
        tracemalloc.stop()
    got = rows["W"].read(0, T)
    for r in rows.values():
        r.close()
    ref = paths.settle(P[todo], curve, dev, np.flatnonzero(todo))  # the whole sequence at once
    return got, ref, peak


@pytest.mark.parametrize("blk", [16, 60])
def test_windowed_settle_equals_the_whole(blk, monkeypatch):
    got, ref, _ = _run(230, blk, monkeypatch)
    assert np.abs(got - ref).max() < 1e-12


def test_settle_transient_is_flat_in_T_and_below_a_window(monkeypatch):
    k, blk = 400, 16
    margin = _smoothing_margin(PATH_SMOOTHING)
    row = 3 * k * 8
    _run(60, blk, monkeypatch)  # numba's kernels loaded before anything is traced
    peaks = {T: _run(T, blk, monkeypatch, trace=True)[2] for T in (150, 450)}
    # the smoothed core (max(blk, margin) frames), a band of the window and blk-frame temporaries: about 1.1
    # windows of rows here (core + 2 margin frames); the first version held the whole window several times over
    window = max(blk, margin) + 2 * margin
    assert peaks[450] <= 1.05 * peaks[150] + 64 * 1024, peaks
    assert peaks[450] <= 1.5 * window * row, (peaks, window * row)


def test_malloc_arenas_capped_for_the_process(tmp_path):
    """12 threads that each malloc get 12 arenas by default; after limit_malloc_arenas() no new ones
    (counted in glibc's malloc_info)."""
    pytest.importorskip("ctypes")
    import platform

    if platform.libc_ver()[0] != "glibc":
        pytest.skip("glibc's mallopt(M_ARENA_MAX) only")
    code = textwrap.dedent(f"""
        import ctypes, os, re, sys, threading
        import numpy as np
        from meshseq.core.allocator import limit_malloc_arenas
        if sys.argv[1] == "cap":
            assert limit_malloc_arenas()
        ev = threading.Event()
        def work():
            np.ones(1000)
            ev.wait()
        ts = [threading.Thread(target=work) for _ in range(12)]
        [t.start() for t in ts]
        libc = ctypes.CDLL(None)
        libc.fopen.restype = ctypes.c_void_p
        f = libc.fopen({str(tmp_path / 'mi.xml')!r}.encode(), b"w")
        libc.malloc_info(0, ctypes.c_void_p(f)); libc.fclose(ctypes.c_void_p(f))
        print(len(re.findall(r"<heap nr=", open({str(tmp_path / 'mi.xml')!r}).read())))
        ev.set(); [t.join() for t in ts]
    """)
    env = {k: v for k, v in __import__("os").environ.items() if k != "MALLOC_ARENA_MAX"}
    heaps = {m: int(subprocess.run([sys.executable, "-c", code, m], capture_output=True, text=True, check=True,
                                   env=env).stdout.split()[-1]) for m in ("none", "cap")}
    assert heaps["none"] >= 8 and heaps["cap"] <= MALLOC_ARENAS, heaps
    # the user's own MALLOC_ARENA_MAX is left alone
    out = subprocess.run([sys.executable, "-c", "from meshseq.core.allocator import limit_malloc_arenas as f; print(f())"],
                         capture_output=True, text=True, check=True, env=dict(env, MALLOC_ARENA_MAX="4")).stdout
    assert out.strip() == "False"


@pytest.mark.parametrize("env, want", [(None, [MALLOC_ARENAS]), ("0", []), ("3", [3])])
def test_stream_edit_caps_the_arenas_before_it_opens_the_input(env, want, monkeypatch, tmp_path):
    calls = []
    monkeypatch.setattr(stream_mod, "limit_malloc_arenas", lambda n: calls.append(n) or True)
    if env is None:
        monkeypatch.delenv("MESHSEQ_MALLOC_ARENAS", raising=False)
    else:
        monkeypatch.setenv("MESHSEQ_MALLOC_ARENAS", env)
    with pytest.raises(Exception, match="missing.zarr"):  # the input is opened after the cap
        stream_mod.stream_edit(tmp_path / "missing.zarr", {"version": 1}, tmp_path / "o.zarr")
    assert calls == want


def test_stream_edit_refuses_a_bad_arena_count(monkeypatch, tmp_path):
    from meshseq.core.errors import UsageError

    monkeypatch.setenv("MESHSEQ_MALLOC_ARENAS", "two")
    with pytest.raises(UsageError, match="MESHSEQ_MALLOC_ARENAS"):
        stream_mod.stream_edit(tmp_path / "missing.zarr", {"version": 1}, tmp_path / "o.zarr")
