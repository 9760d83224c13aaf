"""The fast cotan path (issue 15) against independent computations.

- ``CotanWeights`` (fixed pattern, scatter) against ``geometry.cotan_weights`` (sparse assembly);
- ``FrameSystem`` cotan solves (block maps, CHOLMOD numeric refactorization, factor reuse with
  conjugate gradients preconditioned by a kept factor) against scipy ``spsolve`` of each frame's system built from scratch;
- a whole cotan ``Editor.propagate`` against the same edit whose per-frame solves are replaced by
  that scipy reference (the code path before issue 15).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

import meshseq
from meshseq.datasets import walker
from meshseq.geometry import cotan_weights
from meshseq.geometry.laplacian import CotanWeights
from meshseq.linalg import available_backends
from meshseq.spacetime import Editor, HandleTarget
from meshseq.spacetime import reconstruct as rc
from meshseq.spacetime._kernels import propagated_deltas
from meshseq.spacetime.reconstruct import FrameSystem
from cotanhelpers import random_rotations, reference_solve, rigid
from shared_data import data_path

TOL = 1e-8  # of the bounding-box diagonal


def diag(V):
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


@pytest.fixture(scope="module")
def small_walker():
    return walker(frames=40, resolution=0.6)


@pytest.fixture(scope="module")
def elephant():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 72 zero-area faces: wanted here (clamped cotangents)
        return meshseq.load(data_path("elephant_gallop", "elephant_gallop.npz"))


@pytest.mark.parametrize("numba", [True, False])
def test_cotan_weights_scatter_equals_assembly(small_walker, monkeypatch, numba):
    if not numba:
        monkeypatch.setenv("MESHSEQ_NO_NUMBA", "1")
    seq = small_walker
    cw = CotanWeights(seq.faces, seq.n_vertices)
    for V in seq.vertices[[0, 17]]:
        A, B = cotan_weights(V, seq.faces), cw(V)
        assert np.array_equal(A.indptr, B.indptr) and np.array_equal(A.indices, B.indices)
        assert np.abs(A.data - B.data).max() <= 1e-13 * np.abs(A.data).max()


@pytest.mark.realdata
def test_cotan_weights_on_degenerate_real_faces(elephant):
    """The elephant has zero-area faces: clamped cotangents and the weight floor must agree too."""
    cw = CotanWeights(elephant.faces, elephant.n_vertices)
    V = elephant.vertices[11]
    A, B = cotan_weights(V, elephant.faces), cw(V)
    assert np.array_equal(A.indices, B.indices)
    assert np.abs(A.data - B.data).max() <= 1e-12 * np.abs(A.data).max()


def _frames_with_repeats(seq, ids):
    """Frames ``ids`` plus a rigidly moved copy of the first and of the third (equal cotan weights)."""
    Vs = seq.vertices[ids]
    return np.concatenate([Vs[:2], rigid(Vs[:1]), Vs[2:3], rigid(Vs[2:3], 2.0), Vs[3:]])


@pytest.mark.parametrize("backend", ["auto", "cholespy", "scipy"])
def test_frame_system_cotan_matches_spsolve_built_in(small_walker, rng, backend):
    seq = small_walker
    con = np.unique(np.concatenate([seq.groups[k] for k in ("foot_fl", "foot_hr", "head")]))
    Vs = _frames_with_repeats(seq, [0, 5, 9, 13, 21, 30])
    B, n = Vs.shape[:2]
    D = random_rotations(rng, B, n)
    Uc = Vs[:, con] + rng.normal(scale=0.02, size=(B, con.size, 3))
    ref = reference_solve(seq.faces, con, Vs, D, Uc)
    fs = FrameSystem(seq.faces, n, con, "cotan", backend=backend)
    got = fs.solve(Vs, D, Uc)  # B > MATRIX_CACHE: streamed, one factor refactored in place
    assert np.abs(got - ref).max() <= TOL * diag(Vs[0])
    assert fs.n_reused >= 2  # the rigid copies reused the factor of their original
    few = np.concatenate([fs.solve(Vs[i : i + 3], D[i : i + 3], Uc[i : i + 3]) for i in range(0, 6, 3)])  # cached
    assert np.abs(few - ref[:6]).max() <= TOL * diag(Vs[0])


def test_reused_factor_that_does_not_converge_falls_back(small_walker, rng, monkeypatch):
    """A tolerance so loose that very different frames reuse a factor: CG does not converge in its steps,
    the frame is refactored (and still solved exactly)."""
    seq = small_walker
    con = seq.groups["foot_fl"]
    Vs = seq.vertices[[0, 10, 20, 30, 35, 39]]
    B, n = Vs.shape[:2]
    D = random_rotations(rng, B, n)
    Uc = Vs[:, con]
    monkeypatch.setattr(rc, "PCG_STEPS", 1)
    fs = FrameSystem(seq.faces, n, con, "cotan")
    fs.reuse_tolerance = 1.0  # every edge may change
    got = fs.solve(Vs, D, Uc)
    assert np.abs(got - reference_solve(seq.faces, con, Vs, D, Uc)).max() <= TOL * diag(Vs[0])
    assert fs.n_reused == B - 1 and fs.n_pcg_failed >= 1 and fs.n_factorizations == 1 + fs.n_pcg_failed


@pytest.mark.realdata
@pytest.mark.slow
def test_frame_system_cotan_matches_spsolve_real(elephant, rng):
    seq = elephant
    V0 = seq.vertices[0]
    con = np.flatnonzero((V0[:, 1] < 0.05) | (V0[:, 1] > 1.15))
    Vs = _frames_with_repeats(seq, [0, 7, 19, 33])
    B, n = Vs.shape[:2]
    D = random_rotations(rng, B, n, 0.2)
    Uc = Vs[:, con]
    fs = FrameSystem(seq.faces, n, con, "cotan")
    got = fs.solve(Vs, D, Uc)
    assert np.abs(got - reference_solve(seq.faces, con, Vs, D, Uc)).max() <= TOL * diag(V0)
    assert fs.n_reused >= 2


def _old_path(monkeypatch):
    """Replace the cotan solves of FrameSystem by the reference (what every frame did before issue 15)."""

    def solve(self, Vs, D, Uc):
        if self.weights == "uniform":
            raise AssertionError("reference only for cotan")
        if D is None:
            D = np.broadcast_to(np.eye(3), Vs.shape + (3,))
        return reference_solve(self.F, self.constrained, Vs, D, Uc)

    def solve_propagated(self, Vs, C, keyvals, Uc):
        return solve(self, Vs, propagated_deltas(Vs, self.F, self.rings, C, keyvals), Uc)

    monkeypatch.setattr(FrameSystem, "solve", solve)
    monkeypatch.setattr(FrameSystem, "solve_propagated", solve_propagated)


def _edit(seq, handles, keys, **kw):
    ed = Editor(seq, handles, weights="cotan", keyframe_init="linear", iterations=3, **kw)
    for f, name, tr in keys:
        ed.set_keyframe(f, {name: HandleTarget(translate=tr)})
    return ed.propagate(report=False).sequence.vertices


@pytest.mark.slow
def test_editor_cotan_equals_old_path_built_in(small_walker, monkeypatch):
    seq = small_walker
    handles = {k: seq.groups[k] for k in ("foot_fl", "foot_fr", "foot_hl", "foot_hr", "head")}
    keys = [(8, "head", [0.0, 0.1, 0.0]), (30, "head", [0.05, 0.1, 0.0])]
    fast = _edit(seq, handles, keys)
    with monkeypatch.context() as m:
        _old_path(m)
        old = _edit(seq, handles, keys)
    assert np.abs(fast - old).max() <= TOL * diag(seq.vertices[0])
    assert np.abs(fast - seq.vertices).max() > 1e-3  # it did edit


@pytest.mark.realdata
@pytest.mark.slow
def test_editor_cotan_equals_old_path_horse(monkeypatch):
    seq = meshseq.load(data_path("horse_gallop", "obj"))
    seq = seq.replace(vertices=seq.vertices[:30])
    V0 = seq.vertices[0]
    head = np.flatnonzero(np.linalg.norm(V0 - [0.073, 1.30, 0.568], axis=1) < 0.12)
    feet = np.flatnonzero(V0[:, 1] < 0.06)
    keys = [(6, "head", [0.0, 0.15, 0.05]), (24, "head", [0.0, 0.1, -0.05])]
    fast = _edit(seq, {"head": head, "feet": feet}, keys)
    with monkeypatch.context() as m:
        _old_path(m)
        old = _edit(seq, {"head": head, "feet": feet}, keys)
    assert np.abs(fast - old).max() <= TOL * diag(V0)


@pytest.mark.skipif("cholmod" not in available_backends(), reason="CHOLMOD (scikit-sparse) not installed")
def test_cholmod_refactor_is_the_factor_of_the_new_matrix(rng):
    from meshseq.linalg import CholeskyFactor

    A0 = sp.random(60, 60, density=0.08, random_state=3)
    A0 = (A0 + A0.T + 60 * sp.eye(60)).tocsc()
    A1 = A0.copy()
    A1.data = A1.data * rng.uniform(0.5, 1.5, A1.nnz)
    A1 = ((A1 + A1.T) / 2).tocsc()
    f = CholeskyFactor(A0, backend="cholmod", cholmod_mode="simplicial")
    g = f.refactor(A1, copy=True)
    b = rng.normal(size=(60, 3))
    assert np.allclose(A0 @ f.solve(b), b) and np.allclose(A1 @ g.solve(b), b)
    f.refactor(A1)
    assert np.allclose(A1 @ f.solve(b), b)


def _near(V, rng, scale=2e-5):
    """``V`` with every vertex moved by ~``scale`` of the diagonal: cotan weights change a little everywhere."""
    return V + rng.normal(scale=scale * diag(V), size=V.shape)


def test_weights_close_counts_the_edges_that_change():
    """The rule written out: at most ``tolerance`` of the edges may change by more than REUSE_EDGE_CHANGE of
    ``|w| + mean |w|``."""
    ref = np.ones(2000)
    w = ref.copy()
    w[:2] = 1.5  # 2 edges of 2000 change by 50 %: 1e-3 allows 2
    assert rc.weights_close(w, ref, 1e-3)
    w[2] = 1.5
    assert not rc.weights_close(w, ref, 1e-3)
    assert rc.weights_close(ref * (1 + 0.9 * 2 * rc.REUSE_EDGE_CHANGE), ref, 1e-3)  # |dw| <= 0.1 (1 + 1) * 0.9
    assert not rc.weights_close(ref * (1 + 1.1 * 2 * rc.REUSE_EDGE_CHANGE), ref, 1e-3)
    assert not rc.weights_close(ref, ref, 0.0)  # 0: no reuse


def test_close_frames_are_solved_by_cg_with_a_kept_factor(small_walker, rng):
    """Frames whose weights are close to an earlier frame's (not equal): solved by CG preconditioned with that
    frame's factor, ordered next to it, and exact to 1e-8 against scipy's spsolve of their own system."""
    seq = small_walker
    con = np.unique(np.concatenate([seq.groups[k] for k in ("foot_fl", "foot_hr", "head")]))
    V = seq.vertices
    Vs = np.stack([V[0], V[20], _near(V[0], rng), V[33], _near(V[20], rng), _near(V[0], rng)])
    B, n = Vs.shape[:2]
    D = random_rotations(rng, B, n)
    Uc = Vs[:, con] + rng.normal(scale=0.02, size=(B, con.size, 3))
    fs = FrameSystem(seq.faces, n, con, "cotan")
    assert list(fs.order_frames(Vs, np.arange(B))) == [0, 2, 5, 1, 4, 3]
    got = fs.solve(Vs, D, Uc)
    assert np.abs(got - reference_solve(seq.faces, con, Vs, D, Uc)).max() <= TOL * diag(Vs[0])
    assert fs.n_reused == 3 and fs.n_factorizations == 3 and fs.n_pcg_failed == 0
    assert fs.n_pcg_iterations >= 3  # the weights differ: CG did iterate
    # the same frames again (a refinement): every factor is kept, nothing is factored
    again = fs.solve(Vs[[1, 3]], D[[1, 3]], Uc[[1, 3]])
    assert fs.n_factorizations == 3
    assert np.abs(again - got[[1, 3]]).max() <= TOL * diag(Vs[0])


def test_a_system_solved_again_and_again_gets_its_own_factor(small_walker, rng):
    """ALS iterations of a frame whose weights are close to a kept frame's: CG for the first solves, then its
    own factor once the iterations pass PCG_BUDGET; the result equals every frame factored (reuse off)."""
    seq = small_walker
    con = seq.groups["foot_fl"]
    V = seq.vertices
    Vs = np.stack([V[0], _near(V[0], rng, 5e-6)])
    Us = Vs + rng.normal(scale=0.01, size=Vs.shape)
    fs = FrameSystem(seq.faces, Vs.shape[1], con, "cotan")
    got = fs.refine(Vs, Us, 8)
    assert fs.n_reused == 1 and fs.n_pcg_failed == 0 and 0 < fs.n_pcg_iterations
    assert fs.n_factorizations == 2  # its own, after PCG_BUDGET iterations
    ref = FrameSystem(seq.faces, Vs.shape[1], con, "cotan")
    ref.reuse_tolerance = 0.0
    want = ref.refine(Vs, Us, 8)
    assert ref.n_factorizations == 2 and ref.n_reused == 0
    assert np.abs(got - want).max() <= TOL * diag(Vs[0])


@pytest.mark.realdata
@pytest.mark.slow
def test_second_gallop_cycle_is_solved_by_cg_with_the_first_cycles_factor(elephant, rng):
    """The elephant's frame 33 repeats frame 9 closely but not exactly (float32 data): CG with the kept
    factor of frame 9, exact to 1e-8 against scipy's spsolve of its own system."""
    seq = elephant
    V0 = seq.vertices[0]
    con = np.flatnonzero((V0[:, 1] < 0.05) | (V0[:, 1] > 1.15))
    Vs = seq.vertices[[9, 33]]
    assert np.abs(Vs[1] - Vs[0]).max() > 1e-5  # up to 6e-5: float32 round-off of a transferred pose
    D = random_rotations(rng, 2, seq.n_vertices, 0.2)
    Uc = Vs[:, con]
    fs = FrameSystem(seq.faces, seq.n_vertices, con, "cotan")
    got = np.concatenate([fs.solve(Vs[i : i + 1], D[i : i + 1], Uc[i : i + 1]) for i in range(2)])
    assert fs.n_factorizations == 1 and fs.n_reused == 1 and fs.n_pcg_failed == 0 and fs.n_pcg_iterations >= 1
    assert np.abs(got - reference_solve(seq.faces, con, Vs, D, Uc)).max() <= TOL * diag(V0)


