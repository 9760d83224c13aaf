"""Where the folds of a surface map gather (``fold_clusters``), against an independent count.

Two vertices of an icosphere are pushed through their neighbours, far apart: the folded triangles
(counted here with this file's own normals, libigl's closest faces) form two groups, and the
report names the marker nearest each.
"""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.correspond import Markers
from meshseq.correspond.surface_map import fold_clusters, folded_faces
from meshhelpers import icosphere

igl = pytest.importorskip("igl")


def _folded(P, F, Vt, Ft):
    _, face, _ = igl.point_mesh_squared_distance(P, Vt, Ft)
    n = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    nt = np.cross(Vt[Ft[:, 1]] - Vt[Ft[:, 0]], Vt[Ft[:, 2]] - Vt[Ft[:, 0]])
    nt /= np.linalg.norm(nt, axis=1, keepdims=True)
    return np.einsum("ij,ij->i", n, nt[np.asarray(face).ravel()][F].sum(1)) <= 0, np.asarray(face).ravel()


def _groups(F, bad):
    """Sizes of the groups of ``bad`` faces sharing a vertex (plain flood fill)."""
    left = set(np.where(bad)[0].tolist())
    sizes = []
    while left:
        stack, n = [left.pop()], 1
        while stack:
            f = stack.pop()
            near = [g for g in left if set(F[g].tolist()) & set(F[f].tolist())]
            for g in near:
                left.discard(g)
                stack.append(g)
                n += 1
        sizes.append(n)
    return sorted(sizes, reverse=True)


def test_fold_groups_are_found_and_named():
    V, F = icosphere(3)
    P = V.copy()
    north, south = int(np.argmax(V[:, 2])), int(np.argmin(V[:, 2]))
    ring = F[(F == north).any(1)].ravel()
    a = int(next(v for v in ring if v != north))
    P[north] = P[a] + 1.6 * (P[a] - P[north])  # the pole pushed through one neighbour: a few triangles turn
    ring = F[(F == south).any(1)].ravel()
    others = [v for v in np.unique(ring) if v != south]
    P[others[:2]] = P[south] + 1.8 * (P[south] - P[others[:2]])  # two at the other pole: a larger group
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    bad, face = _folded(P, F, V, F)
    assert bad.any()
    mine = folded_faces(P, F, V, F, face)
    assert np.array_equal(mine, bad)
    markers = Markers(["top", "bottom", "side"], np.array([north, south, int(np.argmax(V[:, 0]))]), np.zeros(3, np.int64))
    got = fold_clusters(F, mine, V, markers)
    assert [g["faces"] for g in got] == _groups(F, bad)
    assert len(got) == 2
    assert {g["marker"] for g in got} == {"top", "bottom"}
    assert all(g["distance"] < 0.2 for g in got)
    assert fold_clusters(F, np.zeros(len(F), bool), V, markers) == []
