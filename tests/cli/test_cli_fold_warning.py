"""``meshseq edit`` says when an edit folds triangles (issue 9 item 4), counting them itself.

The crane hand raise (examples/quality) keeps a few folds beyond the input's after the solver's fold
repair; the warning line must name how many and on which frame, and agree with an independent count
of triangles whose normal turns against the input's."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from clihelpers import data_path

import meshseq

pytestmark = [pytest.mark.realdata, pytest.mark.slow]

SPEC = Path(__file__).resolve().parents[2] / "examples" / "quality" / "crane_hand_raise.json"


def _normals(V, F):
    return np.cross(V[..., F[:, 1], :] - V[..., F[:, 0], :], V[..., F[:, 2], :] - V[..., F[:, 0], :])


def test_fold_warning_names_the_folds(cli, tmp_path):
    pc2, obj = data_path("crane", "crane.pc2"), data_path("crane", "crane.obj")
    out = tmp_path / "crane_edit.npz"
    res = cli("edit", pc2, SPEC, "--faces", obj, "-o", out)
    assert res.code == 0, res.err
    lines = [ln for ln in res.err.splitlines() if ln.startswith("warning: the edit folds triangles")]
    assert len(lines) == 1, res.err
    m = re.search(r"on (\d+) frame\(s\), at most (\d+) \(frame (\d+)\)", lines[0])
    assert m, lines[0]
    n_frames, most, worst = (int(g) for g in m.groups())
    assert "fold repair" in lines[0] and "docs/edit-spec.md" in lines[0]
    # independent count at the frame it names: triangles whose normal turns against the input's
    seq, edit = meshseq.load(pc2, faces=obj), meshseq.load(out)
    F = seq.faces
    dots = np.einsum("fi,fi->f", _normals(seq.vertices[worst], F), _normals(edit.vertices[worst], F))
    assert 1 <= most <= int(np.count_nonzero(dots < 0))  # beyond_input leaves the input's own flips out
    assert 1 <= n_frames <= seq.n_frames
