"""Spacetime morphing through a surface map: time warp, blend schedule, ends reproduced exactly."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.advanced.morphing import blend_weights, morph, time_warp
from meshseq.correspond import Markers, correspond, resample
from meshseq.errors import ConstraintError
from meshseq.sequence import MeshSequence
from meshhelpers import icosphere

#: the morph's first and last blended frames reproduce the inputs to this fraction of the diagonal
ENDS_RTOL = 1e-8


def test_time_warp_uniform_and_by_pairs():
    s, t = time_warp((10, 20), (0, 40), 11)
    assert np.allclose(s, np.arange(10, 21)) and np.allclose(t, np.arange(0, 41, 4))
    # the first half of the source covers three quarters of the target
    s, t = time_warp((0, 10), (0, 40), 11, pairs=[(5, 30)])
    assert np.isclose(t[5], 30) and np.allclose(np.diff(t[:6]), 6) and np.allclose(np.diff(t[5:]), 2)
    with pytest.raises(ConstraintError, match="time_pairs"):
        time_warp((0, 10), (0, 40), 11, pairs=[(5, 30), (4, 35)])
    with pytest.raises(ConstraintError, match="time_pairs"):
        time_warp((0, 10), (0, 40), 11, pairs=[(5, 45)])


def test_blend_schedules():
    assert np.allclose(blend_weights(5), [0, 0.25, 0.5, 0.75, 1])
    sm = blend_weights(5, "smoothstep")
    assert sm[0] == 0 and sm[-1] == 1 and np.isclose(sm[2], 0.5) and sm[1] < 0.25
    with pytest.raises(ConstraintError, match="blend"):
        blend_weights(5, "cubic")


@pytest.fixture(scope="module")
def sphere_and_ellipsoid():
    """A turning sphere (source) and a turning ellipsoid of other connectivity, 12 frames each."""
    Vs, Fs = icosphere(2)
    Vt, Ft = icosphere(3)
    Vt = Vt * [1.5, 1.0, 0.8]

    def turn(V, k):
        a = 0.1 * k
        R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
        return V @ R.T

    src = MeshSequence(np.stack([turn(Vs, k) for k in range(12)]), Fs)
    tgt = MeshSequence(np.stack([turn(Vt, 1.3 * k) for k in range(12)]), Ft)
    d = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    s_ids = [int(np.argmax(Vs @ x)) for x in d]
    t_ids = [int(np.argmax(Vt @ x)) for x in d]
    smap = correspond(src, tgt, Markers([f"m{i}" for i in range(6)], np.array(s_ids), np.array(t_ids)))
    return src, tgt, smap


def test_morph_through_a_surface_map_reproduces_both_ends(sphere_and_ellipsoid):
    src, tgt, smap = sphere_and_ellipsoid
    out, rep = morph(src, tgt, (0, 11), (2, 9), frames=10, align="none", surface_map=smap,
                     time_pairs=[(6, 4)], blend="smoothstep")
    d = src.diagonal
    assert out.n_vertices == src.n_vertices and np.array_equal(out.faces, src.faces)
    assert np.abs(out.vertices[0] - src.vertices[0]).max() < ENDS_RTOL * d
    # the last blended frame is the target's frame 9, resampled by the map's barycentric coordinates
    Vt9 = tgt.vertices[9]
    remeshed9 = np.einsum("nk,nkd->nd", smap.bary, Vt9[smap.triangles])
    assert np.abs(out.vertices[9] - remeshed9).max() < ENDS_RTOL * d
    assert out.n_frames == 10 + (12 - 10)  # the blended frames, then the target's frames after 9
    assert np.abs(out.vertices[-1] - resample(tgt, smap).vertices[-1]).max() < ENDS_RTOL * d
    assert rep["morph"]["remeshed_target"] and rep["morph"]["blend"] == "smoothstep"
    # the time warp passed through the matched pair: source frame 6 is blended with target frame 4
    s_times = np.linspace(0, 11, 10)
    assert np.allclose(rep["morph"]["time_warp"]["target_times"], np.interp(s_times, [0, 6, 11], [2, 4, 9]))


def test_a_map_made_for_another_source_is_refused(sphere_and_ellipsoid):
    src, tgt, smap = sphere_and_ellipsoid
    V, F = icosphere(1)
    with pytest.raises(ConstraintError, match="surface_map: made for a source"):
        morph(MeshSequence(np.stack([V, V]), F), tgt, (0, 1), (0, 1), surface_map=smap)
