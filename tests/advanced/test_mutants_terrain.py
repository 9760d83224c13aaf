"""Terrains (paper §4.1, stairs and slopes under the footprints) against closed-form heights, normals from
central differences of the height field, and meshes whose faces must all face up.

For every built-in terrain, under several up axes and an offset: the height of a point is the formula's
(stairs: the number of risers crossed, at most ``steps``; slope: ``tan(angle) * max(s, 0)``; bumps:
``amp sin(ka) sin(kb)``), the normal is ``(up - grad h) / |.|`` with the gradient taken by central
differences of ``height`` here, ``project`` drops a point onto the surface along up, and ``to_mesh`` is a
surface through those heights with every face normal on the up side.  A ray-cast mesh terrain of a
planar ramp must give the plane's heights exactly, misses report ``-1`` / ``-inf`` and name the file.
"""

import numpy as np
import pytest

from meshseq.core.errors import ConstraintError, UsageError
from meshseq.modes.footprints.terrain import (BumpsTerrain, MeshTerrain, PlaneTerrain, SlopeTerrain, StairsTerrain,
                                              make_terrain)
from meshseq.modes.transforms import up_basis

UPS = ["+Y", "+Z", "-X"]
OFFSET = np.array([0.3, -0.2, 0.5])


def ground(up, a, b, h=0.0):
    u, e1, e2 = up_basis(up)
    return np.outer(a, e1) + np.outer(b, e2) + np.outer(np.broadcast_to(h, np.shape(a)), u)


def fd_normal(t, P, up, eps=1e-6):
    u, e1, e2 = up_basis(up)
    ga = (t.height(P + eps * e1) - t.height(P - eps * e1)) / (2 * eps)
    gb = (t.height(P + eps * e2) - t.height(P - eps * e2)) / (2 * eps)
    N = u[None] - ga[:, None] * e1 - gb[:, None] * e2
    return N / np.linalg.norm(N, axis=1, keepdims=True)


def faces_up(V, F, up):
    u = up_basis(up)[0]
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    area = np.linalg.norm(n, axis=1)
    return np.all(n[area > 1e-12] @ u > 0)


@pytest.mark.parametrize("up", UPS)
def test_plane(up):
    t = PlaneTerrain(0.25, up=up, offset=OFFSET)
    u = up_basis(up)[0]
    P = ground(up, [0.0, 1.0, -2.0], [0.5, -1.0, 3.0], 7.0)
    np.testing.assert_allclose(t.height(P), 0.25 + OFFSET @ u)
    np.testing.assert_allclose(t.normal(P), np.tile(u, (3, 1)))
    Q = t.project(P)
    np.testing.assert_allclose(Q @ u, 0.25 + OFFSET @ u)
    np.testing.assert_allclose(Q - np.outer(Q @ u, u), P - np.outer(P @ u, u), atol=1e-12)
    V, F = t.to_mesh(ground(up, [-1.0], [-1.0])[0], ground(up, [2.0], [3.0])[0], resolution=5)
    assert V.shape == (25, 3) and F.shape == (32, 3)
    np.testing.assert_allclose(V @ u, 0.25 + OFFSET @ u)
    assert faces_up(V, F, up)


