"""The studio's edit session: handles, spec round trips and library calls, without a browser."""

from __future__ import annotations

import numpy as np
import pytest

from meshseq.errors import SpecError, UsageError
from meshseq.spec import editor_from_spec
from meshseq.spec.models import load_spec
from meshseq.rotations.quaternion import quat_wxyz_to_matrix
from meshseq.studio.session import EditSession

#: the studio re-solves nothing itself, so a replay agrees to round-off
REPLAY_ATOL = 1e-9





@pytest.fixture
def bar():
    from meshseq.datasets.twist_bar import twist_bar

    return twist_bar(frames=8, cross_divisions=4, length_divisions=8)


def ends(seq):
    y = seq.vertices[0, :, 1]
    return int(np.flatnonzero(np.isclose(y, y.min()))[0]), int(np.flatnonzero(np.isclose(y, y.max()))[0])


def test_create_handles_by_sphere_and_rings(bar):
    s = EditSession(bar)
    lo, hi = ends(bar)
    h = s.create_handle(lo, mode="rings", rings=1, name="base")
    assert lo in h.ids and h.ids.size > 1
    # a ring grown over an existing handle stops at it; a seed inside a handle is refused
    with pytest.raises(UsageError, match="already belongs"):
        s.create_handle(lo, mode="rings", rings=0)
    h2 = s.create_handle(hi, mode="sphere", radius=0.3, name="tip")
    d = np.linalg.norm(bar.vertices[0, h2.ids] - bar.vertices[0, hi], axis=1)
    assert d.max() <= 0.3 and not np.intersect1d(h.ids, h2.ids).size
    assert list(s.state.handles) == ["base", "tip"] and s.state.selected == "tip"


def test_spec_round_trip_through_toml_and_json(bar, tmp_path):
    s = EditSession(bar)
    lo, hi = ends(bar)
    s.create_handle(lo, mode="rings", rings=1, name="base")
    s.create_handle(hi, mode="rings", rings=1, name="tip")
    R = quat_wxyz_to_matrix([np.cos(0.2), 0, np.sin(0.2), 0])
    s.state.set_target(2, "tip", [0.1, 0.0, -0.05])
    s.state.set_target(6, "tip", [0.0, 0.2, 0.0], rotation=R)
    spec = s.to_spec()
    assert load_spec(spec).keyframes[1].handles["tip"].rotate.matrix is not None
    assert spec["keyframes"][0]["handles"]["base"] == {"translate": [0.0, 0.0, 0.0]}  # pinned
    for name in ("edit.toml", "edit.json"):
        path = s.save_spec(tmp_path / name)
        t = EditSession(bar, spec=path)
        assert t.to_spec() == spec
        assert np.allclose(t.state.keyframes[6]["tip"].rotation, R)


def test_load_spec_resolves_sphere_group_and_position(bar):
    _, hi = ends(bar)
    seq = bar.replace(groups={"bottom": np.flatnonzero(bar.vertices[0, :, 1] == 0)})
    c_hi = bar.vertices[4, hi]
    spec = {
        "version": 1,
        "handles": {"b": {"group": "bottom"}, "t": {"sphere": {"frame": 4, "center": list(c_hi), "radius": 0.2}}},
        "keyframes": [{"frame": 4, "handles": {"t": {"position": [0.0, 3.0, 0.0]},
                                                "b": {"rotate": {"axis": [0, 1, 0], "degrees": 90}}}}],
    }
    s = EditSession(seq, spec=spec)
    assert np.array_equal(s.state.handles["b"].ids, seq.groups["bottom"])
    t_ids = s.state.handles["t"].ids
    assert hi in t_ids
    assert np.allclose(s.handle_centroid("t", 4), [0.0, 3.0, 0.0])
    Rb = s.state.keyframes[4]["b"].rotation
    assert np.allclose(Rb @ [1, 0, 0], [0, 0, -1], atol=1e-12)


