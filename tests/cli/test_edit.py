"""``meshseq edit`` and ``meshseq deform`` on the example specs of examples/ and on bad input."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import meshseq
from meshseq.datasets import twist_bar, walker

from clihelpers import ROOT, data_path

EXAMPLES = ROOT / "examples"


@pytest.fixture
def bar_npz(tmp_path) -> Path:
    p = tmp_path / "bar.npz"
    meshseq.save(twist_bar(frames=10, cross_divisions=4, length_divisions=11), p)
    return p


def test_edit_twist_bar_example_with_report(cli, bar_npz, tmp_path):
    out = tmp_path / "bar_edit.npz"
    rep = tmp_path / "report.json"
    r = cli("edit", bar_npz, EXAMPLES / "twist_bar.toml", "-o", out, "--report", rep)
    assert r.code == 0, r.err
    seq = meshseq.load(out)
    src = meshseq.load(bar_npz)
    assert seq.vertices.shape == src.vertices.shape
    assert np.array_equal(seq.faces, src.faces)
    report = json.loads(rep.read_text())
    assert report["keyframes"] == [0]
    assert report["constraint_error"]["keyframe_targets"]["0"] < 1e-9
    assert len(report["smoothness"]["output_per_frame"]) == 10
    assert {"keyframes", "reconstruction", "total"} <= set(report["timings"])
    # no overwrite without --force
    r = cli("edit", bar_npz, EXAMPLES / "twist_bar.toml", "-o", out)
    assert r.code == 2 and r.err_lines[-1].startswith("error:") and "--force" in r.err
    r = cli("edit", bar_npz, EXAMPLES / "twist_bar.toml", "-o", out, "--force")
    assert r.code == 0, r.err


def test_edit_walker_example(cli, tmp_path):
    src = tmp_path / "walker.npz"
    meshseq.save(walker(frames=64, resolution=0.5), src)
    out = tmp_path / "walker_edit.npz"
    r = cli("edit", src, EXAMPLES / "walker_leg.toml", "-o", out)
    assert r.code == 0, r.err
    seq = meshseq.load(out)
    before = meshseq.load(src)
    foot = before.groups["foot_fl"]
    assert np.linalg.norm(seq.vertices[20, foot].mean(0) - before.vertices[20, foot].mean(0) - [0, 0.2, 0]) < 1e-9


def test_edit_spec_error_is_one_line_with_key_path(cli, bar_npz, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((EXAMPLES / "twist_bar.toml").read_text().replace("[0.9, 0.0, 0.0]", "[0.9, 0.0]"))
    out = tmp_path / "o.npz"
    r = cli("edit", bar_npz, bad, "-o", out)
    assert r.code == 2
    assert r.err_lines == [f"error: {bad}: keyframes[0].handles.top.translate: expected 3 numbers, got 2"]
    assert not out.exists()


def test_edit_unknown_group_and_bad_frame(cli, bar_npz, tmp_path):
    spec = tmp_path / "s.json"
    spec.write_text(json.dumps({"version": 1, "handles": {"a": {"group": "nose"}}}))
    r = cli("edit", bar_npz, spec, "-o", tmp_path / "o.npz")
    assert r.code == 2 and "handles.a.group: unknown group 'nose'" in r.err_lines[-1]
    spec.write_text(json.dumps({"version": 1, "handles": {"a": {"group": "top"}}, "keyframes": [{"frame": 99}]}))
    r = cli("edit", bar_npz, spec, "-o", tmp_path / "o.npz")
    assert r.code == 2 and "keyframes[0].frame: expected a frame in 0..9, got 99" in r.err_lines[-1]


def test_edit_refuses_faces_for_a_mesh_with_faces(cli, bar_npz, tmp_path):
    r = cli("edit", bar_npz, EXAMPLES / "twist_bar.toml", "-o", tmp_path / "o.npz", "--faces", bar_npz)
    assert r.code == 2 and "--faces" in r.err_lines[-1]


def test_deform_one_mesh(cli, tmp_path):
    seq = twist_bar(frames=1, cross_divisions=4, length_divisions=11)
    mesh = tmp_path / "bar.obj"
    meshseq.save(seq, mesh)
    spec = tmp_path / "d.toml"
    spec.write_text('version = 1\n[solver]\nkeyframe_init = "linear"\n[handles]\n'
                    'bottom = { vertices = %s }\ntop = { vertices = %s }\n[[keyframes]]\nframe = 0\n'
                    '[keyframes.handles]\ntop = { translate = [0.5, 0, 0] }\n'
                    % (seq.groups["bottom"].tolist(), seq.groups["top"].tolist()))
    out = tmp_path / "out.obj"
    r = cli("deform", mesh, spec, "-o", out)
    assert r.code == 0, r.err
    V = meshseq.load(out).vertices[0]
    top = seq.groups["top"]
    assert np.allclose(V[top].mean(0), seq.vertices[0, top].mean(0) + [0.5, 0, 0], atol=1e-5)
    two = tmp_path / "two.toml"
    two.write_text(spec.read_text() + "[[keyframes]]\nframe = 1\n")
    r = cli("deform", mesh, two, "-o", tmp_path / "o2.obj")
    assert r.code == 2 and "keyframes: expected exactly one keyframe for deform, got 2" in r.err_lines[-1]


@pytest.mark.realdata
def test_deform_armadillo_example(cli, tmp_path):
    mesh = data_path("static", "armadillo.obj")
    out = tmp_path / "arm.obj"
    rep = tmp_path / "arm.json"
    r = cli("deform", mesh, EXAMPLES / "armadillo_deform.toml", "-o", out, "--report", rep)
    assert r.code == 0, r.err
    report = json.loads(rep.read_text())
    assert report["constraint_error"]["keyframe_targets"]["0"] < 1e-9
    assert report["distortion"]["max"] < 0.05


@pytest.mark.realdata
@pytest.mark.slow
def test_edit_horse_gallop_example(cli, tmp_path):
    src = data_path("horse_gallop", "obj")
    out = tmp_path / "horse.npz"
    rep = tmp_path / "horse.json"
    r = cli("edit", src, EXAMPLES / "horse_gallop.toml", "-o", out, "--report", rep)
    assert r.code == 0, r.err
    report = json.loads(rep.read_text())
    assert report["frames"] == 48 and report["keyframes"] == [6, 30]
    assert max(report["constraint_error"]["keyframe_targets"].values()) < 1e-9
    assert report["smoothness"]["ratio"] < 1.1


def test_edit_to_a_point_cache_does_not_replace_the_obj_beside_it(cli, bar_npz, tmp_path):
    # writing out.pc2 also writes out.obj: an existing out.obj needs --force like the output itself
    out = tmp_path / "out.pc2"
    beside = tmp_path / "out.obj"
    beside.write_text("# someone else's mesh\n")
    r = cli("edit", bar_npz, EXAMPLES / "twist_bar.toml", "-o", out)
    assert r.code == 2
    assert len(r.err_lines) == 1 and "out.obj" in r.err and "--force" in r.err
    assert beside.read_text() == "# someone else's mesh\n"
    assert not out.exists()
    r = cli("edit", bar_npz, EXAMPLES / "twist_bar.toml", "-o", out, "--force")
    assert r.code == 0, r.err
    assert meshseq.load(out).n_frames == 10


def test_edit_refuses_an_obj_pattern_output_over_its_input_frames(cli, tmp_path):
    frames = tmp_path / "frames"
    meshseq.save(twist_bar(frames=4, cross_divisions=4, length_divisions=11), frames / "f_%04d.obj")
    before = sorted(p.name for p in frames.iterdir())
    r = cli("edit", frames / "f_%04d.obj", EXAMPLES / "twist_bar.toml", "-o", frames / "f_%04d.obj", "--force")
    assert r.code == 2 and len(r.err_lines) == 1 and r.err_lines[0].startswith("error:")
    assert sorted(p.name for p in frames.iterdir()) == before


def test_edit_progress_lines_name_the_stages(cli, bar_npz, tmp_path, monkeypatch):
    # MESHSEQ_PROGRESS=lines (the Blender add-on reads them): the library's stages appear in order
    # after "editing", and the frame count still ends at the frames solved
    monkeypatch.setenv("MESHSEQ_PROGRESS", "lines")
    r = cli("edit", bar_npz, EXAMPLES / "twist_bar.toml", "-o", tmp_path / "out.npz")
    assert r.code == 0, r.err
    lines = [ln for ln in r.err.splitlines() if ln.startswith("progress: editing")]
    named = [re.fullmatch(r"progress: editing: ([a-z ]+?)(?: \d+/\d+)? \d+/(?:\d+|\?)", ln) for ln in lines
             if ln.startswith("progress: editing: ")]
    assert all(named), lines
    stages = list(dict.fromkeys(m.group(1) for m in named))
    assert stages[:3] == ["keyframes", "handle paths", "rotations"] and stages[-1] == "report", lines
    assert any(ln.startswith("progress: editing: fold check ") for ln in lines), lines
    frames = [ln for ln in lines if ln.startswith("progress: editing ")]
    assert frames and frames[-1].endswith(" 9/9"), lines  # 10 frames, one keyframe
