"""The §4 modes' solve by propagation (issue 9 item 6): a few keyframes, the other frames by eq. (1)
with the propagated rotations and the mode's handle positions; and rotation filtering of tracks that
turn further than half a turn."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.advanced import apply
from meshseq.modes import _solve
from meshseq.modes._solve import edit_demand, propagation_keys, rekey_frames, solve_targets
from meshseq.datasets import twist_bar
from meshseq.modes.footprints.detect import detect_footprints
from meshseq.modes.signal import cartoon_filter, filter_rotations, gaussian_smooth
from meshseq.rotations.quaternion import log_to_matrix
from meshseq.spacetime.quality import measure

FEET = ["foot_l", "foot_r"]


def _about_z(theta):
    """Rotations by ``theta`` radians about z (the logs are quaternion logs: half the angle)."""
    return log_to_matrix(np.outer(np.asarray(theta) / 2, [0.0, 0.0, 1.0]))


@pytest.mark.parametrize("filt", [lambda X: gaussian_smooth(X, 2.0), lambda X: cartoon_filter(X, 2.0, 3.0)],
                         ids=["gaussian", "cartoon"])
def test_filter_rotations_of_a_track_turning_twice_is_the_filtered_angle(filt):
    # rotations about one axis commute, so filtering the track is filtering its (unwrapped) angle:
    # an independent scalar computation, at every frame including the mirrored ends
    t = np.arange(120.0)
    # two whole turns, speeding up, with a wobble (within the filter's reach of 8 frames it turns < 180°)
    theta = 4 * np.pi * (t / 119) ** 2 + 0.3 * np.sin(t / 3)
    got = filter_rotations(_about_z(theta), filt)
    want = _about_z(filt(theta[:, None])[:, 0])
    assert np.abs(got - want).max() < 1e-9
    assert np.abs(got - _about_z(theta)).max() > 1e-2  # the filter did something


def test_propagation_keys_keep_ends_footprint_bounds_peaks_and_spacing():
    frames = range(3, 40)
    d = np.zeros(40)
    d[21] = 2.0
    d[30] = 0.1  # below a quarter of the largest: not a peak
    keys = propagation_keys(frames, must=[10, 17, 50], demand=d).tolist()
    assert keys[0] == 3 and keys[-1] == 39
    assert {10, 17, 21} <= set(keys) and 50 not in keys and 30 not in keys
    assert max(np.diff(keys)) <= _solve.KEY_SPACING


def test_edit_demand_is_zero_for_a_rigid_motion_and_the_offset_otherwise():
    rng = np.random.default_rng(3)
    P = rng.normal(size=(4, 30, 3))
    R = _about_z(np.array([0.0, 0.5, 1.0, 2.0]))
    X = np.einsum("tij,tnj->tni", R, P) + [1.0, 2.0, 3.0]
    assert edit_demand(P, X).max() < 1e-12
    X[:, :15] += [0.0, 0.0, 0.2]  # half of the points move apart from the others: not rigid
    assert np.all(edit_demand(P, X) > 0.05)


def test_rekey_frames_takes_the_top_of_each_bump_above_the_keyframes_largest():
    d = np.full(40, 1.0)
    d[[0, 20, 39]] = [1.0, 2.0, 1.0]  # keyframes: the largest is 2
    d[[7, 8, 9]] = [2.9, 3.1, 2.95]  # one bump above 1.4 x 2: its top only
    d[30] = 2.7  # below 2.8: not re-keyed
    d[34] = 2.81
    assert rekey_frames(d, [0, 20, 39], np.arange(40)).tolist() == [8, 34]
    assert rekey_frames(d, [0, 20, 39], np.arange(40), above=1.6).tolist() == []
    assert rekey_frames(d, [0, 20, 39], [0, 20, 39]).tolist() == []  # only in-between frames
    assert rekey_frames(np.zeros(40), [0, 39], np.arange(40)).tolist() == []  # nothing to compare with


def test_a_frame_propagated_far_worse_than_the_keyframes_becomes_one(monkeypatch):
    """The keys come from the targets (edit_demand) before any solve; a frame whose propagated solution is
    then far more distorted than every keyframe's (here: a sharp twist at frame 6, between keys 0 and 12)
    is solved as a keyframe and only the frames between its neighbouring keys are solved again."""
    seq = twist_bar(frames=13, cross_divisions=4, length_divisions=12)
    h = {"top": seq.groups["top"], "bottom": seq.groups["bottom"]}
    targets = {k: {"top": (seq.vertices[k, h["top"]].mean(0),
                           _about_y(np.radians(10) * k / 12 + np.radians(70) * np.exp(-((k - 6) / 1.5) ** 2))),
                   "bottom": (seq.vertices[k, h["bottom"]].mean(0), np.eye(3))} for k in range(13)}
    monkeypatch.setattr(_solve, "propagation_keys", lambda frames, must=(), spacing=8, demand=None: np.array([0, 12]))
    default = _solve.REKEY_ROUNDS
    monkeypatch.setattr(_solve, "REKEY_ROUNDS", 0)
    bare, rep0 = solve_targets(seq, h, targets)
    assert rep0["keyframes"] == [0, 12] and rep0["advanced_rekeyed"] == []
    assert measure(seq, bare, [0, 12])["distortion"]["inbetween_over_keyframes"] > 5
    monkeypatch.setattr(_solve, "REKEY_ROUNDS", default)  # the default re-keys
    out, rep = solve_targets(seq, h, targets)
    assert rep["advanced_rekeyed"] == [6] and rep["keyframes"] == [0, 6, 12]
    assert measure(seq, out, rep["keyframes"])["distortion"]["inbetween_over_keyframes"] <= 1.5
    assert np.array_equal(out.vertices[[0, 12]], bare.vertices[[0, 12]])  # the old keyframes kept
    for ids in h.values():  # the handles on their targets at every frame
        assert np.abs(out.vertices[:, ids] - bare.vertices[:, ids]).max() < 1e-9 * seq.diagonal


def test_a_folded_keyframe_is_unfolded_by_the_local_repair(monkeypatch):
    """The keyframe ALS's own fold repair (rotation smoothing) leaves folds that a mode's constraints force
    (the horse mixing collapse: 53 at keyframe 47); the modes run the in-between frames' local repair
    (spacetime.refine.LocalRepair) on their keyframes too.  Here a keyframe comes back from the solver with
    a free vertex pushed through the bar's opposite face (its triangles turned over)."""
    from meshseq.spacetime.editor import Editor
    from meshseq.spacetime.quality import folded_faces

    seq = twist_bar(frames=13, cross_divisions=4, length_divisions=12)
    h, targets = _twist_targets(seq)
    monkeypatch.setattr(_solve, "propagation_keys", lambda frames, must=(), spacing=8, demand=None: np.array([0, 6, 12]))
    y = seq.vertices[6, :, 1]
    mid = np.flatnonzero(np.abs(y - np.median(y)) == np.abs(y - np.median(y)).min())[0]
    axis = seq.vertices[6][np.abs(y - y[mid]) < 1e-9].mean(0)
    solutions = Editor.keyframe_solutions

    def folded(self, frames=None):
        U, R = solutions(self, frames)
        U = U.copy()
        k = list(frames).index(6)
        U[k, mid] = axis + 1.8 * (axis - U[k, mid])  # through the axis to beyond the other side
        injected.append(folded_faces(seq.vertices[[6]], U[[k]], seq.faces)[0])
        return U, R

    injected = []

    monkeypatch.setattr(Editor, "keyframe_solutions", folded)
    out, rep = solve_targets(seq, h, targets)
    assert rep["keyframes"] == [0, 6, 12]
    assert injected and injected[0] >= 4
    assert folded_faces(seq.vertices[[6]], out.vertices[[6]], seq.faces)[0] == 0
    for name, ids in h.items():  # the handles stay on their targets
        assert np.abs(out.vertices[6, ids].mean(0) - targets[6][name][0]).max() < 1e-9 * seq.diagonal
    # a keyframe folded over more than KEY_FOLDS_MAX triangles is left alone (not a local fold)
    monkeypatch.setattr(_solve, "KEY_FOLDS_MAX", injected[0] - 1)
    left, _ = solve_targets(seq, h, targets)
    assert folded_faces(seq.vertices[[6]], left.vertices[[6]], seq.faces)[0] > 0


