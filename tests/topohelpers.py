"""Topology checks for closed triangle meshes, shared by the dataset tests."""

from __future__ import annotations

import numpy as np

from meshseq.sequence import connected_components


def directed_edges(F: np.ndarray) -> np.ndarray:
    return np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])


def signed_volumes(Vs: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Enclosed volume of every frame, ``(T,)`` (positive when oriented outward)."""
    a, b, c = Vs[:, F[:, 0]], Vs[:, F[:, 1]], Vs[:, F[:, 2]]
    return np.einsum("tij,tij->t", a, np.cross(b, c)) / 6.0


def closed_manifold_problems(F: np.ndarray, n: int) -> list[str]:
    """Everything that keeps ``F`` from being one closed, oriented, manifold surface (empty if none)."""
    problems = []
    D = directed_edges(F)
    und, counts = np.unique(np.sort(D, axis=1), axis=0, return_counts=True)
    if np.any(counts != 2):
        problems.append(f"{int(np.sum(counts != 2))} edges not shared by exactly two faces")
    dd, dcounts = np.unique(D, axis=0, return_counts=True)
    if np.any(dcounts != 1):
        problems.append(f"{int(np.sum(dcounts != 1))} directed edges used twice (inconsistent orientation)")
    # every directed edge has its reverse
    key = D[:, 0] * n + D[:, 1]
    rkey = D[:, 1] * n + D[:, 0]
    if not np.all(np.isin(rkey, key)):
        problems.append("some directed edges have no opposite edge")
    # vertex manifold: the link of every vertex is one cycle
    nxt = {}
    for a, b, c in F.tolist():
        for v, p, q in ((a, b, c), (b, c, a), (c, a, b)):
            nxt.setdefault(v, {})[p] = q
    bad = 0
    for v, link in nxt.items():
        start = next(iter(link))
        cur, steps = start, 0
        while True:
            cur = link.get(cur)
            steps += 1
            if cur is None or cur == start or steps > len(link):
                break
        if cur != start or steps != len(link):
            bad += 1
    if bad:
        problems.append(f"{bad} non-manifold vertices")
    used = np.zeros(n, bool)
    used[F.ravel()] = True
    if not used.all():
        problems.append(f"{int((~used).sum())} isolated vertices")
    ncomp = connected_components(F, n, only_used=True)[0]
    if ncomp != 1:
        problems.append(f"{ncomp} connected components")
    chi = n - len(und) + len(F)
    if chi != 2:
        problems.append(f"Euler characteristic {chi} (expected 2, a sphere)")
    return problems
