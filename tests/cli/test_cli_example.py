"""``meshseq example``: built-in sequences written to a file."""

from __future__ import annotations

import pytest

import meshseq
from meshseq import datasets


def test_list(cli):
    res = cli("example", "--list")
    assert res.code == 0
    listed = [line.split()[0] for line in res.out.splitlines() if line.strip()]
    assert listed == datasets.names()
    assert "frames=" in res.out


def test_twist_bar_with_frames_and_param(cli, tmp_path):
    out = tmp_path / "bar.npz"
    res = cli("example", "twist_bar", "-o", out, "--frames", "3", "--param", "angle=90", "-p", "length=2")
    assert res.code == 0, res.err
    seq = meshseq.load(out)
    ref = datasets.load("twist_bar", frames=3, angle=90, length=2)
    assert seq.n_frames == 3 and seq.n_vertices == ref.n_vertices
    assert abs(seq.vertices - ref.vertices).max() < 1e-12


@pytest.mark.parametrize("fmt", ["pc2", "usda"])
def test_example_other_formats(cli, tmp_path, fmt):
    out = tmp_path / f"bar.{fmt}"
    res = cli("example", "twist_bar", "-o", out, "--frames", "2")
    assert res.code == 0, res.err
    assert meshseq.load(out).n_frames == 2


@pytest.mark.parametrize(
    "args,needle",
    [
        (["nosuch", "-o", "x.npz"], "nosuch"),
        (["twist_bar"], "-o"),
        ([], "NAME"),
        (["twist_bar", "-o", "x.npz", "--param", "bogus=1"], "bogus"),
        (["twist_bar", "-o", "x.npz", "--param", "angle"], "--param"),
        (["twist_bar", "-o", "x.npz", "--frames", "0"], "--frames"),
        (["twist_bar", "-o", "x.bad"], "x.bad"),
    ],
)
def test_example_errors(cli, tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    res = cli("example", *args)
    assert res.code == 2 and len(res.err_lines) == 1 and res.err_lines[0].startswith("error: ")
    assert needle in res.err
    assert list(tmp_path.iterdir()) == []


def test_example_existing_output(cli, tmp_path):
    out = tmp_path / "bar.npz"
    out.write_bytes(b"old")
    res = cli("example", "twist_bar", "-o", out, "--frames", "2")
    assert res.code == 2 and "--force" in res.err
    assert out.read_bytes() == b"old"
    assert cli("example", "twist_bar", "-o", out, "--frames", "2", "--force").code == 0
    assert meshseq.load(out).n_frames == 2
