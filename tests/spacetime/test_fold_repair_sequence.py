"""Fold repair of in-between frames (issue 9, fourth pass): refine._repair_frames and the coherent path of
refine.repair_folds.  Each test fails when its stage is removed or reversed.

Folds are counted here from scratch (face normals of the input against the output)."""

import numpy as np

from meshseq.pipeline import edit_with_report
from meshseq.spacetime.reconstruct import FrameSystem
from meshseq.spacetime.refine import _repair_frames, repair_folds

from meshhelpers import flipped_triangles as _folds, rot_x as _rot_x


def _system(bar):
    con = np.concatenate([bar.groups["bottom"], bar.groups["top"]])
    return FrameSystem(bar.faces, bar.n_vertices, con)


def _folded(sys_, V, k=6):
    """``V`` reconstructed with the rotations of ``k`` vertices near its middle turned by 180 degrees."""
    mid = np.argmin(np.linalg.norm(V - V.mean(axis=0), axis=1))
    patch = np.argsort(np.linalg.norm(V - V[mid], axis=1))[:k]
    R = np.broadcast_to(np.eye(3), V.shape + (3,)).copy()
    R[patch] = _rot_x(np.pi)
    return sys_.solve(V[None], R[None], V[None, sys_.constrained])[0]


def test_sequence_repair_unfolds_the_folded_frame_and_leaves_its_neighbours_unfolded(bar):
    Vs, F = bar.vertices, bar.faces
    sys_ = _system(bar)
    out = Vs.copy()
    out[5] = _folded(sys_, Vs[5])
    assert _folds(Vs[5], out[5], F) > 0
    frames = np.arange(1, Vs.shape[0] - 1)
    changed, left = _repair_frames(sys_, Vs, out, frames, 4)
    assert 5 in changed.tolist() and left.sum() == 0
    assert all(_folds(Vs[t], out[t], F) == 0 for t in range(Vs.shape[0]))
    # frames outside ``frames`` are never touched; handles stay put
    assert np.array_equal(out[0], Vs[0]) and np.array_equal(out[-1], Vs[-1])
    assert np.array_equal(out[:, sys_.constrained], Vs[:, sys_.constrained])


def test_sequence_repair_ignores_triangles_the_input_turns_over_itself(bar):
    # the input flips the patch between frames 4 and 5 (frame 5 is the folded reconstruction of frame 4):
    # the output at 4, folded like the input at 5, is no fold "beyond the input's" and is left as it is
    Vs = bar.vertices.copy()
    F = bar.faces
    sys_ = _system(bar)
    Vs[5] = _folded(sys_, Vs[4])
    out = Vs.copy()
    out[4] = Vs[5]
    assert _folds(Vs[4], out[4], F) > 0
    before = out.copy()
    changed, left = _repair_frames(sys_, Vs, out, np.array([4]), 4)
    assert changed.size == 0 and left[4] == 0
    assert np.array_equal(out, before)


def test_coherent_repair_keeps_the_round_with_fewest_folds(bar):
    # a fold counter scripted to report 3 folds, then 1 after round 1, then 2, 2, 2: the answer must be
    # round 1's positions for every frame (not the last round's, nor a per-frame mix)
    Vs, F = bar.vertices[:3], bar.faces
    sys_ = _system(bar)
    out = np.stack([_folded(sys_, V) for V in Vs])
    script = iter([3, 1, 2, 2, 2, 2, 2])
    seen = []

    def folds(rows, X):
        seen.append(X.copy())
        k = next(script)
        m = np.zeros((len(rows), F.shape[0]), bool)
        m[0, :k] = True  # all the folds counted on the first frame of the chunk
        return m

    seeds = np.zeros((3, F.shape[0]), bool)
    seeds[:, 0] = True
    U, _, left = repair_folds(sys_, Vs, out, folds, seeds=seeds)
    assert len(seen) >= 3 and left.sum() == 1
    assert np.array_equal(U, seen[1])  # seen[0]: the input itself, seen[1]: round 1


def test_report_times_the_fold_repair_as_part_of_the_reconstruction(bar):
    top = bar.vertices[0, bar.groups["top"]].mean(0)
    spec = {"version": 1,
            "handles": {"tip": {"sphere": {"frame": 0, "center": top.tolist(), "radius": 0.3}},
                        "base": {"group": "bottom"}},
            "keyframes": [{"frame": 6, "handles": {"tip": {"translate": [0.2, 0, 0]}}}]}
    t = edit_with_report(bar, spec, report=False)[1]["timings"]
    assert 0.0 <= t["fold_repair"] <= t["reconstruction"] <= t["total"]
    assert "fold_repair" not in edit_with_report(bar, spec, report=False, refine_target=0)[1]["timings"]