def test_a_loaded_spec_propagates_as_meshseq_edit_reads_it(bar):
    from meshseq.pipeline import edit
    from meshseq.spacetime import Editor

    lo, hi = ends(bar)
    # a rotation matrix that is orthonormal only to 1e-8 (as a hand-edited or rounded file has it)
    R6 = quat_wxyz_to_matrix([np.cos(0.3), 0.0, np.sin(0.3), 0.0]) + 1e-8 * np.eye(3)
    spec = {
        "version": 1,
        "handles": {"base": {"sphere": {"frame": 0, "center": list(bar.vertices[0, lo]), "radius": 0.3}},
                    "tip": {"vertices": [hi]}},
        "keyframes": [
            {"frame": 2, "handles": {"tip": {"translate": [0.1, 0.0, 0.0],
                                             "rotate": {"axis": [0, 1, 0], "degrees": 30}}}},
            {"frame": 6, "handles": {"tip": {"translate": [0.0, 0.2, 0.0], "rotate": {"matrix": R6.tolist()}}}},
        ],
    }
    s = EditSession(bar, spec=spec)
    ed = editor_from_spec(bar, spec)
    assert np.array_equal(s.state.handles["base"].ids, ed.handles["base"])
    for k in (2, 6):
        assert np.array_equal(s.state.keyframes[k]["tip"].rotation, ed.keyframe(k)[0]["tip"].rotation)
    assert np.abs(s.propagate().vertices - edit(bar, spec).vertices).max() <= REPLAY_ATOL


@pytest.mark.parametrize(
    "spec, key",
    [
        ({"version": 1, "handles": {"h": {"vertices": [10**6]}}}, "handles.h"),
        ({"version": 1, "handles": {"h": {"group": "nope"}}}, "handles.h"),
        ({"version": 1, "handles": {"h": {"vertices": [0]}}, "keyframes": [{"frame": 99, "handles": {}}]},
         "keyframes[0].frame"),
        ({"version": 1, "handles": {"h": {"vertices": [0]}},
          "keyframes": [{"frame": 1, "influence": [2, 3], "handles": {"h": {"translate": [0, 0, 0]}}}]},
         "keyframes[0].influence"),
    ],
)
def test_load_spec_errors_name_the_key(bar, spec, key):
    with pytest.raises(SpecError, match=key.replace("[", r"\[").replace("]", r"\]")):
        EditSession(bar, spec=spec)


def test_remove_keyframe_and_display(bar):
    s = EditSession(bar)
    s.create_handle(0, mode="rings", rings=0)
    s.state.set_target(3, "handle_1", [1.0, 0, 0])
    s.previews[3] = bar.vertices[3] + 1.0
    s.state.set_frame(3)
    assert np.allclose(s.display_vertices(), bar.vertices[3] + 1.0)
    assert np.allclose(s.display_vertices(which="original"), bar.vertices[3])
    s.remove_keyframe(3)
    assert s.state.keyframe_frames() == [] and np.allclose(s.display_vertices(), bar.vertices[3])
    with pytest.raises(UsageError, match="propagate"):
        s.propagate()
    with pytest.raises(UsageError, match="export"):
        s.export("x.npz")


def test_pick_on_displayed_mesh(bar):
    s = EditSession(bar)
    _, hi = ends(bar)
    p = bar.vertices[0, hi]
    v = s.pick(p + [0, 1.0, 0], [0, -1, 0])
    assert v is not None and np.linalg.norm(bar.vertices[0, v] - p) < 0.5



def test_drag_solves_keyframe_and_propagate_replays(bar, tmp_path):
    from meshseq.pipeline import edit

    s = EditSession(bar)
    lo, hi = ends(bar)
    s.create_handle(lo, mode="rings", rings=1, name="base")
    s.create_handle(hi, mode="rings", rings=1, name="tip")
    tip = s.state.handles["tip"].ids
    for step in (0.05, 0.1, 0.15):  # a drag: a few previews, then the release
        V = s.drag("tip", 3, [step, 0, 0])
    V = s.drag("tip", 3, [0.15, 0, 0], final=True)
    assert np.allclose(V[tip].mean(0), bar.vertices[3, tip].mean(0) + [0.15, 0, 0], atol=1e-3)
    s.drag("tip", 6, [0, 0, 0.1], final=True)
    out = s.propagate()
    assert out.n_frames == bar.n_frames and not s.state.result_stale
    path = s.save_spec(tmp_path / "e.toml")
    replay = edit(bar, load_spec(path))
    assert np.allclose(replay.vertices, out.vertices, atol=REPLAY_ATOL)
    exp = s.export(tmp_path / "out.npz")
    from meshseq import load

    assert np.allclose(load(exp).vertices, out.vertices, atol=1e-6)
    with pytest.raises(Exception, match="exists"):
        s.export(tmp_path / "out.npz")


