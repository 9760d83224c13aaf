"""Shape-quality measures (meshseq.spacetime.quality) against independent computations, the strict-JSON
report, and one test per pipeline stage that goes red when that stage is removed or reversed."""

import json

import numpy as np
import pytest

from meshseq import MeshSequence
from meshseq.datasets import twist_bar
from meshseq.geometry import edges
from meshseq.geometry.control import box_mesh
from meshseq.rotations import fit as rfit
from meshseq.spacetime import Editor, HandleTarget
from meshseq.spacetime import quality as Q
from meshseq.spacetime.reconstruct import FrameSystem
from meshseq.spacetime.report import write_report


def _box(lo=(0, 0, 0), hi=(1, 2, 3)):
    return box_mesh(np.array(lo, float), np.array(hi, float))


def test_volume_of_a_box_and_of_a_box_with_a_hole():
    V, F = _box()
    assert Q.volumes(V[None], F)[0] == pytest.approx(6.0)
    # two triangles of one side removed: the fan closing the hole lies in that side's plane
    assert Q.volumes(V[None], F[2:])[0] == pytest.approx(6.0)
    assert Q.volumes((2 * V + 5)[None], F[2:])[0] == pytest.approx(48.0)


@pytest.mark.parametrize("numba", [True, False])
def test_accumulator_matches_the_direct_measures(numba, monkeypatch):
    monkeypatch.setattr(rfit, "_FORCE_NUMPY", not numba, raising=False)
    if not numba:
        monkeypatch.setenv("MESHSEQ_NO_NUMBA", "1")
    seq = twist_bar(frames=6)
    Vs = seq.vertices
    rng = np.random.default_rng(0)
    out = Vs * np.array([1.0, 1.1, 1.0]) + rng.normal(0, 1e-3, Vs.shape)
    acc = Q.QualityAccumulator(Vs, seq.faces, sample=None)
    acc.add(slice(0, 3), out[:3])
    acc.add(np.array([3, 4, 5]), out[3:])
    vin, vout = Q.volumes(Vs, seq.faces), Q.volumes(out, seq.faces)
    np.testing.assert_allclose(acc.volume_ratio, vout / vin, rtol=1e-10)
    np.testing.assert_array_equal(acc.folded, Q.folded_faces(Vs, out, seq.faces))
    s = Q.edge_stretch(Vs, out, edges(seq.faces))
    np.testing.assert_allclose(acc.stretch[:, 2], np.percentile(s, 99, axis=1), atol=Q.STRETCH_HIST_MAX / Q.STRETCH_BINS)
    np.testing.assert_allclose(acc.stretch[:, -1], s.max(axis=1), rtol=1e-12)
    # exact distortion = the reconstruction module's own eq. (2) measure
    fs = FrameSystem(seq.faces, seq.n_vertices, [0], "uniform")
    np.testing.assert_allclose(acc.distortion, fs.distortion(Vs, out), rtol=1e-8)


def test_folds_count_a_flipped_triangle_and_stretch_is_log_of_the_scale():
    V, F = _box()
    W = V.copy()
    W[0] = V[0] + 3.0 * (V.mean(0) - V[0])  # push a corner through the box: faces at it turn over
    n = Q.folded_faces(V[None], W[None], F)[0]
    Ni = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    No = np.cross(W[F[:, 1]] - W[F[:, 0]], W[F[:, 2]] - W[F[:, 0]])
    assert n == np.count_nonzero((Ni * No).sum(1) < 0) and n > 0
    assert Q.folded_faces(V[None], (2 * V)[None], F)[0] == 0
    np.testing.assert_allclose(Q.edge_stretch(V[None], (2 * V)[None], edges(F)), np.log(2.0))


def test_report_is_strict_json(tmp_path):
    p = tmp_path / "r.json"
    write_report({"a": float("nan"), "b": [1.0, float("inf")], "c": np.float64(-np.inf), "d": np.int64(3)}, p)
    text = p.read_text()
    assert json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON token {c}")) == {
        "a": None, "b": [1.0, None], "c": None, "d": 3}


# ------------------------------------------------------------------ stages that must matter

