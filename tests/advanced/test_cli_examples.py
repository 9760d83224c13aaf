"""``meshseq footprints`` and every example spec of examples/advanced through ``meshseq edit``; the demo."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from meshseq import datasets, load, save
from meshseq.cli.app import main

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "advanced"
SPECS = sorted(p.stem for p in EXAMPLES.glob("*.toml"))


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A folder laid out like the repository root: examples/advanced/ and out/ with a small walker."""
    d = tmp_path_factory.mktemp("adv")
    shutil.copytree(EXAMPLES, d / "examples" / "advanced")
    (d / "out" / "advanced").mkdir(parents=True)
    save(datasets.load("walker", frames=48, resolution=0.5), d / "out" / "walker.npz")
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_morph_target", EXAMPLES / "make_morph_target.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main(["--frames", "48", "--resolution", "0.5", "--out", str(d / "out" / "advanced")])
    return d


def test_footprints_command_table_and_json(workdir, capsys):
    js = workdir / "fp.json"
    assert main(["footprints", str(workdir / "out" / "walker.npz"), "--handles", "foot_fl,foot_hr",
                 "--json", str(js)]) == 0
    shown = capsys.readouterr().out
    assert "foot_fl" in shown and "foot_hr" in shown and "foot_fr" not in shown
    data = json.loads(js.read_text())
    truth = datasets.walker_stance(frames=48, resolution=0.5)
    got = [(f["start"], f["end"]) for f in data["footprints"]["foot_fl"]]
    assert len(got) == len([iv for iv in truth["foot_fl"] if iv[1] - iv[0] >= 2])
    # refuses to overwrite without --force, and unknown handles are one error line
    assert main(["footprints", str(workdir / "out" / "walker.npz"), "--json", str(js)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["footprints", str(workdir / "out" / "walker.npz"), "-H", "hoof"]) == 2
    assert "unknown handle 'hoof'" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("name", SPECS)
def test_example_spec_runs_from_meshseq_edit(workdir, name, monkeypatch):
    monkeypatch.chdir(workdir)
    out = Path("out") / f"{name}.npz"
    rep = Path("out") / f"{name}.json"
    code = main(["-q", "edit", "out/walker.npz", f"examples/advanced/{name}.toml", "-o", str(out), "--report",
                 str(rep), "--force"])
    assert code == 0
    seq = load(out)
    src = load("out/walker.npz")
    report = json.loads(rep.read_text())
    assert report["advanced_mode"]
    assert np.all(np.isfinite(seq.vertices))
    if name != "morph":
        assert seq.n_frames == src.n_frames
        assert np.abs(seq.vertices - src.vertices).max() > 1e-3 * src.diagonal  # it did something
    else:
        assert seq.n_frames == report["morph"]["output_frames"]


def test_edit_spec_error_is_one_line(workdir, monkeypatch, capsys):
    monkeypatch.chdir(workdir)
    Path("bad.toml").write_text('version = 1\n[handles]\nf = { group = "foot_fl" }\n[path]\nfeet = ["f"]\n')
    assert main(["edit", "out/walker.npz", "bad.toml", "-o", "out/bad.npz"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "path" in err and "points or file" in err and "\n" not in err


@pytest.mark.slow
def test_demo_writes_every_output(tmp_path):
    from meshseq.demo import run_demo

    rep = run_demo(tmp_path, frames=30, resolution=0.5, size=(160, 128), video=True, log=lambda *a: None)
    for key in ("npz", "pc2", "obj", "report", "mp4", "png", "spec"):
        assert Path(rep["outputs"][key]).stat().st_size > 0, key
    f = rep["figures"]
    assert f["max_sole_gap_rel"] < 1e-3 and f["max_foot_skate_rel"] < 1e-6
    assert f["max_centroid_distance_rel"] < 0.02
    assert load(tmp_path / "walker_fig1.pc2").n_frames == 30


def test_footprints_command_takes_handles_from_a_spec(workdir, capsys, monkeypatch):
    monkeypatch.chdir(workdir)
    Path("h.toml").write_text('version = 1\n[handles]\nfront = { group = "foot_fl" }\n')
    assert main(["footprints", "out/walker.npz", "--spec", "h.toml", "-H", "front"]) == 0
    assert "front" in capsys.readouterr().out