def _twist_targets(seq, degrees=60.0):
    """The twist bar's top turned a further ``degrees`` about the bar's axis, growing over the frames
    (a smooth ramp), its bottom held: per-frame targets as a mode makes them."""
    h = {"top": seq.groups["top"], "bottom": seq.groups["bottom"]}
    T = seq.n_frames
    targets = {}
    for k in range(T):
        a = np.radians(degrees) * (np.sin(np.pi * k / (T - 1)) ** 2)
        R = _about_y(a)
        targets[k] = {"top": (seq.vertices[k, h["top"]].mean(0), R),
                      "bottom": (seq.vertices[k, h["bottom"]].mean(0), np.eye(3))}
    return h, targets


def _about_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def test_propagated_frames_meet_the_mode_targets_and_match_every_frame_keyed():
    seq = twist_bar(frames=33)
    h, targets = _twist_targets(seq)
    out, rep = solve_targets(seq, h, targets)
    assert rep["advanced_keys"] == "propagate"
    keys = rep["keyframes"]
    assert 2 < len(keys) < seq.n_frames / 2
    ref, rep_every = solve_targets(seq, h, targets, keys="every")
    assert rep_every["advanced_keys"] == "every" and len(rep_every["keyframes"]) == seq.n_frames
    between = np.setdiff1d(np.arange(seq.n_frames), keys)
    # the handles where the targets put them, at in-between frames too (every-frame keyframes as the reference)
    for ids in h.values():
        assert np.abs(out.vertices[between][:, ids] - ref.vertices[between][:, ids]).max() < 1e-9 * seq.diagonal
    # the free vertices: the propagated rotations alone (no refinement) give nearly the fully solved
    # in-between frames (the middle of the bar twists with the top): RMS gap 6 % of the edit; with the
    # input's rotations instead (propagation removed) 42 %
    bare, _ = solve_targets(seq, h, targets, {"refine_target": 0})
    gap = np.linalg.norm(bare.vertices[between] - ref.vertices[between], axis=2)
    moved = np.linalg.norm(ref.vertices[between] - seq.vertices[between], axis=2)
    assert moved.max() > 0.1 * seq.diagonal
    assert np.sqrt((gap ** 2).mean()) < 0.15 * np.sqrt((moved ** 2).mean())
    q = measure(seq, out, keys)
    assert q["distortion"]["inbetween_over_keyframes"] <= 1.5
    assert q["folded_faces"]["beyond_input"]["max"] == 0
    # (twisting a bar by ARAP shrinks it, 0.82 of its volume here, either way: the same shape)
    q_every = measure(seq, ref, keys)
    assert abs(q["volume_ratio"]["min"] - q_every["volume_ratio"]["min"]) < 0.01