@pytest.fixture(scope="module")
def twisted():
    """The twist bar with its top turned 60° at two keyframes (bottom held): every stage matters."""
    seq = twist_bar(frames=21)
    h = {"top": seq.groups["top"], "bottom": seq.groups["bottom"]}
    ed = Editor(seq, h)
    c = np.deg2rad(60)
    R = np.array([[np.cos(c), 0, np.sin(c)], [0, 1, 0], [-np.sin(c), 0, np.cos(c)]])
    for f in (4, 16):
        ed.set_keyframe(f, {"top": HandleTarget(translate=[0.0, 0.0, 0.0], rotation=R)})
    res = ed.propagate()
    return seq, ed, res


def test_keyframe_als_lowers_the_energy_of_its_linear_start(twisted):
    """Skipping the ALS global step leaves the keyframe at its linear start."""
    seq, ed, res = twisted
    Vk = seq.vertices[4]
    sys_ = ed.system
    Uc = res.sequence.vertices[4][sys_.constrained]
    lin = sys_.solve(Vk[None], None, Uc[None])
    d_lin = sys_.distortion(Vk[None], lin)[0]
    d_als = sys_.distortion(Vk[None], res.sequence.vertices[4][None])[0]
    assert d_als < 0.5 * d_lin


def test_inbetween_frames_get_interpolated_rotations(twisted):
    """Zeroed propagated rotations (identity everywhere) or a nearest-key step show here: the middle
    frame between the keys must be turned like the keys, and half-way frames differ smoothly."""
    seq, ed, res = twisted
    out = res.sequence.vertices
    q = res.report["quality"]
    # in between the two keys (both 60°) the bar stays twisted: distortion stays near the keys'
    assert q["distortion"]["inbetween_over_keyframes"] < 2.0
    top = ed.handles["top"]
    mid = 10
    P, U = seq.vertices[mid, top] - seq.vertices[mid, top].mean(0), out[mid, top] - out[mid, top].mean(0)
    R = rfit.fit_rotations((U.T @ P)[None])[0]
    angle = np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))
    assert 50 < angle < 70
    # a nearest-key step jumps; the Hermite blend does not: the largest frame-to-frame change of the
    # edit's offset stays within a small multiple of the typical one
    off = np.linalg.norm(out - seq.vertices, axis=2).mean(1)
    steps = np.abs(np.diff(off[4:17]))
    assert steps.max() < 3 * np.median(steps) + 1e-9


def test_hold_outside_keeps_the_edit_before_the_first_key(twisted):
    seq, ed, res = twisted
    out = res.sequence.vertices
    top = ed.handles["top"]
    assert np.linalg.norm(out[0, top] - seq.vertices[0, top], axis=1).max() > 0.05


def test_report_quality_section_and_starts(twisted):
    seq, ed, res = twisted
    rep = res.report
    assert rep["keyframe_starts"] == {"4": "linear", "16": "linear"}
    q = rep["quality"]
    assert len(q["volume_ratio"]["per_frame"]) == seq.n_frames
    assert q["jitter"]["ratio"] == pytest.approx(rep["smoothness"]["ratio"], rel=1e-9)
    json.dumps(rep, allow_nan=False)
    for line in Q.summary_lines(q):
        assert isinstance(line, str) and line


def test_folds_beyond_the_inputs_own_flips():
    # a strip of 4 triangles over 5 frames; the input itself flips triangle 0 at frame 2 (and back),
    # the output flips triangles 0, 2 and 3 at frame 2: 2 and 3 are folds beyond the input's
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 0, 0], [2, 1, 0]], float)
    F = np.array([[0, 1, 2], [1, 3, 2], [1, 4, 3], [4, 5, 3]])
    Vs = np.repeat(V[None], 5, axis=0)
    Vs[2, 0] = [1.5, 1.5, 0.0]  # moves vertex 0 across edge 1-2: triangle 0 turns over in the input
    out = Vs.copy()
    out[2, 0] = [0.0, 0.0, 0.0]  # the output keeps triangle 0 as in frames 1, 3: against the input at 2
    out[2, 4] = [0.5, 1.8, 0.0]  # and turns triangles 2 and 3 over
    assert Q.folded_faces(Vs, out, F).tolist() == [0, 0, 3, 0, 0]
    un = Q.unstable_faces(Vs, F, [0, 1, 2, 3, 4])
    assert un[:, 0].tolist() == [True, True, True, True, True] and not un[:, 1:].any()
    acc = Q.QualityAccumulator(Vs, F, sample=None)
    acc.add(slice(None), out)
    fb = acc.summary(out, [0])["folded_faces"]["beyond_input"]
    assert fb["per_frame"] == [0, 0, 2, 0, 0] and fb["max"] == 2


