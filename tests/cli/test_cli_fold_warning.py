"""``meshseq edit`` says when an edit folds triangles (issue 9 item 4), counting them itself.

The crane hand raise (examples/quality) folds triangles in hundreds of in-between frames before the
fold repair; with the local repair (the default) none is left beyond the input's own, so ``edit`` prints
no warning. With the repair's rounds turned off the folds stay: the warning line must name how many and
on which frame, and agree with an independent count of triangles whose normal turns against the
input's."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from clihelpers import data_path

import meshseq
from meshseq.spacetime import refine

pytestmark = [pytest.mark.realdata, pytest.mark.slow]

SPEC = Path(__file__).resolve().parents[2] / "examples" / "quality" / "crane_hand_raise.json"


def _normals(V, F):
    return np.cross(V[..., F[:, 1], :] - V[..., F[:, 0], :], V[..., F[:, 2], :] - V[..., F[:, 0], :])


def _fold_warnings(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("warning: the edit folds triangles")]


def test_fold_warning_names_the_folds(cli, tmp_path, monkeypatch):
    pc2, obj = data_path("crane", "crane.pc2"), data_path("crane", "crane.obj")
    # the default edit: the repair leaves no fold beyond the input's, and edit says nothing
    res = cli("edit", pc2, SPEC, "--faces", obj, "-o", tmp_path / "repaired.npz")
    assert res.code == 0, res.err
    assert _fold_warnings(res.err) == [], res.err
    # the in-between repair switched off: the folds stay, and the warning names them
    monkeypatch.setattr(refine, "FOLD_ROUNDS_LOCAL", 0)
    out = tmp_path / "crane_edit.npz"
    res = cli("edit", pc2, SPEC, "--faces", obj, "-o", out)
    assert res.code == 0, res.err
    lines = _fold_warnings(res.err)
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
