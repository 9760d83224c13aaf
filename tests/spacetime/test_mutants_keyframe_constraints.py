"""Keyframe constraints and the batched keyframe solve (paper §3 step 2) against their rules written out.

* ``keyframe_constraints``: the constrained rows go to ``c' + R (P - c)`` (the target written out), held
  handles stay; a handle whose rotation is solved lists every directed edge from it to the rest of the mesh
  (found here from the faces), with weight 1 (uniform) or the eq. (1) cotan weight of that edge
  (``(cot a + cot b) / 2`` computed from the triangles here, raised to 1e-4 of the mean weight);
* ``als_keyframes``: the tolerance (every keyframe's relative decrease below it stops the loop) and the
  energies it records; iterations 0 returns the start with its fitted rotations;
* ``solve_keyframes``: an identity keyframe comes back as the original with identity rotations; the chunk
  size does not change the solutions; ``linear`` is the start with fitted rotations; ``warm`` starts from the
  given solution;
* ``keyframe_signature``: every field of every target, and the options, tell two signatures apart.
"""

import numpy as np
import pytest

from meshseq.datasets.twist_bar import twist_bar
from meshseq.geometry import one_rings
from meshseq.spacetime import HandleTarget
from meshseq.spacetime import keyframes as K
from meshseq.spacetime.reconstruct import FrameSystem


@pytest.fixture(scope="module")
def bar():
    b = twist_bar(frames=3, angle=30.0, cross_divisions=3, length_divisions=6)
    return b.vertices, b.faces, {"bottom": b.groups["bottom"], "top": b.groups["top"]}


def setup(bar, weights="uniform"):
    Vs, F, h = bar
    con = np.concatenate([h["bottom"], h["top"]]).astype(np.int64)
    order = np.argsort(con)
    con = con[order]
    pos = np.empty_like(order)
    pos[order] = np.arange(con.size)
    nb = len(h["bottom"])
    rows = {"bottom": np.sort(pos[:nb]), "top": np.sort(pos[nb:])}
    system = FrameSystem(F, Vs.shape[1], con, weights)
    return Vs, F, con, rows, system


def rot_z(deg):
    a = np.deg2rad(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])


def cot_weights(V, F):
    """``{(i, j): (cot a + cot b) / 2}`` of every edge, from the angles opposite it."""
    w = {}
    for f in F:
        for k in range(3):
            i, j, o = f[k], f[(k + 1) % 3], f[(k + 2) % 3]
            a, b = V[i] - V[o], V[j] - V[o]
            c = np.dot(a, b) / np.linalg.norm(np.cross(a, b))
            for e in ((i, j), (j, i)):
                w[e] = w.get(e, 0.0) + 0.5 * c
    return w


def test_constraints_place_the_targets_and_hold_the_rest(bar):
    Vs, F, con, rows, system = setup(bar)
    V = Vs[1]
    P = V[con[rows["top"]]]
    c = P.mean(0)
    t = HandleTarget(position=c + [0.3, -0.2, 0.1], rotation=rot_z(40))
    kc = K.keyframe_constraints(V, F, con, one_rings(F, V.shape[0]), rows, {"top": t}, "uniform")
    np.testing.assert_allclose(kc.Uc[rows["top"]], c + [0.3, -0.2, 0.1] + (P - c) @ rot_z(40).T, atol=1e-12)
    np.testing.assert_array_equal(kc.Uc[rows["bottom"]], V[con[rows["bottom"]]])
    assert kc.moves and kc.anchors == []
    # a translation: the rows move by it
    kc = K.keyframe_constraints(V, F, con, one_rings(F, V.shape[0]), rows,
                                {"top": HandleTarget(translate=np.array([0.0, 0.5, 0.0]), rotation=np.eye(3))},
                                "uniform")
    np.testing.assert_allclose(kc.Uc[rows["top"]], P + [0, 0.5, 0], atol=1e-12)
    # targets that leave everything where it is: an identity keyframe
    still = K.keyframe_constraints(V, F, con, one_rings(F, V.shape[0]), rows,
                                   {"top": HandleTarget(position=c, rotation=np.eye(3))}, "uniform")
    assert not still.moves
    np.testing.assert_array_equal(still.Uc, V[con])


