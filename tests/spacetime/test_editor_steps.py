"""The Editor's public steps (``keyframe_solutions``, ``moved_handles``, ``chunk_size``, ``reconstruct``): what the
streamed edit (``spec/stream.py``) and the modes' many-target solve (``modes/_solve.py``) run instead of
:meth:`Editor.propagate`.  Put together with the public functions of :mod:`meshseq.spacetime.propagation` they
must give what ``propagate`` gives, and a still pose must come back as it is."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq import MeshSequence
from meshseq.core.errors import UsageError
from meshseq.spacetime.editor import CHUNK_ENTRIES, Editor
from meshseq.spacetime.handles import HandleTarget
from meshseq.spacetime.paths import RotationPaths
from meshseq.spacetime.propagation import handle_curves, key_values, reached_frames
from meshseq.spacetime.roots import sequence_root_frames
from meshhelpers import cylinder, rot_x


def _sequence(T: int = 9):
    V, F = cylinder(nu=8, nv=7, capped=True)
    # a tube that slides and sways: every frame a different rigid pose
    Vs = np.stack([V @ rot_x(0.05 * np.sin(t)).T + [0.04 * t, 0.0, 0.01 * t] for t in range(T)])
    bottom = np.flatnonzero(np.isclose(V[:, 2], 0.0) & (np.linalg.norm(V[:, :2], axis=1) > 0.1))
    top = np.flatnonzero(np.isclose(V[:, 2], 1.0) & (np.linalg.norm(V[:, :2], axis=1) > 0.1))
    return MeshSequence(Vs, F), {"bottom": bottom, "top": top}


def _editor(**kw):
    seq, handles = _sequence()
    ed = Editor(seq, handles, refine_target=0.0, **kw)
    ed.set_keyframe(3, {"top": HandleTarget(translate=[0.25, 0.0, -0.05], rotation=rot_x(0.4)), "bottom": HandleTarget()})
    ed.set_keyframe(7, {"top": HandleTarget(translate=[-0.1, 0.15, 0.0]), "bottom": HandleTarget()})
    return ed


@pytest.mark.parametrize("handle_paths", ["curve", "rotations"])
def test_the_public_steps_put_together_give_propagate(handle_paths):
    ed = _editor(handle_paths=handle_paths)
    Vs, F = ed.seq.vertices, ed.seq.faces
    T = Vs.shape[0]
    kf = np.asarray(ed.keyframes)
    Uk, Rk = ed.keyframe_solutions()
    assert Uk.shape == (2, ed.seq.n_vertices, 3) and Rk.shape == (2, ed.seq.n_vertices, 3, 3)
    sys_ = ed.system
    con = sys_.constrained
    C, reached = reached_frames(T, [(int(f), None) for f in kf], ed.outside, Uk, Vs[kf])
    moved, cat, ids, sl = ed.moved_handles(Uk, Vs[kf])
    assert moved == ["top"]  # the held bottom does not count as moved
    np.testing.assert_array_equal(ids, ed.handles["top"])
    A, b = sequence_root_frames(Vs)
    Uc_all = Vs[:, con].copy()
    Uc_all[:, cat] = handle_curves(Vs, kf, Uk, ids, sl, C, reached, A, b, ed.propagation)
    paths = None
    if handle_paths == "rotations":
        paths, why = RotationPaths.build(ed, sys_, ids, sl, moved, kf, Uk, Rk, A, b)
        assert paths is not None, why
    keyvals = key_values(Vs[kf], Uk, Rk, F, sys_.rings, ed.propagation)
    out, solved, acc = ed.reconstruct(kf, Uk, C, reached, keyvals, Uc_all, rows=cat, paths=paths, quality=False)
    assert acc is None
    np.testing.assert_array_equal(solved, [f for f in range(T) if f not in (3, 7)])
    expected = ed.propagate(report=False).sequence.vertices
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12)
    # the keyframes are the solutions keyframe_solutions gave, and a second call is the cached solve
    np.testing.assert_array_equal(expected[kf], Uk)
    Uk2, Rk2 = ed.keyframe_solutions([7])
    np.testing.assert_array_equal(Uk2[0], Uk[1])
    np.testing.assert_array_equal(Rk2[0], Rk[1])


def test_keyframe_solutions_are_the_canonical_keyframe_solves():
    ed = _editor()
    Uk, _ = ed.keyframe_solutions()
    other = _editor()  # a fresh editor, solved keyframe by keyframe through the drag API
    for i, f in enumerate(other.keyframes):
        np.testing.assert_allclose(Uk[i], other.solve_keyframe(f, init="method"), rtol=0, atol=1e-9)
    with pytest.raises(UsageError, match=r"^frames: 4 not keyframes \(keyframes: 3, 7\)$"):
        ed.keyframe_solutions([3, 4])


def test_a_still_pose_reconstructs_to_the_input():
    """Eq. (1) with identity rotations and every handle where the input has it: the input itself."""
    ed = _editor()
    Vs = ed.seq.vertices
    T, n = Vs.shape[:2]
    kf = np.array([3, 7])
    Rk = np.broadcast_to(np.eye(3), (2, n, 3, 3))
    keyvals = key_values(Vs[kf], Vs[kf], Rk, ed.seq.faces, ed.system.rings, ed.propagation)
    C = np.zeros((T, 2))
    C[:5, 0], C[5:, 1] = 1.0, 1.0
    out, solved, acc = ed.reconstruct(kf, Vs[kf], C, np.ones(T, bool), keyvals, Vs[:, ed.system.constrained].copy())
    assert solved.size == T - 2 and acc is not None  # quality measured by default
    np.testing.assert_allclose(out, Vs, rtol=0, atol=1e-9)


def test_reconstruct_names_a_wrong_shape_and_chunk_size_follows_its_rule():
    ed = _editor()
    T, n = ed.seq.vertices.shape[:2]
    c = ed.system.constrained.size
    good = dict(key_frames=[3], Uk=np.zeros((1, n, 3)), C=np.zeros((T, 1)), reached=np.zeros(T, bool),
                keyvals=np.zeros((1, 3 * n)), Uc_all=np.zeros((T, c, 3)))
    for name, bad, shape in (("Uk", np.zeros((2, n, 3)), (1, n, 3)), ("C", np.zeros((T, 2)), (T, 1)),
                             ("Uc_all", np.zeros((T, c + 1, 3)), (T, c, 3)), ("reached", np.zeros(T + 1, bool), (T,))):
        with pytest.raises(UsageError, match=rf"^reconstruct: {name} has shape .*, expected {shape}$".replace("(", r"\(").replace(")", r"\)")):
            ed.reconstruct(**{**good, name: bad})
    with pytest.raises(UsageError, match=r"^reconstruct: key_frames must be frames of the sequence \(0\.\.8\), got \[9\]$"):
        ed.reconstruct(**{**good, "key_frames": [9]})
    # chunk_frames, capped at CHUNK_ENTRIES numbers of 9 a vertex, at least one frame
    assert Editor(ed.seq, ed.handles, chunk_frames=3).chunk_size == 3
    assert Editor(ed.seq, ed.handles, chunk_frames=10**9).chunk_size == 4_000_000 // (9 * n) == CHUNK_ENTRIES // (9 * n)
    big = MeshSequence(np.zeros((1, 500_000, 3)), np.array([[0, 1, 2]]))
    assert Editor(big, {"h": [0]}, chunk_frames=16).chunk_size == 1
