"""The Editor's caches: every change of handles / options / sequence / keyframes drops what it invalidates.

Each test edits once (filling the caches), changes one thing, edits again, and compares with a fresh
Editor built directly with the changed setup (an independent computation: no cache carried over).  A
cache left stale makes the second edit differ from the fresh one.
"""

import numpy as np
import pytest

from meshseq.errors import UsageError
from meshseq.geometry.control import cached_control_mesh
from meshseq.sequence import MeshSequence
from meshseq.spacetime import Editor, HandleTarget

#: the changed edit must differ from the one before by more than this (relative to the diagonal): the
#: change matters, so a stale cache would show
CHANGE_RTOL = 1e-4
#: and equal the fresh editor's to round-off
SAME_RTOL = 1e-12


def diag(seq):
    V = seq.vertices[0]
    return float(np.linalg.norm(V.max(0) - V.min(0)))


def handles(seq):
    return {"bottom": seq.groups["bottom"], "top": seq.groups["top"]}


def keyframes(ed, dx=0.6):
    ed.set_keyframe(4, {"top": HandleTarget(translate=[dx, -0.2, 0.1])})
    ed.set_keyframe(9, {"top": HandleTarget(translate=[0.0, 0.3, -0.4])})


def fresh(seq, hs, **options):
    ed = Editor(seq, hs, **options)
    keyframes(ed)
    return ed.propagate(report=False).sequence.vertices


def check_changed(before, after, expected, seq):
    d = diag(seq)
    assert np.abs(after - before).max() > CHANGE_RTOL * d, "the change should alter the edit"
    assert np.abs(after - expected).max() <= SAME_RTOL * d


def test_adding_a_handle_drops_the_system_and_the_keyframe_solutions(bar):
    ed = Editor(bar, handles(bar), iterations=3)
    keyframes(ed)
    before = ed.propagate(report=False).sequence.vertices
    mid = bar.groups["middle"]
    ed.add_handle("middle", mid)
    after = ed.propagate(report=False).sequence.vertices
    check_changed(before, after, fresh(bar, {**handles(bar), "middle": mid}, iterations=3), bar)


def test_removing_a_handle_drops_the_system(bar):
    hs = {**handles(bar), "middle": bar.groups["middle"]}
    ed = Editor(bar, hs, iterations=3)
    keyframes(ed)
    before = ed.propagate(report=False).sequence.vertices
    ed.remove_handle("middle")
    after = ed.propagate(report=False).sequence.vertices
    check_changed(before, after, fresh(bar, handles(bar), iterations=3), bar)


@pytest.mark.parametrize("option, value", [("weights", "cotan"), ("iterations", 1), ("keyframe_init", "subspace"),
                                           ("keyframe_method", "linear")])
def test_changing_an_option_drops_what_depends_on_it(bar, option, value):
    ed = Editor(bar, handles(bar), iterations=3)
    keyframes(ed)
    before = ed.propagate(report=False).sequence.vertices
    setattr(ed, option, value)
    assert getattr(ed.options, option) == value
    after = ed.propagate(report=False).sequence.vertices
    check_changed(before, after, fresh(bar, handles(bar), **{"iterations": 3, option: value}), bar)


def test_the_weights_rebuild_the_factored_system(bar):
    ed = Editor(bar, handles(bar))
    sys_ = ed.system
    ed.chunk_frames = 8  # an option the system does not depend on keeps it
    assert ed.system is sys_
    ed.weights = "cotan"
    assert ed.system is not sys_ and ed.system.weights == "cotan"


def test_a_new_control_mesh_drops_the_transfer_and_the_subspace_starts(bar):
    V0 = bar.vertices[0]
    Vc, Fc = cached_control_mesh(V0, bar.faces)
    c = V0.mean(axis=0)
    big = ((Vc - c) * 1.5 + c, Fc)  # another enclosing cage: other mean value coordinates, other start
    ed = Editor(bar, handles(bar), iterations=1, keyframe_init="subspace")
    keyframes(ed)
    before = ed.propagate(report=False).sequence.vertices
    ed.options = ed.options.replace(control_mesh=big)
    after = ed.propagate(report=False).sequence.vertices
    check_changed(before, after, fresh(bar, handles(bar), iterations=1, keyframe_init="subspace",
                                       control_mesh=big), bar)


def test_changed_targets_and_a_removed_keyframe_are_solved_again(bar):
    ed = Editor(bar, handles(bar), iterations=3)
    keyframes(ed)
    before = ed.propagate(report=False).sequence.vertices
    keyframes(ed, dx=-0.5)  # the same keyframes, other targets
    after = ed.propagate(report=False).sequence.vertices
    expected = Editor(bar, handles(bar), iterations=3)
    keyframes(expected, dx=-0.5)
    check_changed(before, after, expected.propagate(report=False).sequence.vertices, bar)
    ed.remove_keyframe(9)
    expected.remove_keyframe(9)
    np.testing.assert_allclose(ed.propagate(report=False).sequence.vertices,
                               expected.propagate(report=False).sequence.vertices, rtol=0, atol=SAME_RTOL * diag(bar))


def test_a_new_sequence_drops_every_cache(bar):
    ed = Editor(bar, handles(bar), iterations=3, keyframe_init="subspace")
    keyframes(ed)
    before = ed.propagate(report=False).sequence.vertices
    other = MeshSequence(bar.vertices * [1.0, 1.3, 1.0], bar.faces, groups=bar.groups)
    ed.seq = other
    after = ed.propagate(report=False).sequence.vertices
    check_changed(before, after, fresh(other, handles(bar), iterations=3, keyframe_init="subspace"), bar)


def test_a_sequence_too_short_for_the_keyframes_is_refused(bar):
    ed = Editor(bar, handles(bar))
    keyframes(ed)
    with pytest.raises(UsageError, match="seq: expected at least 10 frames"):
        ed.seq = bar.replace(vertices=bar.vertices[:5])
    with pytest.raises(UsageError, match="seq: expected a MeshSequence"):
        ed.seq = bar.vertices
