"""``meshseq pick`` / ``groups``: the printed spec lines select what an independent distance test selects."""

from __future__ import annotations

import json

import numpy as np
import pytest

import meshseq
from meshseq.spacetime.handles import select_handles
from meshseq.spec.models import load_spec


@pytest.fixture
def bar(tmp_path):
    p = tmp_path / "bar.npz"
    meshseq.save(meshseq.datasets.load("twist_bar", frames=5), p)
    return p


def _snippet_spec(out: str) -> dict:
    """The TOML after the ``[handles]`` line of the text output, read as a spec."""
    toml = out[out.index("\n[handles]\n"):]
    return load_spec("version = 1\n" + toml)


@pytest.mark.parametrize("frame, near, r", [(0, (0.3, 1.0, 0.2), 0.35), (4, (0.0, 2.75, 0.0), 0.3), (2, (-0.5, 0.0, -0.5), 0.05)])
def test_pick_lines_select_the_vertices_in_the_sphere(cli, bar, frame, near, r):
    seq = meshseq.load(bar)
    res = cli("pick", bar, "--near", ",".join(map(str, near)), "--radius", r, "--frame", frame, "--name", "hand")
    assert res.code == 0, res.err
    expected = np.flatnonzero(np.sqrt(((seq.vertices[frame] - np.array(near)) ** 2).sum(axis=1)) <= r)
    assert expected.size > 0
    assert f"{expected.size} vert" in res.out
    spec = _snippet_spec(res.out)
    assert spec.handles["hand"].sphere.frame == frame
    np.testing.assert_array_equal(select_handles(spec.handles, seq)["hand"], expected)
    rep = json.loads(cli("pick", bar, "--near", ",".join(map(str, near)), "-r", r, "--frame", frame, "--json").out)
    assert rep["ids"] == expected.tolist()
    np.testing.assert_allclose(rep["centroid"], seq.vertices[frame][expected].mean(axis=0), rtol=0, atol=1e-12)


def test_pick_without_radius_gives_the_nearest_vertex(cli, bar):
    seq = meshseq.load(bar)
    p = np.array([0.9, 2.0, -0.1])
    res = cli("pick", bar, "--near", "0.9,2,-0.1")
    k = int(np.argmin(np.linalg.norm(seq.vertices[0] - p, axis=1)))
    assert res.code == 0 and f"vertex {k} " in res.out
    assert _snippet_spec(res.out).handles["handle"].vertices == [k]


def test_groups_lines_select_the_groups_and_report_their_centroids(cli, bar, tmp_path):
    seq = meshseq.load(bar)
    res = cli("groups", bar, "--frame", 3)
    assert res.code == 0, res.err
    spec = _snippet_spec(res.out)
    sel = select_handles(spec.handles, seq)
    assert set(sel) == set(seq.groups) == {"bottom", "middle", "top"}
    for n, ids in seq.groups.items():
        np.testing.assert_array_equal(sel[n], ids)
    out = tmp_path / "g.json"
    assert cli("groups", bar, "--frame", 3, "-o", out).code == 0
    rep = json.loads(out.read_text())
    for n, ids in seq.groups.items():
        P = seq.vertices[3][ids]
        np.testing.assert_allclose(rep["groups"][n]["centroid"], P.mean(axis=0), atol=1e-12)
        np.testing.assert_allclose(rep["groups"][n]["bbox"]["max"], P.max(axis=0), atol=0)
        assert rep["groups"][n]["vertices"] == ids.size


def test_info_json_lists_group_boxes(cli, bar):
    seq = meshseq.load(bar)
    info = json.loads(cli("info", bar, "--json").out)
    top = seq.vertices[0][seq.groups["top"]]
    assert info["groups"]["top"] == top.shape[0]
    np.testing.assert_allclose(info["group_info"]["top"]["bbox"]["min"], top.min(axis=0), atol=0)


@pytest.mark.parametrize("args, says", [
    (["--near", "0,1"], "--near: expected three finite numbers"),
    (["--near", "0,1,nan", "-r", "1"], "--near: expected three finite numbers"),
    (["--near", "a,b,c"], "--near: expected three finite numbers"),
    (["--near", "0,1,0", "-r", "0"], "--radius: expected a positive number"),
    (["--near", "0,1,0", "-r", "inf"], "--radius: expected a positive number"),
    (["--near", "0,90,0", "-r", "0.1"], "no vertex within 0.1"),
    (["--near", "0,1,0", "--frame", "5"], "--frame: expected a frame in 0..4, got 5"),
    (["--near", "0,1,0", "--name", "a b"], "--name: expected a handle name"),
])
def test_pick_errors_are_one_line(cli, bar, args, says):
    res = cli("pick", bar, *args)
    assert res.code == 2 and len(res.err_lines) == 1 and says in res.err_lines[0], res.err