@pytest.mark.parametrize("holes", [False, True])
def test_fused_frame_pass_matches_the_separate_measures(holes):
    """The report's one pass per frame (``_frame_quality_nb``: volumes with the closing fans, folds, stretch,
    sampled distortion) gives what the separate measures give, and the volumes what numpy's give."""
    seq = twist_bar(frames=6)
    F = seq.faces[[f for f in range(seq.n_faces) if f not in (0, 1, 40, 41)]] if holes else seq.faces
    Vs = seq.vertices
    rng = np.random.default_rng(1)
    out = Vs * np.array([1.0, 1.2, 0.9]) + rng.normal(0, 2e-3, Vs.shape)
    out[3, F[5]] = out[3, F[5][[1, 0, 2]]]  # a fold
    accs = []
    for fused in (True, False):
        acc = Q.QualityAccumulator(Vs, F, sample=40)  # sampled edges and one-rings, as the report does
        acc.fused = fused
        acc.add(slice(0, 4), out[:4])
        acc.add(np.array([4, 5]), out[4:])
        accs.append(acc)
    a, b = accs
    assert a._closure.extra == (2 if holes else 0)
    np.testing.assert_allclose(a.volume_ratio, b.volume_ratio, rtol=1e-13)
    np.testing.assert_allclose(a.volume_ratio, Q.volumes(out, F) / Q.volumes(Vs, F), rtol=1e-12)
    assert a.folded[3] > 0
    np.testing.assert_array_equal(a.folded, b.folded)
    np.testing.assert_array_equal(a.folded_beyond, b.folded_beyond)
    np.testing.assert_array_equal(a.stretch[:, :-1], b.stretch[:, :-1])
    np.testing.assert_allclose(a.stretch[:, -1], b.stretch[:, -1], rtol=1e-13)
    np.testing.assert_allclose(a.distortion, b.distortion, rtol=1e-13)
    assert (a.distortion > 0).all()


@pytest.mark.skipif(not Q.HAVE_NUMBA, reason="the fused pass needs numba")
def test_horn_top_eigenvalue_gives_the_ring_residual_or_declines():
    """The fused pass takes a ring's residual ``sum |e_u - R e_v|^2`` as ``sum |e_u|^2 + |e_v|^2 - 2 lam``;
    against the residual of the rotation :func:`fit_rotations` gives (an SVD-free independent path, checked
    against numpy's SVD here), and it declines (``ok`` False) where the top eigenvalue is repeated."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        Ev = rng.normal(size=(6, 3))  # a ring's rest edges and its deformed edges
        Eu = Ev @ np.linalg.qr(rng.normal(size=(3, 3)))[0].T * rng.uniform(0.5, 1.5) + rng.normal(0, 0.05, (6, 3))
        S = Eu.T @ Ev
        lam, ok = Q._horn_top(S)
        U, _, Vt = np.linalg.svd(S)
        R = U @ np.diag([1, 1, np.sign(np.linalg.det(U @ Vt))]) @ Vt  # Kabsch
        ref = float(((Eu - Ev @ R.T) ** 2).sum())
        assert ok
        total = float((Eu ** 2).sum() + (Ev ** 2).sum())
        assert abs(total - 2 * lam - ref) <= 1e-13 * total
    lam, ok = Q._horn_top(np.diag([1.0, 1.0, -1.0]))  # Horn's matrix diag(1, 1, 1, -3): a triple top eigenvalue
    assert not ok and lam == pytest.approx(1.0, rel=1e-4)  # Newton stalls near a multiple root: hence the fallback
