"""The spacetime editor: invariants (identity, rigid motion), targets, baselines, smoothness, API."""

import numpy as np
import pytest

from meshseq.errors import SpecError, UsageError
from meshseq.pipeline import edit, edit_with_report
from meshseq.spacetime import Editor, HandleTarget
from meshseq.spec import editor_from_spec, editor_to_spec

# named tolerances (relative to the bounding-box diagonal)
IDENTITY_RTOL = 1e-8
TARGET_RTOL = 1e-9
RIGID_RTOL = 1e-9  # measured ~1e-14: rotations propagated in the root frame commute with rigid motions
#: output / input second difference per frame allowed by the no-jitter test
JITTER_RATIO = 1.05
#: the world-displacement foil misses the rigid answer by more than this (measured ~0.5)
FOIL_RTOL = 0.1


def diag(seq):
    V = seq.vertices[0]
    return float(np.linalg.norm(V.max(0) - V.min(0)))


def bar_handles(seq):
    return {"bottom": seq.groups["bottom"], "top": seq.groups["top"]}


def test_no_keyframes_gives_the_input_back(bar):
    res = Editor(bar, bar_handles(bar)).propagate()
    assert np.abs(res.sequence.vertices - bar.vertices).max() <= IDENTITY_RTOL * diag(bar)
    assert res.report["counts"]["frames_solved"] == 0


@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_keyframes_that_move_nothing_give_the_input_back(bar, weights):
    ed = Editor(bar, bar_handles(bar), weights=weights, iterations=3)
    ed.set_keyframe(2, {"top": HandleTarget(translate=[0, 0, 0])})
    ed.set_keyframe(8, {})
    out = ed.propagate().sequence.vertices
    assert np.abs(out - bar.vertices).max() <= IDENTITY_RTOL * diag(bar)


def test_the_solve_itself_reproduces_the_input_when_rotations_are_identity(bar):
    ed = Editor(bar, bar_handles(bar))
    sys_ = ed.system
    Vs = bar.vertices
    U = sys_.solve(Vs, np.broadcast_to(np.eye(3), Vs.shape + (3,)).copy(), Vs[:, sys_.constrained])
    assert np.abs(U - Vs).max() <= IDENTITY_RTOL * diag(bar)


@pytest.mark.parametrize("method", ["als", "subspace", "linear", "two_pass"])
def test_handles_are_at_their_targets_at_keyframes(bar, method):
    ed = Editor(bar, bar_handles(bar), keyframe_method=method, iterations=4)
    Rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    ed.set_keyframe(3, {"top": HandleTarget(translate=[0.6, -0.2, 0.1])})
    ed.set_keyframe(9, {"top": HandleTarget(position=[0.0, 2.2, 0.5], rotation=Rz)})
    res = ed.propagate()
    out = res.sequence.vertices
    top, bottom = bar.groups["top"], bar.groups["bottom"]
    d = diag(bar)
    c3 = bar.vertices[3, top].mean(0) + [0.6, -0.2, 0.1]
    assert np.linalg.norm(out[3, top].mean(0) - c3) <= TARGET_RTOL * d
    P9 = bar.vertices[9, top]
    goal = np.array([0.0, 2.2, 0.5]) + (P9 - P9.mean(0)) @ Rz.T
    assert np.abs(out[9, top] - goal).max() <= TARGET_RTOL * d
    # unlisted handles are held where the original has them
    for k in (3, 9):
        assert np.abs(out[k, bottom] - bar.vertices[k, bottom]).max() <= TARGET_RTOL * d
    assert max(res.report["constraint_error"]["keyframe_targets"].values()) <= TARGET_RTOL


@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_rigid_motion_input_edited_at_frame_0(rigid_seq, weights):
    seq, R, t = rigid_seq
    ed = Editor(seq, bar_handles(seq), weights=weights, iterations=6)
    ed.set_keyframe(0, {"top": HandleTarget(translate=[0.8, -0.3, 0.2])})
    out = ed.propagate().sequence.vertices
    expect = np.einsum("tij,nj->tni", R, out[0]) + t[:, None, :]
    err = np.abs(out - expect).max() / diag(seq)
    assert err <= RIGID_RTOL
    # the frame-0 edit is a real one
    assert np.abs(out[0] - seq.vertices[0]).max() > 0.1 * diag(seq)


