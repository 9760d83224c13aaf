"""Deformation mixing (paper §4.3) end to end, against what a similarity-transformed source must give.

The target is a bar whose top turns back and forth (a twist growing with height) while the whole bar sways.
A source that is the target itself under a fixed similarity (scale, rotation, translation) has, after the
alignment, the target's own handle motion, so mixing must give the target back; a source whose top turns
twice as far must give the top twice the turn, seen from the target (its rotation conjugated by the
alignment).  Dropping the scale, the alignment rotation, the conjugation or the rotations themselves fails.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from meshseq.datasets.twist_bar import twist_bar
from meshseq.modes.footprints.detect import handle_trajectory
from meshseq.modes.mixing import mix, mixing_targets
from meshseq.sequence import MeshSequence

T = 24
W = 2 * np.pi / 12
#: the output against the target, relative to the bar's length (measured 2e-15: every handle gets its own pose)
BACK_RTOL = 1e-9
#: a rigid source motion given to a still target, the whole bar against that rigid motion (the handles are
#: exact; the ALS keyframes and propagated frames approximate a 92° turn to 0.84 % of the bar's length)
RIGID_RTOL = 0.02


def turn_y(P, deg):
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * P[..., 0] + s * P[..., 2], P[..., 1], -s * P[..., 0] + c * P[..., 2]], axis=-1)


def y_angle(P, Q):
    P, Q = P - P.mean(0), Q - Q.mean(0)
    U, _, Vt = np.linalg.svd(Q.T @ P)
    R = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt
    return np.degrees(np.arctan2(R[0, 2] - R[2, 0], R[0, 0] + R[2, 2]))


def twisting(b, amp):
    V0 = b.vertices[0]
    y = (V0[:, 1] - V0[:, 1].min()) / np.ptp(V0[:, 1])
    t = np.arange(T)
    Vs = np.stack([np.stack([turn_y(V0[i], a * y[i]) for i in range(len(V0))]) for a in amp * np.sin(W * t)])
    # the whole bar travels on a loop (not a line: a line would leave the alignment's rotation undetermined)
    path = np.stack([0.4 * np.sin(0.5 * W * t), 0.15 * np.sin(W * t), 0.3 * np.cos(0.5 * W * t)], axis=1)
    return Vs + path[:, None, :]


@pytest.fixture(scope="module")
def bar():
    return twist_bar(frames=2, angle=0.0, cross_divisions=3, length_divisions=6)


def handles(b):
    return {"bottom": b.groups["bottom"], "top": b.groups["top"]}


Q = Rotation.from_rotvec([0.3, -1.1, 0.4]).as_matrix()
T0 = np.array([4.0, -2.0, 1.0])


def similarity(Vs):
    return 1.7 * Vs @ Q.T + T0


PAIRS = [("bottom", "bottom"), ("top", "top")]


@pytest.mark.parametrize("align", ["similarity", "rigid"])
def test_a_transformed_copy_of_the_target_mixes_back_to_the_target(bar, align):
    target = MeshSequence(twisting(bar, 30.0), bar.faces, groups=bar.groups)
    Vsrc = similarity(target.vertices) if align == "similarity" else similarity(target.vertices) / 1.7
    source = MeshSequence(Vsrc, bar.faces, groups=bar.groups)
    out, rep = mix(target, handles(bar), source, handles(bar), PAIRS, align=align)
    L = np.ptp(target.vertices[0, :, 1])
    assert np.abs(out.vertices - target.vertices).max() <= BACK_RTOL * L
    fit = rep["mixing"]["fits"]["top"]
    # the report's fit is the inverse of the transform the source was made with
    s = 1 / 1.7 if align == "similarity" else 1.0
    assert fit["scale"] == pytest.approx(s, rel=1e-9)
    assert np.abs(np.array(fit["rotation"]) - Q.T).max() <= 1e-9
    assert np.abs(np.array(fit["translation"]) + (T0 @ Q) / 1.7).max() <= 1e-9  # both sources: T0 / 1.7 in scale
    assert fit["rms_fit"] <= 1e-9


def test_a_rigid_alignment_does_not_scale_a_larger_source(bar):
    # a source 1.7x the target's size, aligned rigidly: the fit keeps scale 1 and misses by the size change
    target = MeshSequence(twisting(bar, 30.0), bar.faces, groups=bar.groups)
    source = MeshSequence(similarity(target.vertices), bar.faces, groups=bar.groups)
    out, rep = mix(target, handles(bar), source, handles(bar), PAIRS, align="rigid")
    fit = rep["mixing"]["fits"]["top"]
    assert fit["scale"] == 1.0
    assert np.abs(np.array(fit["rotation"]) - Q.T).max() <= 1e-6
    top = bar.groups["top"]
    ct = target.vertices[:, top].mean(1)
    c_src = (source.vertices[:, top].mean(1) - T0) @ Q  # the source path in the target's axes, 1.7x larger
    want = c_src - c_src.mean(0) + ct.mean(0)  # the best rigid fit of a scaled copy: centred, not shrunk
    got = out.vertices[:, top].mean(1)
    assert np.abs(got - want).max() <= 1e-6
    assert fit["rms_fit"] == pytest.approx(np.sqrt(((want - ct) ** 2).sum(1).mean()), rel=1e-6)


def test_the_source_turn_comes_through_seen_from_the_target(bar):
    target = MeshSequence(twisting(bar, 20.0), bar.faces, groups=bar.groups)
    source = MeshSequence(similarity(twisting(bar, 40.0)), bar.faces, groups=bar.groups)
    out, _ = mix(target, handles(bar), source, handles(bar), PAIRS, align="similarity")
    top = bar.groups["top"]
    V0 = target.vertices[0]
    got = np.array([y_angle(V0[top], out.vertices[k, top]) for k in range(T)])
    want = 40.0 * np.sin(W * np.arange(T))
    assert np.abs(got - want).max() <= 1.0, np.abs(got - want).max()
    # the bottom follows its (still) source: no turn
    bot = bar.groups["bottom"]
    assert max(abs(y_angle(V0[bot], out.vertices[k, bot])) for k in range(T)) <= 0.5


@pytest.mark.parametrize("pairs,hold,key,message", [
    ([("top", "head")], (), "mixing.pairs[0].target", "unknown handle 'head' (expected one of: bottom, top)"),
    ([("bottom", "bottom"), ("tail", "top")], (), "mixing.pairs[1].source", "unknown source handle 'tail'"),
    ([("top", "top")], ("neck",), "mixing.hold[0]", "unknown handle 'neck' (expected one of: bottom, top)"),
    ([("top", "top")], ("bottom", "top"), "mixing.hold[1]",
     "handle 'top' is already driven by a pair; it cannot also be held"),
])
def test_mixing_errors_name_the_key_and_what_was_expected(bar, pairs, hold, key, message):
    from meshseq.errors import SpecError

    seq = MeshSequence(twisting(bar, 10.0), bar.faces, groups=bar.groups)
    with pytest.raises(SpecError) as e:
        mix(seq, handles(bar), seq, handles(bar), pairs, hold=hold)
    assert e.value.key == key
    assert message in str(e.value)


def test_no_alignment_imposes_the_source_path_as_it_is(bar):
    target = MeshSequence(twisting(bar, 30.0), bar.faces, groups=bar.groups)
    shift = np.array([0.5, 0.25, -0.75])
    source = MeshSequence(target.vertices + shift, bar.faces, groups=bar.groups)
    out, rep = mix(target, handles(bar), source, handles(bar), PAIRS, align="none")
    assert np.abs(out.vertices - (target.vertices + shift)).max() <= 1e-9  # every handle moved: a translation
    fit = rep["mixing"]["fits"]["top"]
    assert fit["scale"] == 1.0 and fit["rotation"] == np.eye(3).tolist() and fit["translation"] == [0.0] * 3


def falling(V0, deg_per_frame=4.0, drop=0.05, offset=(3.0, 0.5, -2.0)):
    """V0 moved rigidly: tipping about z (through the bar's foot) while it drops, everything shifted by
    ``offset`` (the source sits elsewhere in its own scene); returns the frames and the motion."""
    Q = np.stack([Rotation.from_rotvec([0, 0, np.deg2rad(deg_per_frame * k)]).as_matrix() for k in range(T)])
    d = np.stack([[0.0, -drop * k, 0.0] for k in range(T)]) + offset
    return np.einsum("tij,nj->tni", Q, V0) + d[:, None], Q, d


def test_rest_alignment_gives_a_rigid_source_motion_to_the_target(bar):
    """A still target mixed from a source that only moves rigidly (it tips and falls, from somewhere else
    in its own scene): with ``align="rest"`` every pair's handle moves by the source's motion since its
    frame 0, so the output is that rigid motion of the target (an independent rigid transform of V0).
    Fitting the trajectories instead (``rigid``) puts the fall somewhere else; leaving the source where
    it is (``none``) keeps its offset."""
    V0 = bar.vertices[0]
    target = MeshSequence(np.repeat(V0[None], T, 0), bar.faces, groups=bar.groups)
    Vs, Q, d = falling(V0)
    source = MeshSequence(Vs, bar.faces, groups=bar.groups)
    want = np.einsum("tij,nj->tni", Q, V0) + (d - d[0])[:, None]
    L = np.ptp(V0[:, 1])
    ids = np.concatenate([bar.groups["bottom"], bar.groups["top"]])
    out, rep = mix(target, handles(bar), source, handles(bar), PAIRS, align="rest")
    assert np.abs(out.vertices[:, ids] - want[:, ids]).max() <= 1e-9 * L  # the handles exactly
    # the rest of the bar as closely as the solver reproduces a 92° turn (measured 0.84 % of its length)
    assert np.abs(out.vertices - want).max() <= RIGID_RTOL * L
    assert rep["mixing"]["fits"]["top"]["translation"] == pytest.approx(-np.asarray(d[0]))
    # the targets of the other alignments (no solve needed: the handles land exactly on their targets)
    traj = {n: handle_trajectory(target.vertices, handles(bar)[n]) for n in ("bottom", "top")}
    straj = {n: handle_trajectory(source.vertices, handles(bar)[n]) for n in ("bottom", "top")}
    for align in ("rigid", "none"):
        _, aligned, _ = mixing_targets(traj, straj, PAIRS, align)
        assert np.abs(aligned["top"] - want[:, bar.groups["top"]].mean(1)).max() > 0.1 * L, align


def test_rest_alignment_starts_the_target_handle_where_it_is():
    from meshseq.modes.mixing import align_trajectory

    src = np.cumsum(np.ones((10, 3)) * [0.1, -0.2, 0.05], axis=0) + [5.0, 5.0, 5.0]
    dst = np.zeros((10, 3)) + [1.0, 2.0, 3.0]
    s, R, t = align_trajectory(src, dst, "rest")
    assert s == 1.0 and np.array_equal(R, np.eye(3))
    assert np.allclose(src[0] + t, dst[0]) and np.allclose(src + t - (src[0] + t), src - src[0])
    from meshseq.errors import SpecError

    with pytest.raises(SpecError, match="mixing.align"):
        align_trajectory(src, dst, "anchored")
