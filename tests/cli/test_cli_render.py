"""``meshseq render``: PNG frame / filmstrip, GIF, MP4, --compare side by side, --force."""

from __future__ import annotations

import re

import numpy as np
import pytest
from clihelpers import cube_sequence, snapshot

import meshseq

iio = pytest.importorskip("imageio.v3")
pytest.importorskip("pyvista")

from meshseq.render import offscreen_available  # noqa: E402
from meshseq.render.output import FILMSTRIP_FRAMES, FILMSTRIP_GAP  # noqa: E402

_OK, _WHY = offscreen_available()
pytestmark = pytest.mark.skipif(not _OK, reason=f"offscreen OpenGL rendering unavailable here: {_WHY}")

W, H = 48, 32


def test_png_single_frame(cli, cube_npz, tmp_path):
    out = tmp_path / "f.png"
    res = cli("render", cube_npz, "-o", out, "--frame", "2", "--size", f"{W}x{H}")
    assert res.code == 0, res.err
    assert iio.imread(out).shape[:2] == (H, W)


def test_png_filmstrip_n_and_at(cli, cube_npz, tmp_path):
    res = cli("render", cube_npz, "-o", tmp_path / "s.png", "--filmstrip", "3", "--size", f"{W}x{H}")
    assert res.code == 0, res.err
    assert iio.imread(tmp_path / "s.png").shape[:2] == (H, 3 * W + 2 * FILMSTRIP_GAP)
    res = cli("render", cube_npz, "-o", tmp_path / "a.png", "--at", "0,3", "--size", f"{W}x{H}")
    assert res.code == 0, res.err
    assert iio.imread(tmp_path / "a.png").shape[:2] == (H, 2 * W + FILMSTRIP_GAP)


def test_png_default_is_a_filmstrip(cli, tmp_path):
    seq = cube_sequence(12)
    p = tmp_path / "long.npz"
    meshseq.save(seq, p)
    res = cli("render", p, "-o", tmp_path / "d.png", "--size", f"{W}x{H}")
    assert res.code == 0, res.err
    n = FILMSTRIP_FRAMES
    assert iio.imread(tmp_path / "d.png").shape[:2] == (H, n * W + (n - 1) * FILMSTRIP_GAP)


def test_gif_frames(cli, cube_npz, tmp_path):
    out = tmp_path / "v.gif"
    res = cli("render", cube_npz, "-o", out, "--size", f"{W}x{H}", "--frames", "1:4")
    assert res.code == 0, res.err
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (3, H, W)


def test_mp4_frames_and_compare(cli, cube_npz, tmp_path):
    import imageio.v2 as iio2

    other = tmp_path / "other.npz"
    seq = meshseq.load(cube_npz)
    meshseq.save(seq.replace(vertices=seq.vertices * 1.5), other)
    out = tmp_path / "v.mp4"
    res = cli("render", cube_npz, "--compare", other, "-o", out, "--size", "64x48", "--fps", "8")
    assert res.code == 0, res.err
    r = iio2.get_reader(out, format="FFMPEG")
    try:
        n, frame0, fps = r.count_frames(), r.get_data(0), r.get_meta_data()["fps"]
    finally:
        r.close()
    assert n == 4 and frame0.shape == (48, 128, 3) and fps == pytest.approx(8)


def test_compare_png_width_doubled(cli, cube_npz, tmp_path):
    other = tmp_path / "other.npz"
    seq = meshseq.load(cube_npz)
    meshseq.save(seq.replace(vertices=seq.vertices + [0, 0.3, 0]), other)
    res = cli("render", cube_npz, "--compare", other, "-o", tmp_path / "c.png", "--frame", "1",
              "--size", f"{W}x{H}", "--labels", "original,edited")
    assert res.code == 0, res.err
    img = iio.imread(tmp_path / "c.png")
    assert img.shape[:2] == (H, 2 * W)
    assert not np.array_equal(img[:, :W], img[:, W:])


def test_compare_needs_same_frame_count(cli, cube_npz, tmp_path):
    short = tmp_path / "short.npz"
    meshseq.save(meshseq.load(cube_npz)[:2], short)
    before = snapshot(tmp_path)
    res = cli("render", cube_npz, "--compare", short, "-o", tmp_path / "c.png")
    assert res.code == 2 and len(res.err_lines) == 1
    assert "short.npz" in res.err and "frames" in res.err
    assert snapshot(tmp_path) == before


def test_existing_output_and_force(cli, cube_npz, tmp_path):
    out = tmp_path / "f.png"
    out.write_bytes(b"keep me")
    res = cli("render", cube_npz, "-o", out, "--frame", "0", "--size", f"{W}x{H}")
    assert res.code == 2 and "--force" in res.err and len(res.err_lines) == 1
    assert out.read_bytes() == b"keep me"
    res = cli("render", cube_npz, "-o", out, "--frame", "0", "--size", f"{W}x{H}", "--force")
    assert res.code == 0
    assert iio.imread(out).shape[:2] == (H, W)


def test_render_refuses_to_write_its_input(cli, tmp_path):
    # an input that happens to be named like an output
    p = tmp_path / "x.png"
    p.write_bytes(b"not a mesh")
    res = cli("render", p, "-o", p, "--force")
    assert res.code == 2 and "input" in res.err
    assert p.read_bytes() == b"not a mesh"


def test_render_subprocess_quiet_stderr(cube_npz, tmp_path):
    from clihelpers import run_subprocess

    res = run_subprocess("render", cube_npz, "-o", tmp_path / "f.png", "--frame", "0", "--size", f"{W}x{H}")
    assert res.code == 0, res.err
    assert len(res.err_lines) == 1 and re.fullmatch(rf"wrote {re.escape(str(tmp_path / 'f.png'))}: 1 frame in [0-9.]+ s",
                                                    res.err_lines[0]), res.err   # no VTK/X11 noise
    assert iio.imread(tmp_path / "f.png").shape[:2] == (H, W)
