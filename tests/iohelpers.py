"""Small sequences and the shared real-data helper for the io tests."""

from __future__ import annotations


import numpy as np

from meshseq import MeshSequence


from shared_data import data_path  # noqa: F401


#: seed of every generator in these tests
SEED = 20070805


def grid_sequence(n_frames: int = 5, nx: int = 4, ny: int = 3, seed: int = SEED, fps: float = 24.0, name="grid"):
    """A wavy open grid with ``nx * ny`` vertices, moving over ``n_frames`` frames, with awkward floats."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.linspace(0, 1, nx), np.linspace(0, 0.7, ny), indexing="xy")
    V = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    F = []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a = j * nx + i
            F += [[a, a + 1, a + nx + 1], [a, a + nx + 1, a + nx]]
    F = np.array(F, np.int64)
    t = np.arange(n_frames)[:, None]
    Vs = np.repeat(V[None], n_frames, axis=0)
    Vs[:, :, 2] = 0.1 * np.sin(3 * V[None, :, 0] + 0.4 * t) + 1e-3 * rng.standard_normal((n_frames, V.shape[0]))
    Vs = Vs + rng.standard_normal(Vs.shape) * 1e-7  # digits beyond float32
    return MeshSequence(Vs, F, fps=fps, name=name)


def as_float32(seq: MeshSequence) -> MeshSequence:
    """The same sequence with coordinates rounded to float32 (exactly representable in float32 formats)."""
    return seq.replace(vertices=seq.vertices.astype(np.float32).astype(np.float64))
