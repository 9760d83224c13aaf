"""meshseq.spacetime.roots (the root frames as a public function and an Editor argument) and
meshseq.spacetime.warmup (the solver's kernels compiled before the first real solve)."""

import numpy as np
import pytest

from meshseq.core.errors import UsageError
from meshseq.core.jit import HAVE_NUMBA
from meshseq.datasets import twist_bar
from meshseq.spacetime import Editor, HandleTarget
from meshseq.spacetime.roots import root_stride, sequence_root_frames
from meshseq.spacetime.warmup import tiny_sequence, warm_up


def kabsch(P, Q):
    """Independent best rigid fit Q ≈ P R^T + t (SVD, reflection removed)."""
    cp, cq = P.mean(0), Q.mean(0)
    U, _, Vt = np.linalg.svd((Q - cq).T @ (P - cp))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    return R, cq - R @ cp


@pytest.fixture(scope="module")
def big():
    return twist_bar(frames=4, cross_divisions=20, length_divisions=100)  # 8802 vertices: every 4th fitted


def test_root_frames_are_the_rigid_fits_of_every_strided_vertex(big):
    Vs = big.vertices
    s = root_stride(big.n_vertices)
    assert s == 4 and root_stride(10) == 1
    A, b = sequence_root_frames(Vs)
    assert np.array_equal(A[0], np.eye(3)) and np.array_equal(b[0], np.zeros(3))
    for t in range(1, big.n_frames):
        R, c = kabsch(Vs[0, ::s], Vs[t, ::s])
        assert np.allclose(A[t], R, atol=1e-9) and np.allclose(b[t], c, atol=1e-9)


def edited(seq, **kw):
    y = seq.vertices[0, :, 1]
    ed = Editor(seq, {"base": np.flatnonzero(y < y.min() + 0.05), "tip": np.flatnonzero(y > y.max() - 0.05)}, **kw)
    ed.set_keyframe(2, {"tip": HandleTarget(translate=[0.3, 0.0, 0.1])})
    return ed.propagate(report=False).sequence.vertices


def test_an_editor_given_the_root_frames_propagates_as_one_that_fits_them(big):
    roots = sequence_root_frames(big.vertices)
    assert np.array_equal(edited(big, root_frames=roots), edited(big))
    # and the argument is used: other root frames give another edit
    T = big.n_frames
    still = (np.broadcast_to(np.eye(3), (T, 3, 3)).copy(), np.zeros((T, 3)))
    assert not np.allclose(edited(big, root_frames=still), edited(big), atol=1e-6)


@pytest.mark.parametrize("bad, what", [
    ("nope", "expected"),
    ((np.zeros((3, 3, 3)), np.zeros((3, 3))), r"shapes \(4, 3, 3\)"),
    ((np.full((4, 3, 3), np.nan), np.zeros((4, 3))), "finite"),
])
def test_bad_root_frames_are_refused_in_one_line(big, bad, what):
    with pytest.raises(UsageError, match=f"root_frames: .*{what}"):
        Editor(big, {"h": [0]}, root_frames=bad)


def test_warm_up_runs_a_keyframe_solve_and_a_propagation():
    seq = tiny_sequence()
    assert seq.n_vertices == 18 and seq.n_frames == 3
    t = warm_up()
    assert set(t) == {"keyframe", "propagate"} and t["keyframe"] > 0 and t["propagate"] > 0
    assert warm_up(propagate=False)["propagate"] == 0.0


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")
def test_warm_up_compiles_the_kernels_of_a_keyframe_solve_and_a_propagation():
    from meshseq.rotations import fit as rfit
    from meshseq.spacetime import _kernels, quality

    warm_up()
    for kernel in (rfit._fit_numba, _kernels._cov_nb, _kernels._rhs_nb):
        assert kernel.signatures, kernel  # compiled (or loaded from numba's cache) for float64 arrays
    assert any(getattr(quality, k).signatures for k in dir(quality)
               if hasattr(getattr(quality, k), "signatures"))
