"""Subspace initialization (MVC control mesh) and the paper's Fig. 2 point."""

import numpy as np
import pytest

from meshhelpers import data_path, cylinder, twist_ends
from meshseq.deform import Deformer
from meshseq.errors import UsageError
from meshseq.geometry import box_mesh


def _poor_box(V):
    diag = np.linalg.norm(V.max(0) - V.min(0))
    return box_mesh(V.min(0) - 0.05 * diag, V.max(0) + 0.05 * diag)


def test_subspace_identity_and_constraints():
    V, F = cylinder(nu=16, nv=16)
    ids, tg = twist_ends(V, F)
    d = Deformer(V, F, ids, "cotan")
    U, R = d.subspace(V[ids])
    assert np.abs(U - V).max() <= 1e-8  # affine reproduction: the rest is in the subspace
    r = d.solve(tg, init="subspace", iterations=5)
    assert np.array_equal(r.vertices[ids], tg)
    assert np.all(np.diff(r.energies) <= 1e-10 * r.energies[0])


def _fig2(V, F, ids, tg):
    good = Deformer(V, F, ids, "cotan")
    poor = Deformer(V, F, ids, "cotan", control_mesh=_poor_box(V))
    e_good = good.solve(tg, method="subspace").energies[0]
    e_poor = poor.solve(tg, method="subspace").energies[0]
    repaired = poor.solve(tg, init="subspace", iterations=10, tol=0).energies[-1]
    rest = good.solve(tg, init="rest", iterations=10, tol=0).energies[-1]
    from_good = good.solve(tg, init="subspace", iterations=10, tol=0).energies[-1]
    return e_good, e_poor, repaired, rest, from_good


def test_fig2_poor_control_mesh_repaired_by_als():
    V, F = cylinder(nu=16, nv=30, r=0.1, h=1.0)
    ids, tg = twist_ends(V, F)
    e_good, e_poor, repaired, rest, from_good = _fig2(V, F, ids, tg)
    assert e_poor > 2.0 * e_good  # the crude box spoils the subspace result
    assert e_poor > 4.0 * repaired  # ALS repairs it
    assert repaired <= 1.5 * rest


@pytest.mark.realdata
@pytest.mark.slow
def test_fig2_bunny():
    from meshseq import io as mio

    seq = mio.load(data_path("static", "bunny.off"))
    V, F = seq.vertices[0], seq.faces
    ids, tg = twist_ends(V, F)
    e_good, e_poor, repaired, rest, from_good = _fig2(V, F, ids, tg)
    assert e_poor > 2.0 * e_good
    assert e_poor > 4.0 * repaired
    assert repaired <= 1.5 * rest
    assert from_good <= rest  # a good subspace start beats the rest start at equal iterations


def test_control_mesh_argument_checked():
    V, F = cylinder()
    d = Deformer(V, F, [0, 1, 2], control_mesh=42)
    with pytest.raises(UsageError, match="control_mesh"):
        d.subspace(V[[0, 1, 2]])


def test_control_mesh_from_obj_file(tmp_path):
    V, F = cylinder(nu=16, nv=16)
    ids, tg = twist_ends(V, F)
    Vb, Fb = _poor_box(V)
    p = tmp_path / "cage.obj"
    p.write_text("".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in Vb) + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in Fb))
    from meshseq.io import read_control_mesh

    d_file = Deformer(V, F, ids, "cotan", control_mesh=read_control_mesh(str(p)))
    d_arr = Deformer(V, F, ids, "cotan", control_mesh=(Vb, Fb))
    assert np.abs(d_file.subspace(tg)[0] - d_arr.subspace(tg)[0]).max() <= 1e-9
    d_path = Deformer(V, F, ids, "cotan", control_mesh=str(p))  # deform reads no files (it sits below io)
    with pytest.raises(UsageError, match="read_control_mesh"):
        d_path.subspace(tg)


def test_flat_sheet_subspace():
    from meshhelpers import grid

    V, F = grid(10, 6)
    ids = np.flatnonzero((V[:, 0] < 0.05) | (V[:, 0] > 0.95))
    tg = V[ids] + (V[ids, 0] > 0.5)[:, None] * [0.0, 0.0, 0.3]
    d = Deformer(V, F, ids, "uniform")
    r = d.solve(tg, init="subspace", iterations=5)
    assert np.all(np.isfinite(r.vertices)) and np.array_equal(r.vertices[ids], tg)
