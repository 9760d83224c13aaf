"""The streamed edit's per-frame arrays of the moved handles kept flat in T (issue 13): spilled to temporary
files and smoothed window by window; compared with a dense solve of the whole smoothing system and with
``Editor.propagate``."""

from __future__ import annotations

import numpy as np
import pytest

import meshseq
from meshseq.pipeline import edit_with_report
from meshseq.spacetime.paths import PATH_SMOOTHING, smooth_deviation
from meshseq.spec import stream as stream_mod
from meshseq.spec.stream import _Rows, _smoothing_margin, stream_edit

from streamhelpers import SPEC, small_walker

pytest.importorskip("zarr")


def _dense_smooth(dev, free, w):
    """argmin sum |x - dev|^2 + w sum |second difference|^2 over the free frames, x = 0 elsewhere: the
    normal equations written out densely and solved with numpy."""
    T = dev.shape[0]
    D2 = np.zeros((max(T - 2, 0), T))
    for r in range(T - 2):
        D2[r, r : r + 3] = [1.0, -2.0, 1.0]
    M = np.eye(T) + w * D2.T @ D2
    f = np.flatnonzero(free)
    out = np.zeros_like(dev)
    out[f] = np.linalg.solve(M[np.ix_(f, f)], dev[f].reshape(f.size, -1)).reshape((f.size,) + dev.shape[1:])
    return out


def test_margin_is_where_the_influence_dies_out():
    m = _smoothing_margin(PATH_SMOOTHING)
    assert 40 <= m <= 60  # 0.41 per frame: 0.41^m ~ 1e-18
    T = 2 * m + 41
    e = np.zeros((T, 1))
    e[m + 20] = 1.0  # a unit deviation in the middle: its influence m frames away
    x = _dense_smooth(e, np.ones(T, bool), PATH_SMOOTHING)[:, 0]
    assert abs(x[20]) < 1e-16 * abs(x[m + 20]) and abs(x[m + 21 - 10]) > 1e-6 * abs(x[m + 20])
    assert _smoothing_margin(4.0) > m  # a heavier smoothing reaches farther


@pytest.mark.parametrize("core", [7, 30, 400])
def test_windows_equal_the_whole_solve(core):
    rng = np.random.default_rng(3)
    T = 333
    dev = rng.normal(size=(T, 5, 3))
    free = np.ones(T, bool)
    free[[0, 40, 41, 150, 332]] = False  # keyframes / unreached frames: held at 0
    free[200:210] = False
    ref = _dense_smooth(dev, free, PATH_SMOOTHING)
    assert np.abs(smooth_deviation(dev, free, PATH_SMOOTHING) - ref).max() < 1e-12
    m = _smoothing_margin(PATH_SMOOTHING)
    got = np.empty_like(dev)
    for a in range(0, T, core):
        e = min(a + core, T)
        lo, hi = max(0, a - m), min(T, e + m)
        got[a:e] = smooth_deviation(dev[lo:hi], free[lo:hi], PATH_SMOOTHING, lo, T)[a - lo : e - lo]
    assert np.abs(got - ref).max() < 1e-12
    # a window with too little margin is not the whole solve (the margin is what makes it exact)
    short = smooth_deviation(dev[90:130], free[90:130], PATH_SMOOTHING, 90, T)[0]
    assert np.abs(short - ref[90]).max() > 1e-3


def test_whole_sequence_window_equals_the_dense_solve():
    rng = np.random.default_rng(1)
    dev = rng.normal(size=(60, 4, 3))
    free = rng.random(60) > 0.2
    assert np.abs(smooth_deviation(dev, free, PATH_SMOOTHING) - _dense_smooth(dev, free, PATH_SMOOTHING)).max() < 1e-12
    # a window in the middle of a longer sequence is the principal block, not a sequence of its own
    mid = smooth_deviation(dev[20:40], free[20:40], PATH_SMOOTHING, 20, 60)
    assert np.abs(mid - smooth_deviation(dev[20:40], free[20:40], PATH_SMOOTHING)).max() > 1e-3


@pytest.mark.parametrize("limit", [0, 1 << 40])
def test_rows_read_back_what_was_written(limit):
    r = _Rows(50, (7, 3), limit=limit)
    assert r.spilled == (limit == 0)
    assert np.array_equal(r.read(0, 50), np.zeros((50, 7, 3)))  # unwritten rows are zero
    X = np.random.default_rng(0).normal(size=(50, 7, 3))
    for a in range(0, 50, 9):
        r.write(a, X[a : a + 9])
    assert np.array_equal(r.read(0, 50), X) and np.array_equal(r.read(13, 17), X[13:17])
    assert np.array_equal(r[22], X[22]) and np.array_equal(r[3:5], X[3:5])
    r.close()


