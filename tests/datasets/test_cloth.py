"""The waving flag."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.datasets import cloth
from meshseq.datasets.cloth import edge_strain, flat_grid, grid_faces

#: documented in docs/datasets.md: along-u edges are exact, along-pole edges stretch < 1 %
#: and the grid's shear (diagonals) stays below 5 %
U_STRAIN = 1e-12
V_STRAIN = 0.01
DIAG_STRAIN = 0.05


@pytest.fixture(scope="module")
def flag():
    return cloth()


def test_size_is_the_papers_cloth(flag):
    assert flag.n_faces == 5000
    assert flag.n_frames == 87
    assert flag.n_vertices == 51 * 51


def test_open_grid_one_component_one_boundary(flag):
    assert flag.n_components == 1
    assert flag.n_boundary_loops == 1


def test_grid_faces_are_consistently_oriented():
    F = grid_faces(3, 2)
    D = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    assert len(np.unique(D, axis=0)) == len(D)
    V = flat_grid(3.0, 2.0, 3, 2)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    assert np.all(n[:, 2] > 0)


def test_deterministic(flag):
    again = cloth()
    assert np.array_equal(flag.vertices, again.vertices)


def test_pole_is_fixed_and_free_edge_moves(flag):
    Vs = flag.vertices
    pole = flag.groups["pole"]
    assert np.array_equal(Vs[:, pole], np.broadcast_to(Vs[0, pole], Vs[:, pole].shape))
    assert np.allclose(Vs[0, pole, 0], 0) and np.allclose(Vs[0, pole, 2], 0)
    free = flag.groups["free_edge"]
    travel = np.linalg.norm(Vs[1:, free] - Vs[:-1, free], axis=2).sum(0)
    assert travel.min() > 0.2
    for g in ("corner_top", "corner_bottom"):
        assert len(flag.groups[g]) == 1


def test_nearly_inextensible(flag):
    E, strain = edge_strain(flag.vertices, flag.faces, flat_grid(1.5, 1.0, 50, 50))
    i0, j0 = np.divmod(E[:, 0], 51)
    i1, j1 = np.divmod(E[:, 1], 51)
    along_u, along_v = j0 == j1, i0 == i1
    assert np.abs(strain[:, along_u]).max() < U_STRAIN
    assert np.abs(strain[:, along_v]).max() < V_STRAIN
    assert np.abs(strain[:, ~(along_u | along_v)]).max() < DIAG_STRAIN


def test_waves_travel_away_from_the_pole(flag):
    # the lateral offset z along the middle row: its cross-correlation between
    # consecutive frames peaks at a positive shift (towards the free edge)
    row = np.arange(51) * 51 + 25
    z = flag.vertices[:, row, 2]
    dz = np.diff(z, axis=1)  # heading-like signal, free of the mean drift
    shifts = []
    for t in range(0, 80, 5):
        a, b = dz[t], dz[t + 3]
        c = [np.dot(a[: len(a) - s], b[s:]) for s in range(0, 10)]
        shifts.append(int(np.argmax(c)))
    assert np.median(shifts) > 0


def _high_frequency_share(seq, nu=50, width=1.5, cutoff=3.5):
    """Share of the heading angle's spectrum along the flag above ``cutoff`` cycles per unit length."""
    P = seq.vertices.reshape(seq.n_frames, nu + 1, -1, 3)
    d = np.diff(P, axis=1)
    phi = np.unwrap(np.arctan2(d[..., 2], d[..., 0]), axis=1)
    spec = np.abs(np.fft.rfft(phi - phi.mean(1, keepdims=True), axis=1)) ** 2
    freqs = np.fft.rfftfreq(nu, d=width / nu)
    return spec[:, freqs > cutoff].sum() / spec.sum()


def test_wrinkles_add_fine_detail():
    smooth = _high_frequency_share(cloth(frames=5, wrinkle_amplitude=0.0))
    wrinkled = _high_frequency_share(cloth(frames=5))
    assert smooth < 0.02
    assert wrinkled > 0.05


def test_parameters():
    seq = cloth(frames=4, u_divisions=10, v_divisions=6, width=2.0, height=0.5)
    assert seq.n_faces == 120 and seq.n_frames == 4
    lo, hi = seq.bbox
    assert hi[1] == pytest.approx(0.5) and lo[1] == 0.0
    assert hi[0] <= 2.0 + 1e-12
