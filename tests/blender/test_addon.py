"""The Blender add-on, driven headless in Blender itself: export, edit, re-import, compare with ``meshseq edit``.

Four scenes built in Blender (``drive_addon.py``): a bar bent by a two-bone armature (object moved,
rotated and scaled, quads, UVs, overlapping vertex groups), the elastic cow animated by a Mesh
Cache modifier reading the shared MDD, and the Dem Bones tube imported by Blender's Alembic importer
(a Mesh Sequence Cache modifier under a parent), and a grid animated by a shape key.  In each, a keyframe empty is added for one handle and moved,
and the add-on's *Edit* operator runs ``meshseq edit`` and adds the result on a copy.
"""

from __future__ import annotations

import json
import os
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import meshseq
import meshseq.io
from meshseq.pipeline import edit

from blenderhelpers import ROOT, run_blender

from shared_data import DATA, data_path

#: Blender's copy vs `meshseq edit` run directly: the PC2 is float32 (positions of size ~2)
ROUND_TRIP_ATOL = 1e-6
SCENES = ["bar", "cow", "abc", "keys"]
#: the edited handle's centroid reaches the moved empty (fraction of the bar's size)
TARGET_RTOL = 1e-4


@pytest.fixture(scope="module")
def scenes(blender_python, addon_zip, tmp_path_factory):
    out = tmp_path_factory.mktemp("blender_addon")
    args = {"out": str(out), "zip": str(addon_zip), "meshseq": str(Path(sys.executable).parent / "meshseq"),
            "screenshot": str(out / "screenshot.png")}
    if os.environ.get("MESHSEQ_SCREENSHOT"):  # make blender-screenshot: the picture of docs/blender.md
        args["screenshot"] = str(Path(os.environ["MESHSEQ_SCREENSHOT"]).resolve())
    cow = DATA / "elastic_cow" / "elastic_cow.obj"
    if cow.exists():
        args.update(cow_obj=str(cow), cow_mdd=str(cow.with_suffix(".mdd")))
    abc = DATA / "dembones_bone" / "Bone_Anim.abc"
    if abc.exists():
        args["abc"] = str(abc)
    run_blender(blender_python, "drive_addon.py", args, out)
    return out


def _load(scenes: Path, name: str):
    if not (scenes / f"{name}.npz").exists():
        pytest.skip(f"{name}: not run (shared data absent)")
    d = dict(np.load(scenes / f"{name}.npz"))
    info = json.loads((scenes / f"{name}.json").read_text())
    return d, info, meshseq.load(info["input"])


@pytest.mark.parametrize("name", SCENES)
def test_blender_copy_equals_meshseq_edit_run_directly(scenes, name):
    d, info, seq = _load(scenes, name)
    direct = edit(seq, info["spec"])
    err = np.abs(direct.vertices - d["edited"]).max()
    print(f"{name}: Blender Mesh Cache copy vs meshseq edit: max |dx| = {err:.3g}")
    assert err <= ROUND_TRIP_ATOL
    assert np.abs(direct.vertices - seq.vertices).max() > 0.01 * seq.diagonal  # the edit did something


@pytest.mark.parametrize("name", SCENES)
def test_the_original_is_untouched_and_the_copy_sits_where_it_does(scenes, name):
    d, info, _ = _load(scenes, name)
    np.testing.assert_array_equal(d["after"], d["before"])
    assert info["mods_after"] == info["mods_before"]
    np.testing.assert_array_equal(d["world_copy"], d["world_obj"])
    assert d["copy_modifiers"].tolist() == ["MESH_CACHE"]


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.realdata) if n in ("cow", "abc") else n
                                  for n in SCENES])  # cow and abc compare with the files in ../shared/data
def test_the_exported_sequence_is_what_blender_evaluates(scenes, name):
    d, info, seq = _load(scenes, name)
    np.testing.assert_array_equal(seq.vertices, d["before"])
    assert seq.up == "+Z"
    spec = json.loads(Path(info["spec"]).read_text())
    assert list(spec["handles"]) == {"bar": ["bottom", "top"], "cow": ["front", "back"], "abc": ["root", "tip"],
                                     "keys": ["left", "right"]}[name]
    if name == "bar":
        assert seq.fps == 24 and seq.start_frame == 1
        assert sorted(seq.groups) == ["Bone0", "Bone1", "bottom", "top", "unused"]
        assert seq.n_faces == 2 * 80 + 2 * 2  # quads triangulated by Blender's loop triangles
        assert seq.uvs is not None and seq.uvs.shape == (seq.n_faces, 3, 2)
        # the UVs set per loop in the test: u = z / 2 of the corner's vertex (frame 1 = rest pose)
        rest_z = seq.vertices[0][seq.faces][..., 2]
        np.testing.assert_allclose(seq.uvs[..., 0], rest_z / 2.0, atol=1e-6)
    elif name == "cow":
        mdd = meshseq.load(data_path("elastic_cow", "elastic_cow.mdd"))
        np.testing.assert_array_equal(seq.vertices, mdd.vertices[: seq.n_frames])  # the Mesh Cache, exactly
    elif name == "keys":  # the shape key's value goes 0 -> 1 over frames 1..16 (Bezier): the bump grows
        bump = seq.vertices[:, :, 2].max(axis=1)
        assert bump[0] == 0 and abs(bump[-1] - 0.3) < 1e-6 and np.all(np.diff(bump) >= 0)
    else:  # Blender frames 1..40 are the Alembic samples at 1/24 .. 40/24 s, in the shape's own space,
        # which Blender's importer turns from Alembic's Y up to its Z up: (x, y, z) -> (x, -z, y)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", meshseq.MeshWarning)  # its quads are triangulated
            tube = meshseq.io.load(data_path("dembones_bone", "Bone_Anim.abc"), local=True)
        x, y, z = np.moveaxis(tube.vertices[: seq.n_frames], -1, 0)
        np.testing.assert_array_equal(seq.vertices, np.stack([x, -z, y], axis=-1))


@pytest.mark.parametrize("name", SCENES)
def test_the_keyframe_handle_reaches_the_moved_empty(scenes, name):
    d, info, seq = _load(scenes, name)
    k = int(d["key"][0])
    M = d["world_copy"][k]
    c = d["edited"][k][seq.groups[info["handle"]]].mean(0)
    world = M[:3, :3] @ c + M[:3, 3]
    assert np.linalg.norm(world - d["target_world"]) < TARGET_RTOL * seq.diagonal * np.abs(M[:3, :3]).max()


def test_the_operators_refuse_with_a_message(scenes):
    got = json.loads((scenes / "refusals.json").read_text())
    assert "no keyframe: add one" in got["no_keyframe"]
    assert "evaluates to 289 vertices, the mesh has 81" in got["subdivided"] and "subdivision" in got["subdivided"]


def test_screenshot_rendered_by_blender(scenes):
    from PIL import Image

    shot = Path(os.environ.get("MESHSEQ_SCREENSHOT") or scenes / "screenshot.png")
    im = np.asarray(Image.open(shot).convert("RGB"), float)
    assert im.shape == (500, 800, 3)
    orange = (im[..., 0] - im[..., 2] > 60) & (im[..., 0] > 100)
    grey = (np.abs(im[..., 0] - im[..., 2]) < 8) & (im[..., 0] > 100)  # the background is 58
    assert orange.sum() > 800 and grey.sum() > 800  # both bars are in the picture
