"""The propagation's progress callback hears every stage and its steps (issue #16: the studio showed
nothing new for 12-22 s during set-up, refinement and fold repair), and a callback that counts
frames only gets exactly what it got before stages existed."""

import numpy as np

from meshseq.spacetime import Editor, HandleTarget
from meshseq.spacetime.editor import staged_progress

ORDER = ["keyframes", "handle paths", "rotations", "rotation paths", "frames", "refinement", "fold check", "fold repair", "report"]


def _edit(bar, **options):
    ed = Editor(bar, {"bottom": bar.groups["bottom"], "top": bar.groups["top"]}, iterations=3, chunk_frames=4,
                refine_target=0.3, **options)
    ed.set_keyframe(3, {"top": HandleTarget(translate=[0.3, 0, 0])})
    ed.set_keyframe(8, {"top": HandleTarget(translate=[0, 0.3, 0])})
    return ed


def test_a_staged_callback_hears_every_stage_in_order_and_the_frames_add_up(bar):
    calls = []
    res = _edit(bar).propagate(progress=lambda n, total=None, stage=None, part=None: calls.append((n, total, stage, part)))
    stages = [c[2] for c in calls]
    seen = list(dict.fromkeys(stages))
    # every stage the library runs, in the order it runs them (fold repair only where something folds)
    assert seen == [s for s in ORDER if s in seen], seen
    for s in ("keyframes", "handle paths", "rotations", "frames", "refinement", "fold check", "report"):
        assert s in seen, (s, seen)
    assert seen[-1] == "report"
    # the frames: one total, then counts that add up to the frames solved, one call per chunk
    frames = [c for c in calls if c[2] == "frames"]
    assert frames[0][:2] == (0, bar.n_frames - 2)
    assert sum(c[0] for c in frames) == res.report["counts"]["frames_solved"] == bar.n_frames - 2
    assert len(frames) == 1 + int(np.ceil((bar.n_frames - 2) / 4))
    # stage notes carry no frames; their parts count up to their totals
    assert all(c[0] == 0 for c in calls if c[2] != "frames")
    for s in ("refinement", "fold check"):
        parts = [c[3] for c in calls if c[2] == s]
        assert parts and all(p is not None for p in parts)
        done = [p[0] for p in parts]
        assert done == sorted(done) and all(p[1] == parts[0][1] for p in parts), parts
    ref = [c[3] for c in calls if c[2] == "refinement"]
    assert ref[-1][0] == ref[-1][1] > 0  # refine_target 0.3: some frames are refined, all reported
    rp = [c[3] for c in calls if c[2] == "rotation paths"]
    assert rp and rp[0] == (0, bar.n_frames - 2) and rp[-1] == (bar.n_frames - 2,) * 2, rp  # per chunk of 4
    assert len(rp) == 1 + int(np.ceil((bar.n_frames - 2) / 4))
    chk = [c[3] for c in calls if c[2] == "fold check"]
    assert chk[-1][1] == bar.n_frames - 2 and len(chk) == int(np.ceil((bar.n_frames - 2) / 4))


def test_a_callback_that_counts_frames_gets_what_it_always_got(bar):
    old, kw = [], []
    _edit(bar).propagate(progress=lambda n, total=None: old.append((n, total)))
    _edit(bar).propagate(progress=lambda n, total=None, **more: kw.append((n, total, more.get("stage"))))
    assert old[0] == (0, bar.n_frames - 2) and all(t is None for _, t in old[1:])
    assert sum(n for n, _ in old) == bar.n_frames - 2
    # the same frame calls, in the same order, inside the staged stream
    assert [(n, t) for n, t, s in kw if s == "frames"] == old
    assert len(kw) > len(old)


def test_staged_progress_wraps_once_and_accepts_none():
    f = staged_progress(None)
    f(3, stage="report")  # does nothing, raises nothing
    seen = []
    g = staged_progress(lambda n, total=None, stage=None: seen.append((n, total, stage)))
    assert staged_progress(g) is g
    g(0, stage="keyframes", part=(0, 2))  # part is dropped for a callback without it
    g(0, total=5, stage="frames")
    assert seen == [(0, None, "keyframes"), (0, 5, "frames")]
