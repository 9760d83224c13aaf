"""cached_control_mesh (geometry/control.py): memory and disk cache of control_mesh()."""

import numpy as np

from meshseq.geometry import control


def test_cached_control_mesh_reuses_memory_and_disk_and_stays_bounded(tmp_path, monkeypatch):
    calls = []

    def fake(V, F, **options):
        calls.append(options)
        return V[:4] * 2.0, F[:2].copy()

    monkeypatch.setattr(control, "control_mesh", fake)
    monkeypatch.setattr(control, "_MEMORY_CACHE", {})
    monkeypatch.setenv("MESHSEQ_CACHE_DIR", str(tmp_path))
    F = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1]], np.int64)
    V = np.arange(12, dtype=np.float64).reshape(4, 3)
    Vc, Fc = control.cached_control_mesh(V, F)
    Vc[:] = -1.0  # callers get copies
    Vc2, Fc2 = control.cached_control_mesh(V, F)
    assert len(calls) == 1
    np.testing.assert_array_equal(Vc2, V * 2.0)
    np.testing.assert_array_equal(Fc2, F[:2])
    assert len(list((tmp_path / "control_mesh").glob("*.npz"))) == 1
    control._MEMORY_CACHE.clear()
    np.testing.assert_array_equal(control.cached_control_mesh(V, F)[0], V * 2.0)  # from disk
    assert len(calls) == 1
    control.cached_control_mesh(V, F, target_faces=10)  # other options: another cage
    assert calls[-1] == {"target_faces": 10}
    many = control.MEMORY_CACHE_SIZE + 3
    for k in range(many):
        control.cached_control_mesh(V + k, F)
    control._MEMORY_CACHE.clear()
    for k in range(many):  # all from disk now: disk hits count towards the memory bound too
        control.cached_control_mesh(V + k, F)
    assert len(control._MEMORY_CACHE) == control.MEMORY_CACHE_SIZE