def test_world_space_displacements_fail_the_rigid_test(rigid_seq):
    # the foil the rigid test is built against: world displacements copied to every frame
    seq, R, t = rigid_seq
    ed = Editor(seq, bar_handles(seq), iterations=6)
    ed.set_keyframe(0, {"top": HandleTarget(translate=[0.8, -0.3, 0.2])})
    out0 = ed.propagate().sequence.vertices[0]
    naive = seq.vertices + (out0 - seq.vertices[0])
    expect = np.einsum("tij,nj->tni", R, out0) + t[:, None, :]
    assert np.abs(naive - expect).max() / diag(seq) > FOIL_RTOL


@pytest.mark.parametrize("paths", ["rotations", "curve"])
def test_twist_bar_less_distortion_than_displacement_baseline(bar, paths):
    res, outs = {}, {}
    for prop in ("rotations", "displacement"):
        ed = Editor(bar, bar_handles(bar), propagation=prop, iterations=6, handle_paths=paths)
        ed.set_keyframe(0, {"top": HandleTarget(translate=[0.9, 0.0, 0.0])})
        r = ed.propagate()
        res[prop], outs[prop] = r.report["distortion"], r.sequence.vertices
    late = slice(6, None)
    ours = np.mean(res["rotations"]["per_frame"][late])
    base = np.mean(res["displacement"]["per_frame"][late])
    assert ours < 0.5 * base
    # the lower distortion is not bought by dropping the edit (an output that forgot it would have
    # distortion 0): eq. (5) keeps the top bent away by the full 0.9 in every late frame; the default
    # paths follow the propagated bend of the twisting bar, whose tip swings out a little less (0.82-0.88)
    top = bar.groups["top"]
    shift = np.linalg.norm(outs["rotations"][:, top].mean(1) - bar.vertices[:, top].mean(1), axis=1)
    assert np.all(shift[late] > (0.85 if paths == "curve" else 0.8))


def test_no_added_jitter_away_from_keyframes():
    # one edit in the middle of a longer twist: every frame moves as smoothly as the input
    from meshseq.datasets.twist_bar import twist_bar

    bar = twist_bar(frames=24, angle=120.0, cross_divisions=4, length_divisions=11)
    ed = Editor(bar, bar_handles(bar), iterations=6)
    ed.set_keyframe(12, {"top": HandleTarget(translate=[0.5, 0.0, 0.3])})
    rep = ed.propagate().report
    inner = range(1, 23)  # every frame with a second difference, the keyframe and its neighbours too
    s_in = np.array(rep["smoothness"]["input_per_frame"], dtype=float)[inner]
    s_out = np.array(rep["smoothness"]["output_per_frame"], dtype=float)[inner]
    # measured 1.013-1.016 everywhere (the bent bar sweeps a little faster); a jitter would stand out
    assert np.all(s_out <= JITTER_RATIO * s_in)


def test_outside_none_leaves_frames_outside_the_keyframes_untouched(bar):
    ed = Editor(bar, bar_handles(bar), outside="none", iterations=3)
    ed.set_keyframe(4, {"top": HandleTarget(translate=[0.5, 0, 0])})
    ed.set_keyframe(7, {"top": HandleTarget(translate=[0.5, 0, 0])})
    res = ed.propagate()
    out = res.sequence.vertices
    assert np.array_equal(out[:4], bar.vertices[:4]) and np.array_equal(out[8:], bar.vertices[8:])
    assert res.report["counts"]["frames_copied"] == 8


def test_influence_interval(bar):
    ed = Editor(bar, bar_handles(bar), iterations=3)
    ed.set_keyframe(5, {"top": HandleTarget(translate=[0.5, 0, 0])}, influence=(3, 7))
    out = ed.propagate().sequence.vertices
    assert np.array_equal(out[:3], bar.vertices[:3]) and np.array_equal(out[8:], bar.vertices[8:])
    assert np.abs(out[4] - bar.vertices[4]).max() > 0.01


def test_cotan_and_refinement_run(bar):
    dist = {}
    for refine in (0, 2):
        ed = Editor(bar, bar_handles(bar), weights="cotan", iterations=3, refine_iterations=refine)
        ed.set_keyframe(0, {"top": HandleTarget(translate=[0.4, 0, 0])})
        res = ed.propagate()
        assert np.isfinite(res.sequence.vertices).all()
        assert res.report["constraint_error"]["max"] <= TARGET_RTOL  # refinement holds the handles
        dist[refine] = np.array(res.report["distortion"]["per_frame"])
    assert res.report["counts"]["factorizations"] > 1  # cotan weights refactor per frame
    # the refinement is ALS against the original frame: it lowers the eq. (2) distortion of every frame
    assert np.all(dist[2][1:] <= dist[0][1:] * (1 + 1e-9))
    assert dist[2][1:].mean() < 0.99 * dist[0][1:].mean()


