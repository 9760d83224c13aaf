"""Where a keyframe's ALS starts (paper §3.2, :mod:`meshseq.spacetime.keyframe_start`) against its rules
written out: the enclosure test of a carried cage (winding number > 1/2 of every sampled vertex), the
range check of the mean value coordinates ([-4, 5] allowed, beyond it a broken cage), the labels, and
which start each keyframe gets (linear; subspace up to 16 keyframes; the fallback to linear with its
reason; two-pass).  The system and the deformers are stand-ins that record what was asked of them, so
the dispatch is checked without a solve.
"""

import numpy as np
import pytest

from meshseq.spacetime import keyframe_start as ks
from meshseq.spacetime.keyframes import SUBSPACE_INIT_MAX_KEYFRAMES

#: a unit cube, outward-oriented (winding number 1 inside, 0 outside)
CUBE_V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                   [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
CUBE_F = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                   [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
CUBE = (CUBE_V, CUBE_F)


def points(n, outside_rows):
    P = np.full((n, 3), 0.5) + np.linspace(-0.3, 0.3, n)[:, None] * [1, 0, 0]
    P[list(outside_rows)] = [2.0, 0.5, 0.5]
    return P


def test_cage_outside_is_the_fraction_of_vertices_with_winding_at_most_one_half():
    assert ks.cage_outside(points(10, []), CUBE) == 0.0
    # one vertex of 10 outside, at an odd row: every vertex is tested below CAGE_CHECK_POINTS
    assert ks.cage_outside(points(10, [3]), CUBE) == pytest.approx(0.1)
    assert ks.cage_outside(points(10, [0, 3, 9]), CUBE) == pytest.approx(0.3)
    # no cage at all: nothing is enclosed
    assert ks.cage_outside(points(10, []), None) == 1.0


def test_cage_outside_samples_every_kth_vertex_past_the_limit():
    n = 2 * ks.CAGE_CHECK_POINTS  # step 2: rows 0, 2, 4, ... are tested
    assert ks.cage_outside(points(n, [1, 3, 5]), CUBE) == 0.0
    assert ks.cage_outside(points(n, [0, 2]), CUBE) == pytest.approx(2 / ks.CAGE_CHECK_POINTS)


def test_a_point_on_the_winding_threshold_counts_as_outside(monkeypatch):
    monkeypatch.setattr(ks, "winding_numbers", lambda P, V, F: np.array([1.0, 0.5, 0.5000001, 0.0]))
    assert ks.cage_outside(np.zeros((4, 3)), CUBE) == pytest.approx(0.5)


def test_keyframe_cage_keeps_an_enclosing_cage_and_labels_it():
    fit = lambda: pytest.fail("fitted a cage although the carried one encloses the keyframe")  # noqa: E731
    cage, label = ks.keyframe_cage(points(10, []), 0, CUBE, fit)
    assert cage is CUBE and label == "subspace (control mesh)"
    cage, label = ks.keyframe_cage(points(10, []), 7, CUBE, fit)
    assert cage is CUBE and label == "subspace (transferred control mesh)"


def test_keyframe_cage_fits_a_new_cage_when_a_vertex_is_outside():
    new = (CUBE_V * 3 - 1, CUBE_F)
    cage, label = ks.keyframe_cage(points(10, [4]), 7, CUBE, lambda: new)
    assert cage is new
    assert label == ("subspace (control mesh fitted to the keyframe: 10.0 % of the vertices were outside "
                     "the transferred one)")
    cage, label = ks.keyframe_cage(points(10, []), 7, None, lambda: new)
    assert cage is new and "100.0 %" in label


class _D:
    def __init__(self, W):
        self._subspace = type("S", (), {"W": np.asarray(W, float)})()


@pytest.mark.parametrize("lo,hi", [(-4.0, 5.0), (0.0, 1.0), (-3.9, 4.9)])
def test_weights_inside_the_limits_pass(lo, hi):
    ks._check_weights(_D([[lo, hi]]))


@pytest.mark.parametrize("lo,hi,text", [
    (-4.001, 0.5, "mean value coordinates in [-4, 0.5], beyond [-4, 5]"),
    (0.0, 5.001, "mean value coordinates in [0, 5], beyond [-4, 5]"),
    (0.0, 5.6, "mean value coordinates in [0, 5.6], beyond [-4, 5]"),
    (-2063.0, 713.0, "mean value coordinates in [-2.06e+03, 713], beyond [-4, 5]"),
])
def test_weights_beyond_the_limits_are_a_broken_cage(lo, hi, text):
    with pytest.raises(ArithmeticError) as e:
        ks._check_weights(_D([[lo, hi]]))
    assert str(e.value) == text


class _System:
    """Records the linear solves: the solution is the rest shape moved by the mean constrained target."""

    def __init__(self):
        self.calls = []

    def solve(self, Vk, R, Uc):
        assert R is None
        self.calls.append(np.asarray(Uc).copy())
        return Vk + np.asarray(Uc).mean(axis=1, keepdims=True)

    def rotations(self, Vk, U):
        return np.broadcast_to(2.0 * np.eye(3), U.shape + (3,)).copy()


class _Con:
    def __init__(self, k):
        self.Uc = np.full((2, 3), float(k))


class _Deformer:
    def __init__(self, f, fail=None):
        self.f, self.fail, self.start = f, fail, f"subspace (cage of {f})"
        self._subspace = type("S", (), {"W": np.array([[0.5, 0.5]])})()

    def subspace(self, Uc):
        if self.fail is not None:
            raise self.fail
        return np.full((3, 3), 10.0 * self.f), np.broadcast_to(np.eye(3), (3, 3, 3)) * self.f

    def two_pass(self, Uc):
        return np.full((3, 3), -1.0 * self.f), np.broadcast_to(np.eye(3), (3, 3, 3)) * -self.f


def setup(B=2):
    Vk = np.stack([np.full((3, 3), float(b)) for b in range(B)])
    frames = [4 + 3 * b for b in range(B)]
    return Vk, frames, [_Con(f) for f in frames]


def test_linear_start_solves_all_keyframes_at_once():
    Vk, frames, cons = setup()
    sys_ = _System()
    U, R, starts, fallback = ks.start_solutions(sys_, Vk, frames, cons, "linear", None, 2)
    assert len(sys_.calls) == 1 and sys_.calls[0].shape == (2, 2, 3)
    np.testing.assert_array_equal(sys_.calls[0], np.stack([c.Uc for c in cons]))
    np.testing.assert_array_equal(U, Vk + np.array([4.0, 7.0])[:, None, None])
    assert R is None and fallback is None
    assert starts == {"4": "linear", "7": "linear"}


def test_subspace_start_with_many_keyframes_starts_linear():
    Vk, frames, cons = setup()
    sys_ = _System()
    n = SUBSPACE_INIT_MAX_KEYFRAMES + 1
    U, R, starts, fallback = ks.start_solutions(sys_, Vk, frames, cons, "subspace",
                                                lambda f: pytest.fail("built a subspace solver"), n)
    assert R is None and fallback is None
    assert starts == {"4": f"linear (more than {SUBSPACE_INIT_MAX_KEYFRAMES} keyframes)",
                      "7": f"linear (more than {SUBSPACE_INIT_MAX_KEYFRAMES} keyframes)"}
    # not with the one-shot keyframe methods: there every keyframe is its subspace solution
    U, R, starts, _ = ks.start_solutions(sys_, Vk, frames, cons, "subspace", _Deformer, n, "subspace")
    assert starts == {"4": "subspace (cage of 4)", "7": "subspace (cage of 7)"}


def test_subspace_start_uses_each_keyframes_deformer():
    Vk, frames, cons = setup()
    sys_ = _System()
    n = SUBSPACE_INIT_MAX_KEYFRAMES
    U, R, starts, fallback = ks.start_solutions(sys_, Vk, frames, cons, "subspace", _Deformer, n)
    assert not sys_.calls and fallback is None
    np.testing.assert_array_equal(U[0], 40.0)
    np.testing.assert_array_equal(U[1], 70.0)
    np.testing.assert_array_equal(R[1], np.broadcast_to(7.0 * np.eye(3), (3, 3, 3)))
    assert starts == {"4": "subspace (cage of 4)", "7": "subspace (cage of 7)"}


def test_two_pass_start():
    Vk, frames, cons = setup()
    U, R, starts, fallback = ks.start_solutions(_System(), Vk, frames, cons, "two_pass", _Deformer, 2)
    np.testing.assert_array_equal(U[1], -7.0)
    np.testing.assert_array_equal(R[0], np.broadcast_to(-4.0 * np.eye(3), (3, 3, 3)))
    assert starts == {"4": "two_pass", "7": "two_pass"} and fallback is None


@pytest.mark.parametrize("err", [ValueError("no control mesh\nsecond line"), RuntimeError("no control mesh"),
                                 ImportError("no control mesh"), ArithmeticError("no control mesh")])
def test_a_failing_subspace_start_falls_back_to_linear_for_that_keyframe(err):
    Vk, frames, cons = setup()
    sys_ = _System()
    U, R, starts, fallback = ks.start_solutions(
        sys_, Vk, frames, cons, "subspace", lambda f: _Deformer(f, err if f == 7 else None), 2)
    name = type(err).__name__
    assert fallback == f"{name}: no control mesh"
    assert starts == {"4": "subspace (cage of 4)", "7": f"linear (fallback: {name}: no control mesh)"}
    assert len(sys_.calls) == 1
    np.testing.assert_array_equal(sys_.calls[0], cons[1].Uc[None])
    np.testing.assert_array_equal(U[0], 40.0)
    np.testing.assert_array_equal(U[1], Vk[1] + 7.0)
    np.testing.assert_array_equal(R[1], np.broadcast_to(2.0 * np.eye(3), (3, 3, 3)))


def test_a_broken_cage_falls_back_and_says_why():
    Vk, frames, cons = setup(1)

    class Broken(_Deformer):
        def __init__(self, f):
            super().__init__(f)
            self._subspace = type("S", (), {"W": np.array([[-2063.0, 713.0]])})()

    U, R, starts, fallback = ks.start_solutions(_System(), Vk, frames, cons, "subspace", Broken, 1)
    assert fallback == "ArithmeticError: mean value coordinates in [-2.06e+03, 713], beyond [-4, 5]"
    assert starts == {"4": f"linear (fallback: {fallback})"}
    np.testing.assert_array_equal(U[0], Vk[0] + 4.0)


def test_a_fallback_without_a_message_and_a_long_one():
    Vk, frames, cons = setup(1)
    _, _, starts, fallback = ks.start_solutions(_System(), Vk, frames, cons, "subspace",
                                                lambda f: _Deformer(f, ValueError()), 1)
    assert fallback == "ValueError: "
    _, _, _, fallback = ks.start_solutions(_System(), Vk, frames, cons, "subspace",
                                           lambda f: _Deformer(f, ValueError("x" * 300)), 1)
    assert fallback == ("ValueError: " + "x" * 300)[:200]
