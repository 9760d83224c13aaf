"""The five advanced modes end to end through the spacetime Editor, with numbers."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq import MeshSequence
from meshseq.advanced import apply
from meshseq.advanced.curves import GroundPath
from meshseq.advanced.footprints import detect_footprints, handle_trajectory
from meshseq.advanced.mixing import align_trajectory, resample_trajectory
from meshseq.advanced.morphing import morph
from meshseq.advanced.terrain import make_terrain
from meshseq.errors import ConstraintError, SpecError

from bipedhelpers import make_biped

#: a planted foot may drift by this fraction of the diagonal within a footprint
SKATE_RTOL = 1e-6
#: a foot sole sits this close to the terrain (fraction of the diagonal)
CONTACT_RTOL = 1e-3
#: the edited centroids' ground path stays this close to the target curve (fraction of its length)
PATH_RTOL = 0.02
#: a constrained handle reaches its target within this fraction of the diagonal
TARGET_RTOL = 1e-3
#: identity edits and morph ends reproduce the input within this fraction of the diagonal
IDENTITY_RTOL = 1e-6

FEET2 = ["foot_l", "foot_r"]


def _spec(feet, **sections):
    return {"version": 1, "handles": {n: {"group": n} for n in feet}, **sections}


def _skate(seq, ids, a, b):
    c, _ = handle_trajectory(seq.vertices[a:b + 1], ids)
    return float(np.linalg.norm(c - c.mean(0), axis=1).max())


def _check_planted_on(seq, out, report, terrain, feet, skate_tol, contact_tol):
    for n in feet:
        ids = seq.groups[n]
        assert report["footprints"][n], f"no footprints for {n}"
        for f in report["footprints"][n]:
            assert _skate(out, ids, f["start"], f["end"]) < skate_tol
            for k in range(f["start"], f["end"] + 1):
                P = out.vertices[k, ids]
                assert abs((P[:, 1] - terrain.height(P)).min()) < contact_tol


# --- identity edits ---------------------------------------------------------------
@pytest.mark.parametrize("mode", ["footprints", "plane_terrain", "same_path", "mix_with_itself"])
def test_edits_that_change_nothing_give_the_input_back(mode, tmp_path):
    from meshseq.advanced.path import fit_original_path
    from meshseq.io import save

    seq, _ = make_biped(frames=40)
    if mode == "footprints":
        sections = {"footprints": {"handles": FEET2}}
    elif mode == "plane_terrain":  # the feet already stand on y = 0
        sections = {"footprints": {"handles": FEET2, "terrain": {"kind": "plane"}}}
    elif mode == "same_path":  # the walk's own (smoothed) centroid path
        g, _ = fit_original_path(seq)
        sections = {"path": {"points": g.position(np.linspace(0, g.length, 30))[:, [0, 2]].tolist(), "feet": FEET2}}
    else:
        save(seq, tmp_path / "self.npz")
        sections = {"mixing": {"source": "self.npz", "pairs": [{"source": n, "target": n} for n in FEET2]}}
    out, _ = apply(seq, _spec(FEET2, **sections), base_dir=tmp_path)
    assert np.abs(out.vertices - seq.vertices).max() < IDENTITY_RTOL * seq.diagonal


# --- footprints -----------------------------------------------------------------
def test_biped_climbs_stairs_with_planted_feet(biped):
    seq, _ = biped
    # risers away from the box feet's vertex columns (a vertex exactly on a riser is a coin toss)
    terr = {"kind": "stairs", "step_height": 0.1, "step_depth": 0.25, "start": 0.37}
    out, rep = apply(seq, _spec(FEET2, footprints={"handles": FEET2, "terrain": terr}))
    d = seq.diagonal
    _check_planted_on(seq, out, rep, make_terrain(terr), FEET2, SKATE_RTOL * d, CONTACT_RTOL * d)
    # the body climbed with the feet instead of stretching the legs
    top = out.vertices[:, seq.vertices[0, :, 1] > 1.1].mean(1)[:, 1] - seq.vertices[:, seq.vertices[0, :, 1] > 1.1].mean(1)[:, 1]
    assert top[-1] > 0.1 and rep["body_offset_max"] > 0.1


def test_move_one_footprint_and_rotate_all(biped):
    seq, _ = biped
    edits = [{"handle": "foot_l", "index": 1, "translate": [0.0, 0.0, -0.1]},
             {"handle": "foot_r", "rotate": {"axis": [0, 1, 0], "degrees": 10}}]
    out, rep = apply(seq, _spec(FEET2, footprints={"handles": FEET2, "edits": edits}))
    before = detect_footprints(seq, seq.groups["foot_l"], "foot_l")
    a, b = before[1].start, before[1].end
    moved = out.vertices[a:b + 1, seq.groups["foot_l"]].mean(1)
    assert np.allclose(moved, before[1].position + [0, 0, -0.1], atol=TARGET_RTOL * seq.diagonal)
    # an untouched footprint stays where it was
    a0, b0 = before[0].start, before[0].end
    assert np.allclose(out.vertices[a0:b0 + 1, seq.groups["foot_l"]].mean(1), before[0].position,
                       atol=TARGET_RTOL * seq.diagonal)
    from meshseq.advanced.transforms import similarity_fit

    for fr in detect_footprints(seq, seq.groups["foot_r"], "foot_r"):
        ids = seq.groups["foot_r"]
        _, R, _ = similarity_fit(seq.vertices[fr.start, ids], out.vertices[fr.start, ids], scale=False)
        ang = np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))
        assert ang == pytest.approx(10.0, abs=0.1)


def test_footprint_spec_errors_name_the_key(biped):
    seq, _ = biped
    with pytest.raises(SpecError, match=r"footprints.edits\[0\].index"):
        apply(seq, _spec(FEET2, footprints={"handles": FEET2, "edits": [{"handle": "foot_l", "index": 9}]}))
    with pytest.raises(SpecError, match=r"footprints.handles\[0\]"):
        apply(seq, _spec(FEET2, footprints={"handles": ["hoof"]}))
    with pytest.raises(SpecError, match="footprints.bogus"):
        apply(seq, _spec(FEET2, footprints={"handles": FEET2, "bogus": 1}))


# --- path -------------------------------------------------------------------------
@pytest.mark.parametrize("timing", ["keep_speed", "scale"])
def test_biped_follows_a_curved_path_without_foot_skate(timing):
    seq, _ = make_biped(frames=60)
    th = np.linspace(0, np.pi / 2, 25)
    pts = np.c_[1.0 * np.sin(th), 1.0 - np.cos(th)]
    out, rep = apply(seq, _spec(FEET2, path={"points": pts.tolist(), "feet": FEET2, "timing": timing}))
    curve = GroundPath.fit(pts)
    assert np.linalg.norm(out.vertices.mean(1)[:, [0, 2]] - 0, axis=1).max() > 0.5  # it moved
    dist = curve.distance(out.vertices.mean(1))
    # "scale" stretches strides by L_new / L_orig (1.33 here), so averaged footprints pull harder
    assert dist.max() < (PATH_RTOL if timing == "keep_speed" else 1.5 * PATH_RTOL) * curve.length
    for n in FEET2:
        for f in rep["footprints"][n]:
            assert _skate(out, seq.groups[n], f["start"], f["end"]) < SKATE_RTOL * seq.diagonal
    # the walk turned: the last frame heads along +Z (mostly)
    d = out.vertices[-1].mean(0) - out.vertices[-10].mean(0)
    assert d[2] > abs(d[0]) * 0.5
    if timing == "scale":
        assert rep["path"]["arc_length_start_end"][1] == pytest.approx(curve.length, rel=1e-6)


def test_path_from_a_csv_file_plus_terrain(tmp_path):
    seq, _ = make_biped(frames=40)
    (tmp_path / "p.csv").write_text("x,z\n0,0\n0.5,0.1\n1.0,0.3\n")
    terr = {"kind": "slope", "angle_degrees": 8.0, "start": 0.3}
    spec = _spec(FEET2, path={"file": "p.csv", "feet": FEET2},
                 footprints={"handles": FEET2, "terrain": terr, "align_normal": True})
    out, rep = apply(seq, spec, base_dir=tmp_path)
    _check_planted_on(seq, out, rep, make_terrain(terr), FEET2, SKATE_RTOL * seq.diagonal,
                      CONTACT_RTOL * seq.diagonal)
    assert rep["advanced_mode"] == "footprints+path"


def test_path_on_a_sequence_that_does_not_travel():
    seq, _ = make_biped(frames=10, speed=0.0, lift=0.0)
    with pytest.raises(ConstraintError, match="barely moves"):
        apply(seq, _spec(FEET2, path={"points": [[0, 0], [1, 1]], "feet": FEET2}))


# --- mixing -----------------------------------------------------------------------
def test_mixing_target_handles_follow_the_aligned_source(tmp_path):
    from meshseq.io import save

    target, _ = make_biped(frames=40)
    source, _ = make_biped(frames=30, period=15, speed=0.03, lift=0.15)
    save(source, tmp_path / "src.npz")
    spec = _spec(FEET2, mixing={"source": "src.npz", "pairs": [{"source": "foot_l", "target": "foot_l"},
                                                               {"source": "foot_r", "target": "foot_r"}]})
    out, rep = apply(target, spec, base_dir=tmp_path)
    assert out.n_frames == 40
    for n in FEET2:
        cs, Rs = resample_trajectory(*handle_trajectory(source.vertices, source.groups[n]), 40)
        ct, _ = handle_trajectory(target.vertices, target.groups[n])
        s, R, t = align_trajectory(cs, ct, "similarity")
        want = s * cs @ R.T + t
        got, _ = handle_trajectory(out.vertices, target.groups[n])
        assert np.abs(got - want).max() < TARGET_RTOL * target.diagonal
        assert rep["mixing"]["fits"][n]["scale"] == pytest.approx(s)
    # the lift of the source (0.15 vs 0.08) came through
    assert out.vertices[:, target.groups["foot_l"], 1].max() > 0.1


def test_mixing_unknown_target_handle(biped):
    seq, _ = biped
    with pytest.raises(SpecError, match=r"mixing.pairs\[0\].target"):
        apply(seq, _spec(FEET2, mixing={"source": "dataset:walker", "pairs": [{"source": "foot_fl", "target": "x"}]}))


# --- filtering --------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["cartoon", "gaussian"])
def test_filter_strength_zero_gives_the_input_back(biped, kind):
    seq, _ = biped
    seq2 = seq.replace(groups={**seq.groups, "top": np.flatnonzero(seq.vertices[0, :, 1] > 1.15)})
    spec = _spec(FEET2 + ["top"], filter={"kind": kind, "strength": 0.0, "feet": FEET2})
    out, _ = apply(seq2, spec)
    assert np.abs(out.vertices - seq.vertices).max() < IDENTITY_RTOL * seq.diagonal


def test_cartoon_filter_moves_the_body_but_never_the_footprints(biped):
    seq, _ = biped
    seq2 = seq.replace(groups={**seq.groups, "top": np.flatnonzero(seq.vertices[0, :, 1] > 1.15)})
    spec = _spec(FEET2 + ["top"], filter={"kind": "cartoon", "sigma": 2.0, "strength": 4.0, "feet": FEET2,
                                          "parents": {"top": "foot_l"}})
    out, rep = apply(seq2, spec)
    top = seq2.groups["top"]
    assert np.abs(out.vertices[:, top] - seq.vertices[:, top]).max() > 1e-3 * seq.diagonal
    for n in FEET2:
        for f in detect_footprints(seq, seq.groups[n], n):
            got = out.vertices[f.start:f.end + 1, seq.groups[n]].mean(1)
            assert np.abs(got - f.position).max() < TARGET_RTOL * seq.diagonal


def test_filter_hierarchy_cycle_is_a_spec_error(biped):
    seq, _ = biped
    with pytest.raises(SpecError, match="cycle"):
        apply(seq, _spec(FEET2, filter={"parents": {"foot_l": "foot_r", "foot_r": "foot_l"}}))


# --- morphing ---------------------------------------------------------------------
def test_morph_ends_reproduce_source_and_target(biped):
    seq, _ = biped
    # target: the same connectivity, a fatter creature walking with a higher lift
    tgt, _ = make_biped(frames=30, lift=0.15)
    tgt = tgt.replace(vertices=tgt.vertices * [1.0, 0.8, 1.5])
    out, rep = morph(seq, tgt, (10, 25), (5, 20), frames=12)
    m = rep["morph"]
    o, N = m["blend_start"], m["blended_frames"]
    d = seq.diagonal
    assert np.abs(out.vertices[:o] - seq.vertices[:10]).max() == 0
    assert np.abs(out.vertices[o] - seq.vertices[10]).max() < IDENTITY_RTOL * d
    R, t = np.array(m["alignment"]["rotation"]), np.array(m["alignment"]["translation"])
    assert np.abs(out.vertices[o + N - 1] - (tgt.vertices[20] @ R.T + t)).max() < IDENTITY_RTOL * d
    assert out.n_frames == 10 + 12 + (30 - 21)
    # halfway is in between in shape
    mid = out.vertices[o + N // 2]
    ext = mid.max(0) - mid.min(0)
    assert np.ptp(seq.vertices[10], 0)[2] < ext[2] < np.ptp(tgt.vertices[20] @ R.T, 0)[2]


def test_morph_keeps_marked_footprints_planted(biped):
    seq, _ = biped
    tgt, _ = make_biped(frames=40, lift=0.15)
    tgt = tgt.replace(vertices=tgt.vertices * [1.0, 1.0, 1.3])
    out, rep = morph(seq, tgt, (0, 39), (0, 39), feet={n: seq.groups[n] for n in FEET2})
    fps = rep["morph"]["footprints"]
    assert sum(len(v) for v in fps.values()) >= 3
    for n, lst in fps.items():
        for a, b in lst:
            assert _skate(out, seq.groups[n], a, b) < 1e-4 * seq.diagonal


def test_morph_different_connectivity_is_explained(biped):
    seq, _ = biped
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    other = MeshSequence(np.stack([V, V]), [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    with pytest.raises(ConstraintError, match="remesh"):
        morph(seq, other, (0, 5), (0, 1))


def test_mixing_hold_keeps_a_handle_where_the_target_has_it(tmp_path):
    from meshseq.io import save

    target, _ = make_biped(frames=30)
    top = np.flatnonzero(target.vertices[0, :, 1] > 1.15)
    target = target.replace(groups={**target.groups, "top": top})
    source, _ = make_biped(frames=30, lift=0.2)
    save(source, tmp_path / "src.npz")
    spec = _spec(FEET2 + ["top"], mixing={"source": "src.npz", "hold": ["top"],
                                          "pairs": [{"source": "foot_l", "target": "foot_l"}]})
    out, _ = apply(target, spec, base_dir=tmp_path)
    assert np.abs(out.vertices[:, top].mean(1) - target.vertices[:, top].mean(1)).max() < TARGET_RTOL * target.diagonal
    with pytest.raises(SpecError, match=r"mixing.hold\[0\]"):
        apply(target, _spec(FEET2, mixing={"source": "src.npz", "hold": ["foot_l"],
                                           "pairs": [{"source": "foot_l", "target": "foot_l"}]}), base_dir=tmp_path)


def test_spec_keyframes_combine_with_footprints(biped):
    seq, _ = biped
    top = np.flatnonzero(seq.vertices[0, :, 1] > 1.15)
    seq2 = seq.replace(groups={**seq.groups, "top": top})
    spec = _spec(FEET2 + ["top"], footprints={"handles": FEET2},
                 keyframes=[{"frame": 20, "handles": {"top": {"translate": [0.0, 0.0, 0.1]}}}])
    out, rep = apply(seq2, spec)
    shift = out.vertices[:, top].mean(1) - seq.vertices[:, top].mean(1)
    assert np.allclose(shift[20], [0, 0, 0.1], atol=TARGET_RTOL * seq.diagonal)
    # spread over the other frames (held before / after the only key), feet still planted
    assert np.allclose(shift[:, 2], 0.1, atol=1e-3)
    for n in FEET2:
        for f in rep["footprints"][n]:
            assert _skate(out, seq.groups[n], f["start"], f["end"]) < SKATE_RTOL * seq.diagonal


def test_advanced_sections_that_run_alone_refuse_company(biped):
    seq, _ = biped
    with pytest.raises(SpecError, match="cannot be combined"):
        apply(seq, _spec(FEET2, filter={}, footprints={"handles": FEET2}))
    with pytest.raises(SpecError, match="keyframes"):
        apply(seq, _spec(FEET2, filter={}, keyframes=[{"frame": 1, "handles": {"foot_l": {}}}]))


def test_footprints_on_an_obj_terrain(biped, tmp_path):
    from meshseq.advanced.terrain import BumpsTerrain

    seq, _ = biped
    V, F = BumpsTerrain(amplitude=0.05, wavelength=0.8).to_mesh([-0.5, 0, -0.5], [1.5, 0, 1.0], resolution=81)
    with open(tmp_path / "ground.obj", "w") as fh:
        fh.writelines(f"v {x:.9f} {y:.9f} {z:.9f}\n" for x, y, z in V)
        fh.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F)
    terr = {"kind": "obj", "file": "ground.obj"}
    out, rep = apply(seq, _spec(FEET2, footprints={"handles": FEET2, "terrain": terr}), base_dir=tmp_path)
    _check_planted_on(seq, out, rep, make_terrain(terr, base_dir=tmp_path), FEET2, SKATE_RTOL * seq.diagonal,
                      CONTACT_RTOL * seq.diagonal)
    # every footprint is turned to the terrain normal under it
    from meshseq.advanced.terrain import MeshTerrain

    T = MeshTerrain(V, F)
    for n in FEET2:
        for f in rep["footprints"][n]:
            R = np.array(f["rotation"])
            n0 = T.normal(np.array([f["position"]]))[0]
            assert np.dot(R @ [0, 1, 0], n0) > 0.999


def test_up_axis_z_gives_the_same_edit_rotated():
    """The biped turned so +Z is up: path + stairs with up = '+Z' is the +Y edit, rotated."""
    seq, _ = make_biped(frames=40)
    Q = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # +Y -> +Z, +Z -> -Y
    rot = seq.replace(vertices=seq.vertices @ Q.T)
    pts_y = [[0.0, 0.0], [0.4, 0.05], [0.8, 0.2]]  # (x, z) ground coordinates for +Y up
    pts_z = [[x, -z] for x, z in pts_y]  # (x, y) for +Z up: z maps to -y
    terr = {"kind": "stairs", "step_height": 0.1, "step_depth": 0.25, "start": 0.37}
    a, _ = apply(seq, _spec(FEET2, path={"points": pts_y, "feet": FEET2},
                            footprints={"handles": FEET2, "terrain": terr}))
    b, _ = apply(rot, _spec(FEET2, path={"points": pts_z, "feet": FEET2, "up": "+Z"},
                            footprints={"handles": FEET2, "terrain": terr, "up": "+Z"}))
    assert np.abs(b.vertices - a.vertices @ Q.T).max() < 1e-6 * seq.diagonal
