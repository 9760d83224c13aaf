"""The batched cotan solver (``FrameSystem.cotan_solver = "batched"``, :mod:`meshseq.linalg.batched`) against
independent computations: scipy ``spsolve`` of every frame's own cotan system built from scratch, and the
CHOLMOD refactor path of the same edit.

Breakages tried (each turned a test here red): the supernode update applied twice per column (its
``mark`` dedupe removed), the fill entries not zeroed before the numeric factorization, the reused-factor
refinement skipped (every reused frame then falls back to its own factorization: the count test), the
lanes of a gathered batch taken in the wrong order.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import meshseq
from meshseq.datasets import walker
from meshseq.errors import ConstraintError
from meshseq.geometry import laplacian
from meshseq.linalg import batched
from meshseq.spacetime import Editor, HandleTarget
from meshseq.spacetime import reconstruct as rc
from meshseq.spacetime.reconstruct import FrameSystem
from meshhelpers import icosphere
from cotanhelpers import random_rotations, reference_solve, rigid
from shared_data import data_path

pytestmark = pytest.mark.skipif(not batched.available(), reason="needs numba and scikit-sparse (CHOLMOD)")

TOL = 1e-8  # absolute, in positions (the meshes here are about 1 across)


def _sphere_systems(rng, T):
    """``T`` cotan ``L_ff`` of randomly bumped icospheres (one pattern), their CSC data stacked."""
    V, F = icosphere(3)
    free = np.arange(30, len(V))
    mats = []
    for _ in range(T):
        Vt = V * (1.0 + 0.25 * rng.uniform(-1, 1, size=(len(V), 1)))
        L = laplacian(Vt, F, "cotan").tocsr()
        A = L[free][:, free].tocsc()
        A.sort_indices()
        mats.append(A)
    return mats


@pytest.mark.parametrize("T", [1, 3, 9, 17])
@pytest.mark.parametrize("supernodes", [True, False])
def test_batched_factors_solve_every_frame(rng, T, supernodes):
    mats = _sphere_systems(rng, T)
    assert all(np.array_equal(m.indices, mats[0].indices) for m in mats)
    bc = batched.BatchedCholesky(mats[0], supernodes=supernodes)
    fac = bc.factor(np.stack([m.data for m in mats]))
    B = rng.normal(size=(T, mats[0].shape[0], 3))
    X = fac.solve(B)
    for t in range(T):
        ref = spla.spsolve(mats[t], B[t])
        assert np.abs(X[t] - ref).max() <= 1e-10 * max(1.0, np.abs(ref).max())
    # the factors taken in another order (repeats allowed) solve their own frames
    order = np.array([T - 1, 0, T - 1][: max(1, min(3, T))])
    Y = fac.take(order).solve(B[order])
    assert np.allclose(Y, X[order], rtol=0, atol=1e-12)


def test_batched_factor_explicit_matches_dense_cholesky(rng):
    """L L^T = P A P^T entry by entry against numpy's dense Cholesky of the permuted matrix."""
    mats = _sphere_systems(rng, 2)
    bc = batched.BatchedCholesky(mats[0])
    fac = bc.factor(np.stack([m.data for m in mats]))
    for t in range(2):
        Ld = np.linalg.cholesky(mats[t].toarray()[np.ix_(bc.perm, bc.perm)])
        L = sp.csc_matrix((fac._lane(t), bc.Li, bc.Lp), shape=mats[t].shape).toarray()
        assert np.abs(L - Ld).max() <= 1e-12 * np.abs(Ld).max()


def test_batched_factor_rejects_an_indefinite_matrix(rng):
    mats = _sphere_systems(rng, 2)
    bad = mats[1].copy()
    bad.data[bad.indices == 5] *= -1.0  # a negative pivot
    bc = batched.BatchedCholesky(mats[0])
    with pytest.raises(ConstraintError, match="singular"):
        bc.factor(np.stack([mats[0].data, bad.data]))


@pytest.fixture(scope="module")
def small_walker():
    return walker(frames=40, resolution=0.6)


def _frames_with_repeats(seq, ids):
    Vs = seq.vertices[ids]
    return np.concatenate([Vs[:2], rigid(Vs[:1]), Vs[2:3], rigid(Vs[2:3], 2.0), Vs[3:]])