@pytest.mark.skipif(not rc.use_numba(), reason="the parallel LDL factors need numba")
def test_propagated_frames_are_factored_in_one_parallel_batch(small_walker, rng, monkeypatch):
    """Without CHOLMOD (the LDL factors), solve_propagated factors the frames that need their own factor together (one call of the parallel LDL,
    before any is solved), reuses them for the equal and close frames, and still solves every frame of its
    own system exactly (scipy's spsolve, rotations from the same interpolation)."""
    seq = small_walker
    con = np.unique(np.concatenate([seq.groups[k] for k in ("foot_fl", "foot_hr", "head")]))
    V = seq.vertices
    Vs = np.stack([V[3], V[20], rigid(V[3]), V[33], _near(V[20], rng), V[11]])
    B, n = Vs.shape[:2]
    fs = FrameSystem(seq.faces, n, con, "cotan")
    fs._use_ldl = True  # the default without CHOLMOD
    C = rng.uniform(0.0, 1.0, size=(B, 2))
    keyvals = rng.normal(scale=0.2, size=(2, 3 * n))
    Uc = Vs[:, con] + rng.normal(scale=0.02, size=(B, con.size, 3))
    calls = []
    factor = rc.SymbolicLDL.factor
    monkeypatch.setattr(rc.SymbolicLDL, "factor", lambda self, data: calls.append(len(data)) or factor(self, data))
    got = fs.solve_propagated(Vs, C, keyvals, Uc)
    D = propagated_deltas(Vs, seq.faces, fs.rings, C, keyvals)
    assert np.abs(got - reference_solve(seq.faces, con, Vs, D, Uc)).max() <= TOL * diag(Vs[0])
    assert calls == [4]  # frames 0, 1, 3, 5 in one batch; 2 (a rigid copy of 0) and 4 (close to 1) reuse them
    assert fs.n_factorizations == 4 and fs.n_reused == 2  # the rigid copy: equal weights up to round-off
    calls.clear()
    again = fs.solve_propagated(Vs, C, keyvals, Uc)  # the same frames again: every factor is kept
    assert calls == [] and np.abs(again - got).max() <= TOL * diag(Vs[0])
    ref = FrameSystem(seq.faces, n, con, "cotan")
    ref._use_ldl = True
    ref.reuse_tolerance = 0.0  # no reuse: every frame factored, still in one batch
    want = ref.solve_propagated(Vs, C, keyvals, Uc)
    assert calls == [6] and ref.n_factorizations == 6 and np.abs(want - got).max() <= TOL * diag(Vs[0])