def test_spilled_windowed_edit_equals_propagate(tmp_path, monkeypatch):
    walker = small_walker()
    ref, _ = edit_with_report(walker, SPEC, report=True, quality=True)
    whole = stream_edit(walker, SPEC, tmp_path / "a.zarr", chunk_frames=7, writer_options={"float32": False})
    assert whole["handle_paths"] == "rotations"
    # every per-frame array in a file, and windows of 5 frames (+ the margin) instead of one window
    monkeypatch.setattr(stream_mod, "WINDOW_ELEMENTS", 5 * 3 * whole["moved_vertices"])
    spilled = []
    real = stream_mod._Rows

    def rows(*a, **k):
        r = real(*a, **k)
        spilled.append(r.spilled)
        return r

    monkeypatch.setattr(stream_mod, "_Rows", rows)
    # pass 2 solves with the right-hand sides pass 1 kept (in a file here): it computes none of its own, and
    # its frames equal propagate's below (rows of another frame, or stale ones, would not: tried, red)
    from meshseq.spacetime import reconstruct

    calls = {"pass2": None}
    real_rhs = reconstruct.propagated_rhs

    def counted(*a, **k):
        if calls["pass2"] is not None:
            calls["pass2"] += 1
        return real_rhs(*a, **k)

    def prog(done, total, s):
        calls["pass2"] = calls["pass2"] or 0  # the first call: pass 2 begins

    monkeypatch.setattr(reconstruct, "propagated_rhs", counted)
    rep = stream_edit(walker, SPEC, tmp_path / "b.zarr", chunk_frames=7, writer_options={"float32": False},
                      spill_bytes=0, progress=prog)
    assert len(spilled) == 4 and all(spilled)  # P_ids, targets, W and the kept right-hand sides
    n_free = walker.n_vertices - np.unique(np.concatenate([walker.groups[g] for g in ("head", "foot_fl", "foot_hr")])).size
    assert rep["kept_rhs_spilled"] and rep["kept_rhs_bytes"] == walker.n_frames * n_free * 3 * 8
    assert calls["pass2"] == 0
    a, b = meshseq.load(tmp_path / "a.zarr").read(), meshseq.load(tmp_path / "b.zarr").read()
    assert np.abs(b - a).max() <= 1e-12 * walker.diagonal
    assert np.abs(b - ref.vertices).max() <= 1e-10 * walker.diagonal


def test_paths_without_the_dense_z_equal_with_it(tmp_path, monkeypatch):
    """At a million vertices the rotation paths' dense Z (|free| x |rim|) would be GBs; without it each frame
    solves for its free rows: the same edit to round-off."""
    from meshseq.spacetime import paths as paths_mod

    walker = small_walker()
    ref, _ = edit_with_report(walker, SPEC, report=True, quality=True)
    monkeypatch.setattr(paths_mod, "Z_MAX_BYTES", 0)
    rep = stream_edit(walker, SPEC, tmp_path / "z.zarr", chunk_frames=7, writer_options={"float32": False})
    assert rep["handle_paths"] == "rotations"
    got = meshseq.load(tmp_path / "z.zarr").read()
    assert np.abs(got - ref.vertices).max() <= 1e-10 * walker.diagonal


def test_right_hand_sides_kept_within_the_budget(monkeypatch):
    """Kept in memory up to spill_bytes; on disk up to RHS_KEEP_BYTES and half the temp dir's free space."""
    import shutil
    from collections import namedtuple

    need = 100 * 10 * 3 * 8  # T x n_free x 3 float64
    monkeypatch.setattr(stream_mod, "RHS_KEEP_BYTES", need - 1)
    assert stream_mod._keep_rhs(100, 10, spill_bytes=need)  # fits in memory: kept whatever the budget
    assert not stream_mod._keep_rhs(100, 10, spill_bytes=0)  # over the byte budget
    monkeypatch.setattr(stream_mod, "RHS_KEEP_BYTES", 1 << 40)
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(0, 0, 2 * need))
    assert stream_mod._keep_rhs(100, 10, spill_bytes=0)
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(0, 0, 2 * need - 1))
    assert not stream_mod._keep_rhs(100, 10, spill_bytes=0)  # more than half the free space