def test_frame_system_batched_matches_spsolve(small_walker, rng):
    seq = small_walker
    con = np.unique(np.concatenate([seq.groups[k] for k in ("foot_fl", "foot_hr", "head")]))
    Vs = _frames_with_repeats(seq, [0, 5, 9, 13, 21, 30])
    B, n = Vs.shape[:2]
    D = random_rotations(rng, B, n)
    Uc = Vs[:, con] + rng.normal(scale=0.02, size=(B, con.size, 3))
    ref = reference_solve(seq.faces, con, Vs, D, Uc)
    fs = FrameSystem(seq.faces, n, con, "cotan")
    fs.cotan_solver = "batched"
    assert fs.batched()
    got = fs.solve(Vs, D, Uc)  # B > MATRIX_CACHE: the batched path
    assert np.abs(got - ref).max() <= TOL
    assert fs.n_reused >= 2  # the rigid copies reused their original's factor (and were refined)
    assert fs.n_factorizations == B - fs.n_reused


def test_batched_reuse_that_does_not_converge_falls_back(small_walker, rng, monkeypatch):
    """A tolerance so loose that very different frames share a factor: refinement fails, each is factored."""
    seq = small_walker
    con = seq.groups["foot_fl"]
    Vs = seq.vertices[[0, 10, 20, 30, 35, 39]]
    B, n = Vs.shape[:2]
    D = random_rotations(rng, B, n)
    Uc = Vs[:, con]
    monkeypatch.setattr(rc, "REFINE_STEPS", 1)
    fs = FrameSystem(seq.faces, n, con, "cotan")
    fs.cotan_solver = "batched"
    fs.reuse_tolerance = 10.0
    got = fs.solve(Vs, D, Uc)
    assert np.abs(got - reference_solve(seq.faces, con, Vs, D, Uc)).max() <= TOL
    assert fs.n_reused == B - 1 and fs.n_factorizations == B


def test_batched_refine_equals_refactor_path(small_walker, rng):
    seq = small_walker
    con = np.unique(np.concatenate([seq.groups[k] for k in ("foot_fl", "foot_hr", "head")]))
    Vs = seq.vertices[[2, 7, 11, 19, 23, 31]]
    Us = Vs + rng.normal(scale=0.01, size=Vs.shape)
    outs = {}
    for solver in ("refactor", "batched"):
        fs = FrameSystem(seq.faces, Vs.shape[1], con, "cotan")
        fs.cotan_solver = solver
        outs[solver] = fs.refine(Vs, Us, 3)
    assert np.abs(outs["batched"] - outs["refactor"]).max() <= TOL
    assert np.abs(outs["batched"] - Us).max() > 1e-4  # it did iterate


def _edit(seq, handles, keys, solver, monkeypatch):
    monkeypatch.setenv("MESHSEQ_COTAN_SOLVER", solver)
    ed = Editor(seq, handles, weights="cotan", keyframe_init="linear", iterations=3)
    for f, name, tr in keys:
        ed.set_keyframe(f, {name: HandleTarget(translate=tr)})
    out = ed.propagate(report=False).sequence.vertices
    assert ed.system.cotan_solver == solver
    return out


def test_editor_batched_equals_refactor_built_in(small_walker, monkeypatch):
    seq = small_walker
    handles = {k: seq.groups[k] for k in ("foot_fl", "foot_fr", "foot_hl", "foot_hr", "head")}
    keys = [(8, "head", [0.0, 0.1, 0.0]), (30, "head", [0.05, 0.1, 0.0])]
    a = _edit(seq, handles, keys, "batched", monkeypatch)
    b = _edit(seq, handles, keys, "refactor", monkeypatch)
    assert np.abs(a - b).max() <= TOL
    assert np.abs(a - seq.vertices).max() > 1e-3


@pytest.mark.realdata
def test_frame_system_batched_matches_spsolve_horse(rng):
    seq = meshseq.load(data_path("horse_gallop", "obj"))
    V0 = seq.vertices[0]
    con = np.flatnonzero((V0[:, 1] < 0.06) | (np.linalg.norm(V0 - [0.073, 1.30, 0.568], axis=1) < 0.12))
    Vs = seq.vertices[[0, 5, 11, 17, 29, 41]]
    B, n = Vs.shape[:2]
    D = random_rotations(rng, B, n, 0.2)
    Uc = Vs[:, con] + rng.normal(scale=0.01, size=(B, con.size, 3))
    fs = FrameSystem(seq.faces, n, con, "cotan")
    fs.cotan_solver = "batched"
    got = fs.solve(Vs, D, Uc)
    assert np.abs(got - reference_solve(seq.faces, con, Vs, D, Uc)).max() <= TOL
