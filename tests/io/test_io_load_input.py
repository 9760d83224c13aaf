"""meshseq.io.load_input: the one reader of command inputs (CLI) and of the studio's (issue #10 item 3)."""

from __future__ import annotations

import io as stdio
import warnings

import numpy as np
import pytest

import meshseq
from meshseq.core.errors import FormatError, UsageError
from meshseq.io import load_input



class _Pipe:
    """A stdin that is not a terminal, holding bytes."""

    def __init__(self, data: bytes):
        self.buffer = stdio.BytesIO(data)

    def isatty(self):
        return False


@pytest.fixture
def bar(tmp_path):
    seq = meshseq.datasets.load("twist_bar", frames=4)
    meshseq.save(seq, tmp_path / "bar.npz")
    meshseq.save(seq, tmp_path / "bar.pc2")  # + bar.obj beside it
    return seq


def test_stdin_npz_and_point_cache(bar, tmp_path):
    got = load_input("-", stdin=_Pipe((tmp_path / "bar.npz").read_bytes()))
    assert np.array_equal(got.vertices, bar.vertices) and np.array_equal(got.faces, bar.faces)
    pc2 = (tmp_path / "bar.pc2").read_bytes()
    with pytest.raises(UsageError, match=r"^-: a PC2 point cache on stdin needs --faces"):
        load_input("-", stdin=_Pipe(pc2))
    got = load_input("-", faces=str(tmp_path / "bar.obj"), stdin=_Pipe(pc2))
    assert np.abs(got.vertices - bar.vertices).max() < 1e-5  # float32 cache
    with pytest.raises(UsageError, match="got nothing"):
        load_input("-", stdin=_Pipe(b""))


def test_faces_only_for_point_caches(bar, tmp_path):
    with pytest.raises(UsageError, match=r"^--faces: only for .pc2/.mdd point caches"):
        load_input(tmp_path / "bar.npz", faces=str(tmp_path / "bar.obj"))
    assert load_input(tmp_path / "bar.npz", faces=str(tmp_path / "bar.obj"), strict=False).n_frames == 4


def test_up_fps_and_collected_warnings(bar, tmp_path):
    got = load_input(tmp_path / "bar.npz", up="z", fps=12)
    assert got.up == "+Z" and got.fps == 12.0
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]])  # vertex 3 is in no face: a MeshWarning
    (tmp_path / "iso.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in V) + "f 1 2 3\n")
    seen: list = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing may leak past collect
        load_input(tmp_path / "iso.obj", collect=seen)
    assert len(seen) == 1 and "isolated" in seen[0]


def test_builtin_names_only_when_asked_and_no_such_file(tmp_path, monkeypatch):
    with pytest.raises(UsageError):  # no extension: not a file, and builtins not asked for
        load_input("twist_bar")
    seq = load_input("twist_bar", builtins=meshseq.datasets, fps=10)
    assert seq.fps == 10.0 and np.array_equal(seq.vertices, meshseq.datasets.load("twist_bar").vertices)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "twist_bar").mkdir()  # a folder of that name wins over the built-in
    with pytest.raises(FormatError):
        load_input("twist_bar", builtins=meshseq.datasets)