def test_a_second_propagate_depends_on_the_spec_only(bar):
    """Keyframes solved warm, re-edited and removed between two propagates: the result is a fresh replay's."""
    from meshseq.pipeline import edit

    s = EditSession(bar)
    lo, hi = ends(bar)
    s.create_handle(lo, mode="rings", rings=1, name="base")
    s.create_handle(hi, mode="rings", rings=1, name="tip")
    s.drag("tip", 3, [0.15, 0, 0], final=True)
    s.drag("tip", 6, [0, 0, 0.1], final=True)
    first = s.propagate().vertices.copy()
    for step in (0.12, 0.16):  # keyframe 6 dragged on from its warm solution; 3 keeps its solve
        s.drag("tip", 6, [0, step, 0.1])
    s.drag("tip", 6, [0, 0.2, 0.1], final=True)
    s.drag("tip", 5, [0.05, 0, 0], final=True)
    s.remove_keyframe(5)
    s.rename_handle("base", "root")  # the handle order changes too (the renamed one goes last)
    out = s.propagate().vertices
    assert list(s.to_spec()["handles"]) == ["tip", "root"]
    assert np.abs(out - first).max() > 0.05
    assert np.abs(out - edit(bar, s.to_spec()).vertices).max() <= REPLAY_ATOL


def test_footprints_and_path_become_spec_sections_that_replay(tmp_path):
    from meshseq.datasets import walker
    from meshseq.pipeline import edit

    seq = walker(frames=40, resolution=0.5)
    s = EditSession(seq)
    h = s.create_handle(int(seq.groups["foot_fl"][0]), name="fl", radius=0.02 * seq.diagonal)
    fps = s.detect_footprints(["fl"])["fl"]
    assert len(fps) >= 2 and all(f.end >= f.start for f in fps)
    with pytest.raises(UsageError, match="index"):
        s.move_footprint("fl", len(fps), [0, 0.1, 0])
    s.move_footprint("fl", 1, [0, 0.1, 0])
    out = s.propagate()
    f1 = fps[1]
    lift = out.vertices[f1.start:f1.end + 1, h.ids].mean(1) - seq.vertices[f1.start:f1.end + 1, h.ids].mean(1)
    assert np.allclose(lift, [0, 0.1, 0], atol=0.02)  # the planted foot went up by the edit
    lo, hi = seq.bbox
    with pytest.raises(UsageError, match="path"):
        s.set_path([[0, 0, 0]])
    s.set_path([[lo[0], 0, 0], [(lo[0] + hi[0]) / 2, 0, 0.5], [hi[0], 0, 1.5]])
    spec = s.to_spec()
    assert spec["footprints"]["edits"] == [{"handle": "fl", "index": 1, "translate": [0.0, 0.1, 0.0]}]
    assert spec["path"]["feet"] == ["fl"] and len(spec["path"]["points"]) == 3
    out2 = s.propagate()
    assert abs(out2.vertices[-1].mean(0)[2] - seq.vertices[-1].mean(0)[2]) > 0.05  # it turned off the line
    path = s.save_spec(tmp_path / "walk.toml")
    assert np.allclose(edit(seq, load_spec(path)).vertices, out2.vertices, atol=REPLAY_ATOL)
    # and the studio reads the sections back
    t = EditSession(seq, spec=path)
    assert t.foot_handles == ["fl"] and len(t.path) == 3
    assert np.allclose(t.footprint_edits[("fl", 1)], [0, 0.1, 0])


@pytest.mark.realdata
@pytest.mark.slow
def test_horse_gallop_session_two_keyframes_replay(tmp_path):
    from shared_data import data_path

    from meshseq import load
    from meshseq.pipeline import edit

    seq = load(data_path("horse_gallop", "obj"))[:24]
    s = EditSession(seq)
    V0 = seq.vertices[0]
    hoof = int(np.argmin(V0[:, 1] + 0.01 * V0[:, 2]))  # a low vertex: a hoof
    head = int(np.argmax(V0[:, 1]))  # the highest: the head
    s.create_handle(hoof, name="hoof", radius=0.03 * seq.diagonal)
    s.create_handle(head, name="head", radius=0.04 * seq.diagonal)
    d = 0.03 * seq.diagonal
    for k in range(1, 4):
        s.drag("head", 6, [0, k * d / 3, 0])
    s.drag("head", 6, [0, d, 0], final=True)
    s.drag("head", 18, [0, 0, d], final=True)
    out = s.propagate()
    ids = s.state.handles["head"].ids
    assert np.allclose(out.vertices[6, ids].mean(0) - seq.vertices[6, ids].mean(0), [0, d, 0], atol=0.05 * d)
    spec = s.save_spec(tmp_path / "horse.toml")
    assert np.allclose(edit(seq, load_spec(spec)).vertices, out.vertices, atol=REPLAY_ATOL)