@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_a_solved_rotation_handle_lists_its_rim_edges_and_their_weights(bar, weights):
    Vs, F, con, rows, system = setup(bar)
    V = Vs[1]
    ids = con[rows["top"]]
    c = V[ids].mean(0)
    t = HandleTarget(position=c + [0.2, 0.0, 0.0])
    assert t.solves_rotation
    kc = K.keyframe_constraints(V, F, con, one_rings(F, V.shape[0]), rows, {"top": t}, weights)
    (r, aid, centroid, P, bi, bj, w), = kc.anchors
    np.testing.assert_array_equal(r, rows["top"])
    np.testing.assert_array_equal(aid, ids)
    np.testing.assert_allclose(centroid, c + [0.2, 0, 0], atol=1e-12)
    np.testing.assert_array_equal(P, V[ids])
    # no rotation given: the handle translates rigidly (rotation identity) as its start
    np.testing.assert_allclose(kc.Uc[rows["top"]], V[ids] + [0.2, 0, 0], atol=1e-12)
    inside = set(ids.tolist())
    want = {(int(a), int(b)) for f in F for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]),
                                                     (f[1], f[0]), (f[2], f[1]), (f[0], f[2]))
            if a in inside and b not in inside}
    got = list(zip(bi.tolist(), bj.tolist()))
    assert len(got) == len(set(got)) and set(got) == want
    if weights == "uniform":
        np.testing.assert_array_equal(w, np.ones(len(got)))
    else:
        cw = cot_weights(V, F)
        floor = 1e-4 * np.mean(np.abs(list(cw.values())))  # weights below 1e-4 of the mean are raised to it
        np.testing.assert_allclose(w, [max(cw[e], floor) for e in got], rtol=1e-9, atol=1e-15)
        assert np.any(np.array([cw[e] for e in got]) < floor)  # the floor was exercised


def _two_turned_keyframes(bar):
    """Frames 1 and 2 of the bar as keyframes, its top moved 0.4 and turned 50 degrees; the linear start."""
    Vs, F, con, rows, system = setup(bar)
    rings = one_rings(F, Vs.shape[1])
    Vk = Vs[[1, 2]]
    cons = [K.keyframe_constraints(Vk[b], F, con, rings, rows,
                                   {"top": HandleTarget(translate=np.array([0.4, 0.0, 0.0]), rotation=rot_z(50))},
                                   "uniform") for b in range(2)]
    U0 = system.solve(Vk, None, np.stack([c.Uc for c in cons]))
    return system, Vk, cons, U0


def test_als_tolerance_stops_when_every_keyframe_stalls(bar):
    system, Vk, cons, U0 = _two_turned_keyframes(bar)
    _, _, e0 = K.als_keyframes(system, Vk, cons, U0, 6, tol=0.0, repair=False)
    assert e0 == []  # no tolerance: no energies recorded
    _, _, e = K.als_keyframes(system, Vk, cons, U0, 30, tol=1e-3, repair=False)
    assert 2 <= len(e) < 30
    for a, b in zip(e[:-1], e[1:]):
        assert np.all(b <= a * (1 + 1e-12))  # ALS does not raise the energy
    # it stopped at the first step where both keyframes decreased by less than tol
    rel = [(a - b) / a for a, b in zip(e[:-1], e[1:])]
    assert np.all(rel[-1] <= 1e-3)
    assert all(np.any(r > 1e-3) for r in rel[:-1])
    # a huge tolerance stops after the second iteration
    _, _, e1 = K.als_keyframes(system, Vk, cons, U0, 30, tol=1e9, repair=False)
    assert len(e1) == 2
    np.testing.assert_allclose(e1[0], system.distortion(Vk, K.als_keyframes(system, Vk, cons, U0, 1, repair=False)[0]))


def test_als_momentum_beats_plain_als_and_keeps_its_invariants(bar):
    """The heavy-ball ALS (``momentum=0.7``) against plain ALS on the same keyframes: after the first step (no
    previous iterate, no extrapolation) both agree exactly; 6 accelerated iterations reach a lower energy than
    fewer plain ones (the real sequences: 6 of them below 10 plain ones, docs/benchmarks.md), and the returned rotations reproduce the returned positions (a global step's solution)."""
    system, Vk, cons, U0 = _two_turned_keyframes(bar)
    one_plain = K.als_keyframes(system, Vk, cons, U0, 1, repair=False, momentum=0.0)[0]
    np.testing.assert_array_equal(K.als_keyframes(system, Vk, cons, U0, 1, repair=False, momentum=0.7)[0], one_plain)
    E = lambda k, m=0.7: system.distortion(Vk, K.als_keyframes(system, Vk, cons, U0, k, repair=False, momentum=m)[0])
    for k in (3, 4, 6):  # measured: 4 accelerated iterations below 6 plain ones on this bar
        assert np.all(E(k) < E(k, 0.0))
    assert np.all(E(4) < E(6, 0.0))
    assert np.all(E(6) <= (1 + 1e-3) * E(10, 0.0))  # near the minimum (the bar converges fast)
    U, R, _ = K.als_keyframes(system, Vk, cons, U0, 6, repair=False, momentum=0.7)
    assert K.ALS_MOMENTUM == 0.0  # off by default (see its note)
    np.testing.assert_array_equal(K.als_keyframes(system, Vk, cons, U0, 4, repair=False)[0],
                                  K.als_keyframes(system, Vk, cons, U0, 4, repair=False, momentum=0.0)[0])
    Uc = np.stack([c.Uc for c in cons])
    np.testing.assert_allclose(system.solve(Vk, R, U[:, system.constrained]), U, atol=1e-10)
    assert np.abs(U[:, system.constrained] - Uc).max() < 1.0  # the handles stayed near their targets


