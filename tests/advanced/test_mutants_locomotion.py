"""The locomotion runner's spec errors name the section key that is wrong (paper §4.1/§4.2 specs).

Checked before any solve: an unknown handle in ``hold``, and a held handle that is also a foot, under the
``footprints`` and the ``path`` sections.  The body lean is scale-invariant: the same creature made 10^7
times smaller leans by the same angle (the degeneracy guard is relative to the feet's spread).
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from meshseq.core.errors import SpecError
from meshseq.modes.footprints.detect import Footprint
from meshseq.modes.footprints.locomotion import locomotion
from meshseq.modes.footprints.planting import body_motion
from meshseq.modes.sections import FootprintsSpec, PathSpec
from meshseq.sequence import MeshSequence


def walker():
    foot = np.array([[0, 0, 0], [0.2, 0, 0], [0, 0, 0.2]], float)
    T = 12
    Vs = np.empty((T, 7, 3))
    for t in range(T):
        f = foot + [0.1 * max(0, t - 5), 0, 0] if t < 9 else foot + [0.3, 0, 0]
        body = np.array([[0.1 * t, 1.0, 0.0], [0.1 * t + 0.3, 1.0, 0.0], [0.1 * t, 1.2, 0.3], [0.1 * t, 1.1, 0.1]])
        Vs[t] = np.concatenate([f, body])
    F = np.array([[0, 1, 2], [3, 4, 5], [3, 5, 6], [2, 3, 6]])
    return MeshSequence(Vs, F), {"foot": [0, 1, 2], "torso": [3, 4, 5]}


@pytest.mark.parametrize("make,key,msg", [
    (lambda: dict(footprints=FootprintsSpec(handles=["foot"], hold=["tail"])), "footprints.hold[0]",
     "unknown handle 'tail' (expected one of: foot, torso)"),
    (lambda: dict(footprints=FootprintsSpec(handles=["foot"], hold=["torso", "foot"])), "footprints.hold",
     "handle 'foot' is a foot; a held handle cannot also be planted"),
    (lambda: dict(path=PathSpec(points=[[0, 0], [0, 2.0]], feet=["foot"], hold=["tail"])), "path.hold[0]",
     "unknown handle 'tail' (expected one of: foot, torso)"),
    (lambda: dict(path=PathSpec(points=[[0, 0], [0, 2.0]], feet=["foot"], hold=["foot"])), "path.hold",
     "handle 'foot' is a foot; a held handle cannot also be planted"),
    (lambda: dict(path=PathSpec(points=[[0, 0], [0, 2.0]], feet=["foot"]),
                  footprints=FootprintsSpec(handles=["foot"], hold=["foot"])), "footprints.hold",
     "handle 'foot' is a foot; a held handle cannot also be planted"),
])
def test_hold_errors_name_their_key(make, key, msg):
    seq, handles = walker()
    with pytest.raises(SpecError) as e:
        locomotion(seq, handles, **make())
    assert e.value.key == key
    assert msg in str(e.value)


def test_the_lean_is_scale_invariant():
    T = 3
    pos = {"fl": [1.0, 0, 0.5], "fr": [1.0, 0, -0.5], "hl": [-1.0, 0, 0.5], "hr": [-1.0, 0, -0.5]}
    angles = []
    for scale in (1.0, 1e-7):
        foot = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0, 0.01]]) * scale
        verts = np.concatenate([foot + np.asarray(p) * scale for p in pos.values()] + [[[0, scale, 0]] * 3])
        verts[-2:, 0] += [0.5 * scale, 0.7 * scale]
        seq = MeshSequence(np.repeat(verts[None], T, 0), [[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11], [12, 13, 14]])
        feet = {n: [3 * i, 3 * i + 1, 3 * i + 2] for i, n in enumerate(pos)}
        old, new = {}, {}
        for n, p in pos.items():
            P = foot + np.asarray(p) * scale
            lift = np.array([0, 0.5 * scale if p[0] > 0 else 0.0, 0])
            old[n] = [Footprint(n, 0, T - 1, P.mean(0), np.eye(3), P)]
            new[n] = [Footprint(n, 0, T - 1, P.mean(0) + lift, np.eye(3), P + lift)]
        R, _ = body_motion(seq, feet, old, new, sigma=0)
        angles.append(Rotation.from_matrix(R[0]).magnitude())
    assert angles[0] == pytest.approx(np.arctan(0.5 / 2.0), rel=1e-9)
    assert angles[1] == pytest.approx(angles[0], rel=1e-6)
