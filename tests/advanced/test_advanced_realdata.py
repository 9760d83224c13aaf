"""Advanced modes on real captured data from ../shared/data (skipped where absent)."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq import MeshSequence, load
from meshseq.advanced import apply
from meshseq.advanced.footprints import detect_footprints, handle_trajectory
from meshseq.advanced.morphing import morph
from meshseq.advanced.terrain import make_terrain
from meshseq.errors import ConstraintError

from cranehelpers import crane_soles
from shared_data import data_path

pytestmark = pytest.mark.realdata

#: a captured foot deforms a little during stance, so contact holds to this (fraction of the diagonal)
CAPTURED_CONTACT_RTOL = 2e-3
SKATE_RTOL = 1e-6


@pytest.fixture(scope="module")
def crane():
    """Vlasic et al. 2008 crane performance, first 60 frames, with its two soles as handles."""
    seq = load(data_path("crane", "crane.pc2"), faces=data_path("crane", "crane.obj")).frames("0:60")
    return seq, crane_soles(seq)


def test_crane_footprints_alternate(crane):
    seq, feet = crane
    fps = {n: detect_footprints(seq, ids, n) for n, ids in feet.items()}
    assert all(len(v) >= 1 for v in fps.values()) and sum(len(v) for v in fps.values()) >= 3
    # every footprint is planted: the sole moves less than 1 % of the diagonal across it
    for n, lst in fps.items():
        for f in lst:
            c, _ = handle_trajectory(seq.vertices[f.start:f.end + 1], feet[n])
            assert np.linalg.norm(c - c.mean(0), axis=1).max() < 0.01 * seq.diagonal


@pytest.mark.slow
def test_crane_on_stairs(crane):
    seq, feet = crane
    c = seq.vertices.mean(1)
    d = c[-1] - c[0]
    d[1] = 0
    d /= np.linalg.norm(d)
    terr = {"kind": "stairs", "step_height": 0.08, "step_depth": 0.35, "start": float(c[0] @ d) + 0.2,
            "direction": d.tolist()}
    spec = {"version": 1, "solver": {"iterations": 3},
            "handles": {n: {"vertices": ids.tolist()} for n, ids in feet.items()},
            "footprints": {"handles": list(feet), "terrain": terr, "terrain_mode": "place"}}
    out, rep = apply(seq, spec)
    T = make_terrain(terr)
    for n, ids in feet.items():
        for f in rep["footprints"][n]:
            c, _ = handle_trajectory(out.vertices[f["start"]:f["end"] + 1], ids)
            assert np.linalg.norm(c - c.mean(0), axis=1).max() < SKATE_RTOL * seq.diagonal
            for k in range(f["start"], f["end"] + 1):
                P = out.vertices[k, ids]
                assert abs((P[:, 1] - T.height(P)).min()) < CAPTURED_CONTACT_RTOL * seq.diagonal
    assert rep["body_offset_max"] > 0.05


def test_horse_gallop_and_collapse_need_a_correspondence():
    """Same vertex count, different vertex order (Sumner & Popović 2004 data): a clear error."""
    gallop = load(data_path("horse_gallop", "obj"))[:4]
    d = np.load(data_path("horse_collapse", "horse_collapse.npz"))
    collapse = MeshSequence(d["vertices"][:4].astype(float), d["faces"])
    with pytest.raises(ConstraintError, match="correspondence"):
        morph(gallop, collapse, (0, 3), (0, 3))
    # with the identity correspondence on the gallop itself, the ends come back
    out, rep = morph(gallop, gallop, (0, 3), (0, 3), correspondence=np.arange(gallop.n_vertices))
    assert np.abs(out.vertices[0] - gallop.vertices[0]).max() < 1e-6 * gallop.diagonal
