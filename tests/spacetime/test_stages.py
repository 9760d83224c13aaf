"""Pipeline stages that mutation testing found unguarded (issue 9): each test fails when its stage is removed."""

import numpy as np

from meshseq.spacetime import Editor, HandleTarget
from meshseq.spacetime.rigid import rigid_fit


def test_a_translated_handle_gets_its_rotation_solved(bar):
    # a sideways move of the top of an upright bar, bottom held: with its rotation solved the top tilts
    # (the exact Procrustes update of keyframes._place_anchors) and the keyframe bends with less energy
    # than with the top's rotation pinned to the identity
    h = {"bottom": bar.groups["bottom"], "top": bar.groups["top"]}
    res = {}
    for name, rot in (("solved", None), ("pinned", np.eye(3))):
        ed = Editor(bar, h, iterations=10)
        ed.set_keyframe(0, {"top": HandleTarget(translate=[0.8, 0.0, 0.0], rotation=rot)})
        res[name] = ed.solve_keyframe(0, init="method"), ed
    top = bar.groups["top"]
    R, _ = rigid_fit(bar.vertices[0, top], res["solved"][0][top])
    tilt = np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))
    assert tilt > 5.0
    R0, _ = rigid_fit(bar.vertices[0, top], res["pinned"][0][top])
    assert np.allclose(R0, np.eye(3), atol=1e-9)
    sys_ = res["solved"][1].system
    V = bar.vertices[:1]
    e = {k: sys_.distortion(V, u[None])[0] for k, (u, _) in res.items()}
    assert e["solved"] < 0.9 * e["pinned"]
