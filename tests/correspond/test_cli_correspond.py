"""``meshseq correspond`` on small files: the map and the remeshed target are written, errors are one line."""

from __future__ import annotations

import json

import numpy as np

from meshseq import save
from meshseq.cli.app import main
from meshseq.correspond import SurfaceMap
from meshseq.io import load
from meshseq.sequence import MeshSequence
from meshhelpers import icosphere


def _files(tmp_path):
    Vs, Fs = icosphere(2)
    Vt, Ft = icosphere(3)
    Vt = Vt * [1.4, 1.0, 0.8]
    save(MeshSequence(np.stack([Vs, Vs * 1.1]), Fs), tmp_path / "src.npz")
    save(MeshSequence(np.stack([Vt, Vt * 1.1]), Ft), tmp_path / "tgt.npz")
    d = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    pairs = {f"m{i}": [int(np.argmax(Vs @ x)), int(np.argmax(Vt @ x))] for i, x in enumerate(d)}
    (tmp_path / "m.json").write_text(json.dumps({"markers": pairs}))
    return Vt, Ft


def test_correspond_writes_map_remeshed_and_report(tmp_path, capsys):
    Vt, _ = _files(tmp_path)
    args = ["correspond", str(tmp_path / "src.npz"), str(tmp_path / "tgt.npz"), "--markers", str(tmp_path / "m.json"),
            "-o", str(tmp_path / "map.npz"), "--remeshed", str(tmp_path / "rem.npz"), "--report", str(tmp_path / "r.json")]
    assert main(args) == 0
    assert "folds 0" in capsys.readouterr().out
    smap = SurfaceMap.load(tmp_path / "map.npz")
    rem = load(tmp_path / "rem.npz")
    assert rem.n_frames == 2 and rem.n_vertices == smap.n_source
    assert np.abs(rem.vertices[1] - 1.1 * rem.vertices[0]).max() < 1e-12  # frame 1 is frame 0 scaled
    assert json.loads((tmp_path / "r.json").read_text())["markers"] == 6
    # an existing output needs --force
    assert main(args) == 2
    assert "exists" in capsys.readouterr().err


def test_correspond_errors_are_one_line(tmp_path, capsys):
    _files(tmp_path)
    (tmp_path / "bad.toml").write_text("[markers]\nnose = [1, 2, 3]\n")
    base = ["correspond", str(tmp_path / "src.npz"), str(tmp_path / "tgt.npz")]
    assert main(base + ["--markers", str(tmp_path / "bad.toml"), "-o", str(tmp_path / "map.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "bad.toml" in err and "markers.nose" in err and "\n" not in err
    assert main(base + ["--markers", str(tmp_path / "m.json"), "-o", str(tmp_path / "map.obj")]) == 2
    assert "--output: expected a .npz" in capsys.readouterr().err
    (tmp_path / "far.json").write_text(json.dumps({"markers": {"a": [0, 10 ** 6], "b": [1, 2], "c": [2, 3], "d": [3, 4]}}))
    assert main(base + ["--markers", str(tmp_path / "far.json"), "-o", str(tmp_path / "map.npz")]) == 2
    err = capsys.readouterr().err
    assert "far.json: markers.a: target vertex 1000000 is outside" in err