def test_local_translation_baseline_differs(bar):
    outs = {}
    for prop in ("rotations", "local_translation"):
        ed = Editor(bar, bar_handles(bar), propagation=prop, iterations=3)
        ed.set_keyframe(0, {"top": HandleTarget(translate=[0.5, 0, 0])})
        outs[prop] = ed.propagate().sequence.vertices
    assert np.abs(outs["rotations"] - outs["local_translation"]).max() > 1e-3


def test_to_spec_reproduces_propagate_exactly(bar):
    ed = Editor(bar, bar_handles(bar), iterations=4, outside="linear")
    Rx = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    ed.set_keyframe(2, {"top": HandleTarget(translate=[0.3, 0.1, 0.0])})
    ed.set_keyframe(8, {"top": HandleTarget(position=[0.1, 2.9, 0.2], rotation=Rx)}, influence=(5, 11))
    ed.solve_keyframe(2, iterations=1)  # a drag in between must not change the final result
    a = ed.propagate().sequence.vertices
    b = edit(bar, editor_to_spec(ed))
    assert np.array_equal(a, b.vertices)
    c = editor_from_spec(bar, editor_to_spec(ed)).propagate().sequence.vertices
    assert np.array_equal(a, c)


def test_solve_keyframe_warm_start_and_editing_api(bar):
    ed = Editor(bar, {"top": bar.groups["top"]})
    ed.add_handle("bottom", bar.groups["bottom"])
    ed.set_keyframe(4, {"top": HandleTarget(translate=[0.2, 0, 0])})
    U1 = ed.solve_keyframe(4, iterations=2)
    ed.set_keyframe(4, {"top": HandleTarget(translate=[0.25, 0, 0])})
    U2 = ed.solve_keyframe(4, iterations=2)
    top = bar.groups["top"]
    assert np.allclose(U2[top].mean(0) - bar.vertices[4, top].mean(0), [0.25, 0, 0])
    assert not np.allclose(U1, U2)
    assert ed.keyframes == [4]
    ed.remove_keyframe(4)
    assert ed.keyframes == []
    ed.remove_handle("bottom")
    assert list(ed.handles) == ["top"]


def test_usage_errors(bar):
    with pytest.raises(UsageError, match="weights: expected one of"):
        Editor(bar, {}, weights="harmonic")
    ed = Editor(bar, bar_handles(bar))
    with pytest.raises(UsageError, match=r"frame: expected a frame in 0\.\.11, got 12"):
        ed.set_keyframe(12, {})
    with pytest.raises(UsageError, match="unknown handle 'nose'"):
        ed.set_keyframe(1, {"nose": HandleTarget()})
    with pytest.raises(UsageError, match="shares vertices with handle 'top'"):
        ed.add_handle("overlap", bar.groups["top"][:3])
    with pytest.raises(UsageError, match="out of range"):
        ed.add_handle("far", [10**6])
    with pytest.raises(UsageError, match="is not a keyframe"):
        ed.remove_keyframe(3)
    with pytest.raises(UsageError, match="at most one of translate, position"):
        HandleTarget(translate=[0, 0, 0], position=[0, 0, 0])
    # no handles at all: nothing can move, the input comes back
    e2 = Editor(bar, {})
    e2.set_keyframe(1, {})
    assert np.array_equal(e2.propagate().sequence.vertices, bar.vertices)


def test_spec_errors_on_the_sequence(bar):
    spec = {"version": 1, "handles": {"top": {"group": "nose"}}}
    with pytest.raises(SpecError, match=r"handles\.top\.group: unknown group 'nose' \(expected one of: bottom, middle, top\)"):
        edit(bar, spec)
    spec = {"version": 1, "handles": {"top": {"group": "top"}}, "keyframes": [{"frame": 40}]}
    with pytest.raises(SpecError, match=r"keyframes\[0\]\.frame: expected a frame in 0\.\.11, got 40"):
        edit(bar, spec)
    spec = {"version": 1, "handles": {"a": {"sphere": {"center": [50, 50, 50], "radius": 0.1}}}}
    with pytest.raises(SpecError, match=r"handles\.a\.sphere: no vertex within radius"):
        edit(bar, spec)
    spec = {"version": 1, "handles": {"a": {"group": "top"}, "b": {"vertices": [int(bar.groups["top"][0])]}}}
    with pytest.raises(SpecError, match=r"handles\.b: handles 'a' and 'b' share 1 vertex"):
        edit(bar, spec)