SOLVER_OPTIONS = [("keyframe_init", "subspace"), ("keyframe_init", "linear"), ("weights", "cotan"), ("keyframe_method", "subspace"),
                  ("iterations", 2), ("refine_iterations", 1), ("outside", "linear"),
                  ("propagation", "displacement"), ("chunk_frames", 3)]


@pytest.mark.parametrize("key, value", SOLVER_OPTIONS, ids=[f"{k}={v}" for k, v in SOLVER_OPTIONS])
def test_every_solver_option_reaches_the_editor_and_replays(bar, tmp_path, key, value, capfd):
    """A spec's [solver] option is used by the studio's own propagate, and `meshseq edit` replays
    the spec the studio saves to the same vertices (a session that dropped the option would
    propagate with the default and differ from the replay)."""
    from meshseq import load, save
    from meshseq.cli.app import main as cli_main
    from meshseq.spacetime import Editor

    lo, hi = ends(bar)
    spec = {"version": 1, "solver": {key: value},
            "handles": {"base": {"vertices": [lo]}, "tip": {"vertices": [hi]}},
            "keyframes": [{"frame": 3, "handles": {"tip": {"translate": [0.3, 0.1, 0.0]}}},
                          {"frame": 5, "handles": {"tip": {"translate": [0.0, 0.2, 0.1],
                                                           "rotate": {"axis": [0, 1, 0], "degrees": 40}}}}]}
    s = EditSession(bar, spec=spec)
    out = s.propagate().vertices
    assert getattr(s.editor(), key) == value
    seq_path, spec_path, res = tmp_path / "bar.npz", tmp_path / "edit.toml", tmp_path / "out.npz"
    save(bar, seq_path)
    s.save_spec(spec_path)
    assert cli_main(["-q", "edit", str(seq_path), str(spec_path), "-o", str(res)]) == 0, capfd.readouterr().err
    assert np.abs(load(res).vertices - out).max() <= REPLAY_ATOL
    if (key, value) not in (("chunk_frames", 3), ("keyframe_init", "linear")):  # not the default's result
        default = editor_from_spec(bar, {k: v for k, v in spec.items() if k != "solver"}).propagate().sequence
        assert np.abs(default.vertices - out).max() > 1e-6


def test_undo_redo_walks_the_saved_spec_back_and_forth(bar):
    """Every edit action is one step; after each undo / redo the spec is the one saved then."""
    lo, hi = ends(bar)
    s = EditSession(bar)
    specs = [s.to_spec()]

    def act(label, fn):
        s.checkpoint(label)
        fn()
        specs.append(s.to_spec())

    act("create", lambda: s.create_handle(lo, mode="rings", rings=1, name="base"))
    act("create", lambda: s.create_handle(hi, mode="rings", rings=0, name="tip"))
    act("move", lambda: s.drag("tip", 3, [0.2, 0.0, 0.0], final=True))
    act("move", lambda: s.drag("tip", 5, [0.0, 0.1, 0.0], rotation=quat_wxyz_to_matrix([0.9, 0, 0.436, 0]),
                               final=True))
    act("influence", lambda: s.state.set_influence(5, (4, 7)))
    act("rename", lambda: s.rename_handle("tip", "top"))
    act("remove", lambda: s.remove_keyframe(3))
    act("delete", lambda: s.delete_handle("base"))
    assert len({repr(sp) for sp in specs}) == len(specs)  # every action changed the spec
    for i in range(len(specs) - 1, 0, -1):
        s.undo()
        assert s.to_spec() == specs[i - 1], f"undo to step {i - 1}"
    with pytest.raises(UsageError, match="nothing to undo"):
        s.undo()
    for i in range(1, len(specs)):
        s.redo()
        assert s.to_spec() == specs[i], f"redo to step {i}"
    with pytest.raises(UsageError, match="nothing to redo"):
        s.redo()
    # a new action after undo drops the redo steps
    s.undo()
    s.checkpoint("colour")
    s.state.set_color("top", (1, 2, 3))
    with pytest.raises(UsageError, match="nothing to redo"):
        s.redo()
    # and the undone state propagates to what `meshseq edit` computes from its spec
    from meshseq.pipeline import edit

    s.undo()
    s.undo()
    assert s.to_spec() == specs[-3]
    assert np.abs(s.propagate().vertices - edit(bar, s.to_spec()).vertices).max() <= REPLAY_ATOL