def test_cotan_part_without_a_constraint_is_an_error(small_walker):
    """Two copies of the mesh side by side, handles on one only: the other copy's block of L_ff is singular."""
    from meshseq.errors import ConstraintError

    seq = small_walker
    n = seq.n_vertices
    F = np.concatenate([seq.faces, seq.faces + n])
    Vs = np.concatenate([seq.vertices[:3], seq.vertices[:3] + [2.0, 0.0, 0.0]], axis=1)
    con = seq.groups["foot_fl"]
    fs = FrameSystem(F, 2 * n, con, "cotan")
    fs._use_ldl = True
    with pytest.raises(ConstraintError, match="singular"):
        fs.solve_propagated(Vs, np.ones((3, 1)), np.zeros((1, 6 * n)), Vs[:, con])


@pytest.mark.skipif(not rc.use_numba(), reason="the parallel LDL factors need numba")
def test_a_batch_of_factors_stays_within_the_memory_budget(small_walker, rng, monkeypatch):
    """KEEP_FACTOR_BYTES also bounds one batch: with room for one factor the batch is 2 (the least worth a batch),
    the other frames are factored one by one as they come, and every frame is still exact."""
    seq = small_walker
    con = seq.groups["foot_fl"]
    Vs = seq.vertices[[2, 9, 17, 26, 38]]
    B, n = Vs.shape[:2]
    C = rng.uniform(0.0, 1.0, size=(B, 1))
    keyvals = rng.normal(scale=0.2, size=(1, 3 * n))
    Uc = Vs[:, con]
    calls = []
    factor = rc.SymbolicLDL.factor
    monkeypatch.setattr(rc.SymbolicLDL, "factor", lambda self, data: calls.append(len(data)) or factor(self, data))
    monkeypatch.setattr(rc, "KEEP_FACTOR_BYTES", 1)
    fs = FrameSystem(seq.faces, n, con, "cotan")
    fs._use_ldl = True
    got = fs.solve_propagated(Vs, C, keyvals, Uc)
    assert calls == [2, 1, 1, 1] and fs.n_factorizations == 5
    D = propagated_deltas(Vs, seq.faces, fs.rings, C, keyvals)
    assert np.abs(got - reference_solve(seq.faces, con, Vs, D, Uc)).max() <= TOL * diag(Vs[0])


def test_the_ldl_factors_are_the_default_only_without_cholmod(small_walker):
    seq = small_walker
    fs = FrameSystem(seq.faces, seq.n_vertices, seq.groups["foot_fl"], "cotan")
    assert fs._use_ldl == (rc.use_numba() and "cholmod" not in available_backends())
    assert not FrameSystem(seq.faces, seq.n_vertices, seq.groups["foot_fl"], "cotan", backend="cholespy")._use_ldl
