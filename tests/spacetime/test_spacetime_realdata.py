"""Edits of real sequences from ../shared/data (skipped where absent): horse gallop and crane."""

from pathlib import Path

import numpy as np
import pytest

import meshseq
from meshseq.pipeline import edit_with_report
from meshseq.spacetime import Editor
from meshseq.spec import editor_from_spec, load_spec
from meshseq.spacetime.rigid import root_frames

ROOT = Path(__file__).resolve().parents[2]


from shared_data import data_path  # noqa: E402


pytestmark = pytest.mark.realdata

EXAMPLES = ROOT / "examples"


@pytest.fixture(scope="module")
def horse():
    return meshseq.load(data_path("horse_gallop", "obj"))


@pytest.fixture(scope="module")
def crane():
    return meshseq.load(data_path("crane", "crane.pc2"))


def test_horse_gallop_head_edit(horse):
    spec = load_spec(EXAMPLES / "horse_gallop.toml")
    out, rep = edit_with_report(horse, spec, keyframe_init="linear")
    assert out.n_frames == 48
    assert max(rep["constraint_error"]["keyframe_targets"].values()) < 1e-9
    assert rep["constraint_error"]["max"] < 1e-9
    # the head went up at the keyframes and in between; the hooves stayed where the gallop has them
    ed = editor_from_spec(horse, spec)
    head, front = ed.handles["head"], ed.handles["front_hooves"]
    lift = out.vertices[:, head, 1].mean(1) - horse.vertices[:, head, 1].mean(1)
    # default paths follow the propagated neck bend between the keys (lift 0.15 / 0.12 at them): the
    # head stays up but less than eq. (5)'s curve keeps it, which stays above 0.1 (measured 0.078 / 0.10)
    assert np.all(lift[6:31] > 0.07)
    curve = edit_with_report(horse, spec, keyframe_init="linear", handle_paths="curve")[0].vertices
    assert np.all((curve[:, head, 1].mean(1) - horse.vertices[:, head, 1].mean(1))[6:31] > 0.1)
    assert np.abs(out.vertices[:, front] - horse.vertices[:, front]).max() < 1e-9
    # no added jitter, little distortion
    assert rep["smoothness"]["ratio"] < 1.1
    assert rep["distortion"]["max"] < 0.02


def test_crane_hand_edit_travels_with_the_body(crane):
    seq = crane[::2]  # 88 frames: keeps the test short
    spec = load_spec(EXAMPLES / "crane.json").to_dict()
    # a sideways offset with the hand's rotation kept (identity): eq. (5) then keeps the offset constant
    # in the root frame, i.e. it turns with the performer
    spec["keyframes"] = [{"frame": 15, "handles": {"right_hand": {
        "translate": [0.15, 0.1, 0.1], "rotate": {"axis": [0, 1, 0], "degrees": 0}}}}]
    out, rep = edit_with_report(seq, spec, keyframe_init="linear", iterations=6, handle_paths="curve")
    assert rep["constraint_error"]["keyframe_targets"]["15"] < 1e-9
    hand = editor_from_spec(seq, spec).handles["right_hand"]
    A, b = root_frames(seq.vertices, stride=5)
    turn = np.degrees(np.arccos(np.clip((np.trace(A, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert turn.max() > 90  # the performer really turns round in this clip
    d_world = out.vertices[:, hand].mean(1) - seq.vertices[:, hand].mean(1)
    d_root = np.einsum("tji,tj->ti", A, d_world)
    assert np.abs(d_root - d_root[15]).max() < 1e-6
    assert np.abs(d_world - d_world[15]).max() > 0.1  # in world space it turned
    assert rep["smoothness"]["ratio"] < 1.1
    assert rep["distortion"]["max"] < 0.05