def test_a_footprint_filter_plants_its_feet_between_keyframes(biped):
    seq, _ = biped
    spec = {"version": 1, "handles": {n: {"group": n} for n in FEET},
            "filter": {"kind": "cartoon", "sigma": 2.0, "strength": 3.0, "feet": FEET}}
    out, rep = apply(seq, spec)
    assert rep["advanced_keys"] == "propagate" and len(rep["keyframes"]) < seq.n_frames / 2
    keys = set(rep["keyframes"])
    for n in FEET:
        for f in detect_footprints(seq, seq.groups[n], n):
            assert {f.start, f.end} <= keys  # a footprint's first and last frame are keyframes
            got = out.vertices[f.start:f.end + 1, seq.groups[n]].mean(1)
            assert np.abs(got - f.position).max() < 1e-9 * seq.diagonal


def test_solved_rotations_fall_back_to_every_frame_keyed(biped):
    seq, _ = biped
    h = {n: seq.groups[n] for n in FEET}
    targets = {k: {"foot_l": (seq.vertices[k, h["foot_l"]].mean(0) + [0, 0.02, 0], None)} for k in range(seq.n_frames)}
    _, rep = solve_targets(seq, h, targets)
    assert rep["advanced_keys"] == "every"  # a rotation to solve has no boundary condition between keyframes