def test_als_with_zero_iterations_returns_the_start_and_its_rotations(bar):
    Vs, F, con, rows, system = setup(bar)
    rings = one_rings(F, Vs.shape[1])
    Vk = Vs[[1]]
    cons = [K.keyframe_constraints(Vk[0], F, con, rings, rows,
                                   {"top": HandleTarget(translate=np.array([0.4, 0.0, 0.0]), rotation=rot_z(50))},
                                   "uniform")]
    U0 = system.solve(Vk, None, np.stack([c.Uc for c in cons]))
    U, R, e = K.als_keyframes(system, Vk, cons, U0, 0)
    np.testing.assert_array_equal(U, U0)
    np.testing.assert_allclose(R, system.rotations(Vk, U0), atol=1e-9)


def _targets(deg, dx):
    return {"top": HandleTarget(translate=np.array([dx, 0.0, 0.0]), rotation=rot_z(deg))}


def test_solve_keyframes_identity_chunks_linear_and_warm(bar):
    Vs, F, con, rows, system = setup(bar)
    rings = one_rings(F, Vs.shape[1])
    tg = {0: None, 1: _targets(40, 0.3), 2: _targets(-30, -0.2)}

    def constraints(f):
        t = tg[f] if tg[f] is not None else {"top": HandleTarget(translate=np.zeros(3), rotation=np.eye(3))}
        return K.keyframe_constraints(Vs[f], F, con, rings, rows, t, "uniform")

    def start(frames, cons):
        return system.solve(Vs[frames], None, np.stack([c.Uc for c in cons])), None

    a = K.solve_keyframes(system, Vs, [0, 1, 2], constraints, start, "als", 4, chunk=2)
    b = K.solve_keyframes(system, Vs, [0, 1, 2], constraints, start, "als", 4, chunk=1)
    np.testing.assert_array_equal(a[0][0], Vs[0])
    np.testing.assert_array_equal(a[0][1], np.broadcast_to(np.eye(3), Vs[0].shape + (3,)))
    for f in (1, 2):
        np.testing.assert_allclose(a[f][0], b[f][0], atol=1e-10)
        np.testing.assert_allclose(a[f][1], b[f][1], atol=1e-9)
        # the ALS moved away from the linear start
        assert np.abs(a[f][0] - start([f], [constraints(f)])[0][0]).max() > 1e-3
    lin = K.solve_keyframes(system, Vs, [1, 2], constraints, start, "linear", 4, chunk=2)
    for f in (1, 2):
        U0 = start([f], [constraints(f)])[0][0]
        np.testing.assert_allclose(lin[f][0], U0, atol=1e-12)
        np.testing.assert_allclose(lin[f][1], system.rotations(Vs[[f]], U0[None])[0], atol=1e-9)
    # warm: one more iteration from a 4-iteration solution is a 5-iteration solve
    five = K.solve_keyframes(system, Vs, [1, 2], constraints, start, "als", 5, chunk=2, repair=False)
    four = K.solve_keyframes(system, Vs, [1, 2], constraints, start, "als", 4, chunk=2, repair=False)
    warm = K.solve_keyframes(system, Vs, [1, 2], constraints, start, "als", 1, chunk=2, init="warm",
                             warm={1: four[1][0]}, repair=False)
    np.testing.assert_allclose(warm[1][0], five[1][0], atol=1e-9)
    # frame 2 had no warm solution: it started from the method's start
    one = K.solve_keyframes(system, Vs, [2], constraints, start, "als", 1, chunk=2, repair=False)
    np.testing.assert_allclose(warm[2][0], one[2][0], atol=1e-12)


def test_keyframe_signature_tells_every_field_apart():
    base = {"top": HandleTarget(translate=np.array([1.0, 0, 0]), rotation=np.eye(3))}
    sig = K.keyframe_signature(base, "als", "subspace", 10)
    assert sig == K.keyframe_signature({"top": HandleTarget(translate=np.array([1.0, 0, 0]), rotation=np.eye(3))},
                                       "als", "subspace", 10)
    others = [
        K.keyframe_signature({"top": HandleTarget(translate=np.array([1.0, 0, 1e-9]), rotation=np.eye(3))},
                             "als", "subspace", 10),
        K.keyframe_signature({"top": HandleTarget(position=np.array([1.0, 0, 0]), rotation=np.eye(3))},
                             "als", "subspace", 10),
        K.keyframe_signature({"top": HandleTarget(translate=np.array([1.0, 0, 0]))}, "als", "subspace", 10),
        K.keyframe_signature({"top": HandleTarget(translate=np.array([1.0, 0, 0]), rotation=rot_z(1))},
                             "als", "subspace", 10),
        K.keyframe_signature({"bot": HandleTarget(translate=np.array([1.0, 0, 0]), rotation=np.eye(3))},
                             "als", "subspace", 10),
        K.keyframe_signature(base, "linear", "subspace", 10),
        K.keyframe_signature(base, "als", "linear", 10),
        K.keyframe_signature(base, "als", "subspace", 11),
    ]
    assert all(o != sig for o in others)
    assert len(set(others)) == len(others)