def test_sphere_handles_and_report(bar):
    top = bar.vertices[0, bar.groups["top"]].mean(0)
    spec = {"version": 1, "solver": {"iterations": 3},
            "handles": {"tip": {"sphere": {"frame": 0, "center": top.tolist(), "radius": 0.3}},
                        "base": {"group": "bottom"}},
            "keyframes": [{"frame": 6, "handles": {"tip": {"translate": [0.2, 0, 0]}}}]}
    seq, rep = edit_with_report(bar, spec)
    assert seq.n_frames == bar.n_frames
    for key in ("constraint_error", "distortion", "smoothness", "timings", "counts"):
        assert key in rep
    assert len(rep["distortion"]["per_frame"]) == bar.n_frames
    assert rep["counts"]["frames_solved"] == bar.n_frames - 1
    assert {"keyframes", "trajectories", "reconstruction", "total"} <= set(rep["timings"])


def test_solved_rotation_handle_energy_decreases_with_iterations(bar):
    d = []
    for its in (1, 2, 4, 8, 16):
        ed = Editor(bar, bar_handles(bar), iterations=its, keyframe_init="linear")
        ed.set_keyframe(5, {"top": HandleTarget(translate=[0.8, -0.2, 0.0])})
        U = ed.solve_keyframe(5, init="method")
        d.append(ed.system.distortion(bar.vertices[5:6], U[None])[0])
        top = bar.groups["top"]
        assert np.linalg.norm(U[top].mean(0) - bar.vertices[5, top].mean(0) - [0.8, -0.2, 0]) < 1e-12
    assert all(b <= a * (1 + 1e-9) for a, b in zip(d, d[1:]))
    assert d[-1] < 0.9 * d[0]


def test_a_component_without_handles_is_anchored_and_comes_back(bar):
    # the deformer refuses a component with no constrained vertex (ConstraintError); the Editor holds one
    # vertex of such a component where the input has it, so an untouched second bar is left as it was.
    # keyframe_init="linear": the subspace start's control mesh encloses both bars and couples them
    # (the untouched bar then moves by ~1e-5 of the diagonal, which ALS repairs only slowly)
    from meshseq.sequence import MeshSequence

    n = bar.n_vertices
    seq = MeshSequence(np.concatenate([bar.vertices, bar.vertices + [3.0, 0, 0]], axis=1),
                       np.vstack([bar.faces, bar.faces + n]))
    ed = Editor(seq, bar_handles(bar), iterations=4, keyframe_init="linear")
    ed.set_keyframe(5, {"top": HandleTarget(translate=[0.4, 0.0, 0.0])})
    out = ed.propagate().sequence.vertices
    assert np.all(np.isfinite(out))
    assert np.abs(out[:, n:] - seq.vertices[:, n:]).max() <= IDENTITY_RTOL * diag(seq)
    top = bar.groups["top"]
    assert np.allclose(out[5, top].mean(0) - seq.vertices[5, top].mean(0), [0.4, 0, 0], atol=TARGET_RTOL * diag(seq))


@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_degenerate_faces_stay_finite_through_propagation(weights):
    # a zero-area face and a sliver (tests/deform/meshes.py) in a twisting tube: keyframe ALS, local frames,
    # propagated rotations, reconstruction and refinement all stay finite and the handles land
    from meshhelpers import cylinder, with_degenerate
    from meshseq.sequence import MeshSequence

    V, F = with_degenerate(*cylinder())
    z = V[:, 2]
    Vs = np.stack([np.c_[V[:, 0] * np.cos(a * z) - V[:, 1] * np.sin(a * z),
                         V[:, 0] * np.sin(a * z) + V[:, 1] * np.cos(a * z), z] for a in np.linspace(0, 1, 6)])
    seq = MeshSequence(Vs, F)
    ed = Editor(seq, {"bottom": np.flatnonzero(z < 0.05), "top": np.flatnonzero(z > 0.95)}, weights=weights,
                iterations=4, refine_iterations=1)
    ed.set_keyframe(2, {"top": HandleTarget(translate=[0.3, 0, 0])})
    res = ed.propagate()
    assert np.all(np.isfinite(res.sequence.vertices))
    assert np.all(np.isfinite(res.report["distortion"]["per_frame"]))
    assert res.report["constraint_error"]["max"] <= TARGET_RTOL
    assert max(res.report["constraint_error"]["keyframe_targets"].values()) <= TARGET_RTOL
