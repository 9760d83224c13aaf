"""``meshseq info`` / ``render`` on the real sequences in ../shared/data (skipped where absent)."""

from __future__ import annotations

import json
import pytest
from clihelpers import data_path

pytestmark = pytest.mark.realdata

CASES = [
    # (path below ../shared/data, frames, vertices, faces, closed: None = not documented)
    (("horse_gallop", "obj"), 48, 8431, 16843, False),        # one hoof has a slit
    (("crane", "crane.pc2"), 175, 10002, 20000, True),         # watertight capture
    (("elastic_cow", "elastic_cow.mdd"), 204, 2904, 5804, None),
    (("dembones_bone", "Bone_Anim.abc"), 400, 754, 1504, None),
    (("dembones_bone", "dembones_bone.npz"), 400, 754, 1504, None),
    (("elephant_gallop", "elephant_gallop.npz"), 48, 42321, 84638, None),
]


@pytest.mark.parametrize("parts,frames,vertices,faces,closed", CASES, ids=[c[0][0] + "/" + c[0][-1] for c in CASES])
def test_info_documented_counts(cli, parts, frames, vertices, faces, closed):
    path = data_path(*parts)
    if path.suffix == ".abc":
        pytest.importorskip("alembic3d", reason="Alembic needs the [alembic] extra (alembic3d)")
    res = cli("info", path, "--json")
    assert res.code == 0, res.err
    info = json.loads(res.out)
    assert (info["frames"], info["vertices"], info["faces"]) == (frames, vertices, faces)
    assert info["connectivity"] == "constant"
    assert info["components"] == 1
    assert info["bbox"]["diagonal"] > 0
    if closed is not None:
        assert info["closed"] is closed


def test_info_horse_table(cli):
    """The done-when check: ``meshseq info horse_gallop/obj`` reports 48 frames, 8431 vertices, 16843 faces."""
    res = cli("info", data_path("horse_gallop", "obj"))
    assert res.code == 0, res.err
    rows = {line.split()[0]: line.split()[1] for line in res.out.splitlines() if line.strip()}
    assert (rows["frames"], rows["vertices"], rows["faces"]) == ("48", "8431", "16843")


def test_render_real_compare_filmstrip(cli, tmp_path):
    iio = pytest.importorskip("imageio.v3")
    pytest.importorskip("pyvista")
    from meshseq.render import offscreen_available

    ok, why = offscreen_available()
    if not ok:
        pytest.skip(f"offscreen OpenGL rendering unavailable here: {why}")
    cow = data_path("elastic_cow", "elastic_cow.mdd")
    small = tmp_path / "cow.npz"
    assert cli("convert", cow, small, "--frames", "0:40").code == 0
    res = cli("render", small, "--compare", small, "-o", tmp_path / "cow.png", "--at", "0,20,39",
              "--size", "96x64")
    assert res.code == 0, res.err
    from meshseq.render.output import FILMSTRIP_GAP

    assert iio.imread(tmp_path / "cow.png").shape[:2] == (2 * 64 + FILMSTRIP_GAP, 3 * 96 + 2 * FILMSTRIP_GAP)