def test_a_load_that_fails_half_way_changes_nothing(bar, tmp_path):
    from meshseq.datasets import walker

    seq = walker(frames=30, resolution=0.5)
    s = EditSession(seq)
    s.create_handle(int(seq.groups["foot_fl"][0]), name="fl")
    s.drag("fl", 4, [0.1, 0, 0], final=True)
    s.propagate()
    before, edited = s.to_spec(), s.edited
    bad = {"version": 1, "handles": {"foot": {"group": "foot_fl"}},
           "keyframes": [{"frame": 2, "handles": {"foot": {"translate": [0, 0.1, 0]}}}],
           "footprints": {"handles": ["foot"], "edits": [{"handle": "foot", "index": 99, "translate": [0, 0, 0]}]}}
    with pytest.raises(UsageError, match="index expected"):
        s.load_spec(bad)
    assert s.to_spec() == before and s.edited is edited and not s.state.result_stale
    # loading the same edit keeps its propagated result; another edit drops it
    s.load_spec(before)
    assert s.edited is edited and not s.state.result_stale
    other = dict(before, keyframes=[{"frame": 4, "handles": {"fl": {"translate": [0.2, 0, 0]}}}])
    s.load_spec(other)
    assert s.state.result_stale


def test_influence_is_edited_saved_and_replayed(bar, tmp_path):
    from meshseq.pipeline import edit

    lo, hi = ends(bar)
    s = EditSession(bar)
    s.create_handle(lo, mode="rings", rings=1, name="base")
    s.create_handle(hi, mode="rings", rings=0, name="tip")
    s.drag("tip", 4, [0.3, 0, 0], final=True)
    with pytest.raises(UsageError, match="first <= 4 <= last"):
        s.state.set_influence(4, (5, 7))
    s.state.set_influence(4, (2, 6))
    path = s.save_spec(tmp_path / "e.toml")
    assert load_spec(path).keyframes[0].influence == [2, 6]
    out = s.propagate().vertices
    assert np.abs(out - edit(bar, path).vertices).max() <= REPLAY_ATOL
    assert np.array_equal(out[0], bar.vertices[0]) and np.array_equal(out[7], bar.vertices[7])  # outside: original
    assert not np.allclose(out[3], bar.vertices[3])
    s2 = EditSession(bar, spec=path)
    assert s2.state.influence == {4: (2, 6)}


def test_background_build_defers_drags_and_solves_them_when_ready(bar):
    import threading
    import time

    lo, hi = ends(bar)
    s = EditSession(bar, background=True)
    ready = threading.Event()
    s.on_solver_ready = lambda b: ready.set()
    gate = threading.Event()
    real = s._new_editor
    s._new_editor = lambda *a, **k: (gate.wait(30), real(*a, **k))[1]  # hold the build
    s.create_handle(lo, mode="rings", rings=1, name="base")
    s.create_handle(hi, mode="rings", rings=0, name="tip")
    assert not s.solver_ready and "building the solver" in (s.build_status() or "")
    assert s.drag("tip", 3, [0.2, 0, 0], final=True, wait=False) is None  # no freeze: the target is kept
    assert s.unsolved == {3} and s.state.keyframes[3]["tip"].translate[0] == 0.2
    gate.set()
    # the build for one handle may end first (it is obsolete then); wait for the one for both
    t0 = time.monotonic()
    while not s.solver_ready and time.monotonic() - t0 < 120:
        ready.wait(1)
    assert s.solver_ready
    assert s.solve_unsolved() == [3] and 3 in s.previews
    c = s.previews[3][s.state.handles["tip"].ids].mean(0) - bar.vertices[3, s.state.handles["tip"].ids].mean(0)
    assert np.allclose(c, [0.2, 0, 0], atol=1e-3)
