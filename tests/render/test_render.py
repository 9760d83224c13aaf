"""Offscreen rendering on small hand-made sequences: sizes, motion, side by side, files."""

from __future__ import annotations

import numpy as np
import pytest

pv = pytest.importorskip("pyvista")
iio = pytest.importorskip("imageio.v3")

from meshseq import MeshSequence  # noqa: E402
from meshseq.errors import UsageError  # noqa: E402
from meshseq.render import (  # noqa: E402
    Renderer,
    compare,
    render_frames,
    render_to_file,
    save_filmstrip,
    save_image,
    save_video,
)
from meshseq.render import offscreen_available  # noqa: E402
from meshseq.render.output import FILMSTRIP_GAP  # noqa: E402

_OK, _WHY = offscreen_available()
pytestmark = pytest.mark.skipif(not _OK, reason=f"offscreen OpenGL rendering unavailable here: {_WHY}")

SIZE = (64, 48)
BG = np.array([255, 255, 255])


def _cube():
    V = np.array([[x, y, z] for x in (0.0, 1) for y in (0.0, 1) for z in (0.0, 1)])
    F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], dtype=np.int64)
    return V, F


@pytest.fixture(scope="module")
def sliding():
    """A unit cube sliding 4 units along +x over 5 frames."""
    V, F = _cube()
    Vs = np.stack([V + [t, 0, 0] for t in range(5)])
    return MeshSequence(Vs, F, fps=10, name="slide")


def _mesh_mask(img):
    """Pixels of the (blue-grey) surface: bluish, not grey/white like background and ground."""
    img = img.astype(int)
    return (img[..., 2] - img[..., 0]) > 20


def test_render_shape_and_content(sliding):
    with Renderer(sliding, size=SIZE) as r:
        img = r.render(0)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8
    assert _mesh_mask(img).sum() > 20                     # the cube is visible
    assert (np.abs(img.astype(int) - BG).sum(axis=2) < 10).mean() > 0.2   # mostly background


def test_points_move_in_place(sliding):
    imgs = render_frames(sliding, [0, 4], size=SIZE, frame_numbers=False)
    cols = [np.nonzero(_mesh_mask(im))[1].mean() for im in imgs]
    assert cols[1] > cols[0] + 10                         # the cube crossed the picture left to right
    assert not np.array_equal(imgs[0], imgs[1])


def test_same_frame_renders_the_same(sliding):
    with Renderer(sliding, size=SIZE) as r:
        a = r.render(2)
        r.render(4)
        b = r.render(2)
    np.testing.assert_array_equal(a, b)


def test_compare_doubles_width_and_panels_match(sliding):
    with Renderer([sliding, sliding], size=SIZE, labels=None, frame_numbers=False) as r:
        img = r.render(1)
        left, right = r.panels(img)
    assert img.shape == (48, 128, 3)
    # same camera, same mesh: the two panels differ only by the surface colour
    ml = np.abs(left.astype(int) - BG).sum(2) > 30
    mr = np.abs(right.astype(int) - BG).sum(2) > 30
    assert (ml != mr).mean() < 0.02


def test_compare_needs_same_frame_count(sliding):
    with pytest.raises(UsageError, match="same number of frames"):
        Renderer([sliding, sliding[:3]], size=SIZE)


def test_errors(sliding):
    with pytest.raises(UsageError, match="labels"):
        Renderer(sliding, size=SIZE, labels=["a", "b"])
    with Renderer(sliding, size=SIZE) as r:
        with pytest.raises(UsageError, match="out of range"):
            r.render(5)


def test_save_image_png(sliding, tmp_path):
    out = save_image([sliding, sliding], tmp_path / "f.png", frame=3, size=SIZE, labels=["original", "edited"])
    img = iio.imread(out)
    assert img.shape[:2] == (48, 128)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png"]


def test_filmstrip_layout(sliding, tmp_path):
    out = save_filmstrip(sliding, tmp_path / "s.png", [0, 2, 4], size=SIZE)
    img = iio.imread(out)
    assert img.shape[:2] == (48, 3 * 64 + 2 * FILMSTRIP_GAP)
    two = save_filmstrip([sliding, sliding], tmp_path / "s2.png", [0, 4], size=SIZE, labels=["a", "b"])
    img2 = iio.imread(two)
    assert img2.shape[:2] == (2 * 48 + FILMSTRIP_GAP, 2 * 64 + FILMSTRIP_GAP)


def test_gif_frames_and_size(sliding, tmp_path):
    out = save_video(sliding, tmp_path / "v.gif", size=SIZE)
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 5 and frames.shape[1:3] == (48, 64)


def test_mp4_frames_and_size(sliding, tmp_path):
    import imageio.v2 as iio2

    with pytest.warns(UserWarning, match="rounded up to 80x48"):
        out = save_video([sliding, sliding], tmp_path / "v.mp4", frames=[0, 1, 2, 3], size=(72, 40), fps=12)
    reader = iio2.get_reader(out, format="FFMPEG")
    try:
        n = reader.count_frames()
        meta = reader.get_meta_data()
        first = reader.get_data(0)
    finally:
        reader.close()
    assert n == 4
    assert first.shape == (48, 2 * 80, 3)              # panels rounded to multiples of 16
    assert meta["fps"] == pytest.approx(12)


def test_render_to_file_dispatch_and_bad_extension(sliding, tmp_path):
    one = render_to_file(sliding, tmp_path / "one.png", frames=[2], size=SIZE)
    assert iio.imread(one).shape[:2] == (48, 64)
    with pytest.raises(UsageError, match=r"\.png, \.gif or \.mp4"):
        render_to_file(sliding, tmp_path / "x.avi", size=SIZE)
    assert not (tmp_path / "x.avi").exists()


def test_compare_function(sliding, tmp_path):
    moved = sliding.replace(vertices=sliding.vertices + [0, 0.5, 0])
    out = compare(sliding, moved, tmp_path / "c.gif", size=SIZE)
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (5, 48, 128)
    with pytest.raises(UsageError):
        compare(sliding, moved[:2], tmp_path / "d.gif", size=SIZE)
    assert not (tmp_path / "d.gif").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.gif"]


def test_failed_write_leaves_nothing(sliding, tmp_path, monkeypatch):
    import meshseq.render.scene as scene

    calls = {"n": 0}
    real = scene.Renderer.render

    def boom(self, k, show_labels=True):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("disk on fire")
        return real(self, k, show_labels)

    monkeypatch.setattr(scene.Renderer, "render", boom)
    with pytest.raises(RuntimeError):
        save_video(sliding, tmp_path / "v.gif", size=SIZE)
    assert list(tmp_path.iterdir()) == []