@pytest.mark.parametrize("up", UPS)
def test_stairs(up):
    u, e1, e2 = up_basis(up)
    t = StairsTerrain(step_height=0.2, step_depth=0.5, steps=3, direction=e1 + e2, start=0.25, height=0.1, up=up)
    d = (e1 + e2) / np.sqrt(2)
    s = np.array([-1.0, 0.0, 0.24, 0.26, 0.74, 0.76, 1.3, 5.0])  # signed distance along the direction
    P = np.outer(s, d) + 3.0 * u
    k = np.array([0, 0, 0, 1, 1, 2, 3, 3])  # risers crossed (at most 3)
    np.testing.assert_allclose(t.step_index(P), k)
    np.testing.assert_allclose(t.height(P), 0.1 + 0.2 * k)
    np.testing.assert_allclose(t.normal(P), np.tile(u, (len(s), 1)))
    free = StairsTerrain(step_height=0.2, step_depth=0.5, direction=e1 + e2, start=0.25, up=up)
    assert free.height(P)[-1] == pytest.approx(0.2 * (np.floor((5.0 - 0.25) / 0.5) + 1))
    V, F = t.to_mesh(np.outer([-0.5], e1 + e2)[0], np.outer([2.0], e1 + e2)[0])
    assert faces_up(V, F, up)
    # the mesh is the stairs: each vertex at the height of the tread it is on (risers are vertical)
    on = np.abs(((V @ d) - 0.25) / 0.5 - np.round(((V @ d) - 0.25) / 0.5)) > 1e-3  # away from the risers
    np.testing.assert_allclose((V @ u)[on], t.height(V[on]), atol=1e-9)
    heights = np.unique(np.round(V @ u, 9))
    np.testing.assert_allclose(heights, 0.1 + 0.2 * np.arange(4), atol=1e-9)
    # no step limit, the first riser behind the box (start < 0): every riser inside the box is in the mesh
    open_st = StairsTerrain(step_height=0.2, step_depth=0.5, direction=e1 + e2, start=-1.0, up=up)
    V, F = open_st.to_mesh(np.outer([-0.4], d)[0], np.outer([2.2], d)[0])
    assert faces_up(V, F, up)
    on = np.abs(((V @ d) + 1.0) / 0.5 - np.round(((V @ d) + 1.0) / 0.5)) > 1e-3
    np.testing.assert_allclose((V @ u)[on], open_st.height(V[on]), atol=1e-9)
    np.testing.assert_allclose(np.unique(np.round(V @ u, 9)), 0.2 * np.arange(2, 8), atol=1e-9)
    with pytest.raises(UsageError, match="stairs step_depth: expected > 0, got 0"):
        StairsTerrain(step_depth=0)
    with pytest.raises(UsageError, match="terrain direction: expected a vector with a ground component"):
        StairsTerrain(direction=u, up=up)


@pytest.mark.parametrize("up", UPS)
def test_slope(up):
    u, e1, e2 = up_basis(up)
    t = SlopeTerrain(angle_degrees=30.0, direction=e2, start=0.5, height=-0.1, up=up, offset=OFFSET)
    b = np.array([-1.0, 0.4, 0.6, 2.0])
    P = ground(up, np.zeros(4), b) + OFFSET
    want = -0.1 + np.tan(np.radians(30)) * np.maximum(b - 0.5, 0) + OFFSET @ u
    np.testing.assert_allclose(t.height(P), want, atol=1e-12)
    np.testing.assert_allclose(t.normal(P), fd_normal(t, P, up), atol=1e-6)
    np.testing.assert_allclose(t.normal(P[-1:])[0] @ u, np.cos(np.radians(30)), atol=1e-12)
    V, F = t.to_mesh(ground(up, [-1.0], [-1.0])[0] + OFFSET, ground(up, [1.0], [2.0])[0] + OFFSET, resolution=9)
    np.testing.assert_allclose(V @ u, t.height(V), atol=1e-12)
    assert faces_up(V, F, up)


@pytest.mark.parametrize("up", UPS)
def test_bumps(up):
    t = BumpsTerrain(amplitude=0.1, wavelength=2.0, height=0.3, up=up)
    rng = np.random.default_rng(1)
    a, b = rng.uniform(-2, 2, 20), rng.uniform(-2, 2, 20)
    P = ground(up, a, b, 5.0)
    np.testing.assert_allclose(t.height(P), 0.3 + 0.1 * np.sin(np.pi * a) * np.sin(np.pi * b), atol=1e-12)
    np.testing.assert_allclose(t.normal(P), fd_normal(t, P, up), atol=1e-6)
    V, F = t.to_mesh(ground(up, [-1.0], [-1.0])[0], ground(up, [1.0], [1.0])[0], resolution=7)
    np.testing.assert_allclose(V @ up_basis(up)[0], t.height(V), atol=1e-12)
    assert faces_up(V, F, up)
    with pytest.raises(UsageError, match="bumps wavelength: expected > 0, got -1"):
        BumpsTerrain(wavelength=-1)


@pytest.mark.parametrize("up", ["+Y", "+Z"])
@pytest.mark.parametrize("cell", [None, 0.37])
def test_a_mesh_ramp_gives_the_plane_heights(up, cell):
    u, e1, e2 = up_basis(up)
    slope = SlopeTerrain(angle_degrees=20.0, direction=e1, start=-5.0, up=up)  # one plane over the box
    V, F = slope.to_mesh(ground(up, [-1.0], [-1.0])[0], ground(up, [1.0], [1.0])[0], resolution=6)
    F = F[:, ::-1].copy()  # faces facing down: the normals must still point up
    m = MeshTerrain(V, F, up=up, offset=OFFSET, cell=cell, source="ramp.obj")
    rng = np.random.default_rng(4)
    P = ground(up, rng.uniform(-0.99, 0.99, 50), rng.uniform(-0.99, 0.99, 50), 9.0) + OFFSET
    np.testing.assert_allclose(m.height(P), slope.height(P - OFFSET) + OFFSET @ u, atol=1e-9)
    np.testing.assert_allclose(m.normal(P), slope.normal(P - OFFSET), atol=1e-9)
    # a point off the mesh: the cast misses
    out = ground(up, [3.0, 0.0], [0.0, 0.0], 1.0) + OFFSET
    h, f = m.cast(out)
    assert f[0] == -1 and h[0] == -np.inf and f[1] >= 0
    with pytest.raises(ConstraintError) as e:
        m.height(out)
    assert str(e.value).startswith("ramp.obj: no terrain under point ")
    assert "(1 of 2 queries miss); expected the terrain to cover the footprints" in str(e.value)
    h, f = m.cast(ground(up, [5.0], [5.0]))
    assert f.tolist() == [-1] and h.tolist() == [-np.inf]
    V2, F2 = m.to_mesh()
    np.testing.assert_allclose(V2, V + OFFSET)
    np.testing.assert_array_equal(F2, F)


def test_mesh_terrain_topmost_of_overlapping_sheets_at_any_order():
    V = np.array([[0, 2, 0], [1, 2, 0], [1, 2, 1], [0, 2, 1], [0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1],
                  [0, 1, 0], [1, 1, 0], [1, 1, 1], [0, 1, 1]], float)
    F = np.array([[4, 6, 5], [4, 7, 6], [0, 2, 1], [0, 3, 2], [8, 10, 9], [8, 11, 10]])
    m = MeshTerrain(V, F)
    P = np.array([[0.2, -5, 0.7], [0.8, 9, 0.1], [0.5, 0, 0.5]])
    np.testing.assert_allclose(m.height(P), [2.0, 2.0, 2.0])
    assert set(m.cast(P)[1].tolist()) <= {2, 3}


def test_make_terrain_builds_each_kind():
    assert isinstance(make_terrain(), PlaneTerrain)
    t = make_terrain("stairs", step_height=0.3, step_depth=0.2, steps=2, start=0.1, height=1.0, up="+Z",
                     direction=(0, 1, 0), offset=(0, 0, 0.5))
    assert isinstance(t, StairsTerrain) and t.up == "+Z" and t.steps == 2
    np.testing.assert_allclose(t.height(np.array([[0.0, 0.35, 0], [0.0, 9.0, 0]])), [1.0 + 0.3 * 2 + 0.5, 1.6 + 0.5])
    t = make_terrain({"kind": "slope", "angle_degrees": 45.0, "start": 1.0, "height": 0.5, "direction": [1, 0, 0]})
    assert isinstance(t, SlopeTerrain)
    np.testing.assert_allclose(t.height(np.array([[3.0, 0, 0], [0.0, 0, 0]])), [2.5, 0.5])
    t = make_terrain({"kind": "bumps", "amplitude": 0.2, "wavelength": 4.0, "height": 0.1})
    assert isinstance(t, BumpsTerrain)
    np.testing.assert_allclose(t.height(np.array([[1.0, 0, 1.0]])), [0.3])
    t = make_terrain({"kind": "plane", "height": 0.7, "offset": [0, 1.0, 0]})
    np.testing.assert_allclose(t.height(np.zeros((1, 3))), [1.7])
