"""The viser app without a browser: lifecycle, and gizmo / GUI callbacks posting coalesced jobs."""

from __future__ import annotations

import socket
import threading
from types import SimpleNamespace

import numpy as np
import pytest

from tabhelpers import fake_tab

from meshseq import datasets
from meshseq.io import load_input
from meshseq.studio.app import Studio
from meshseq.studio.session import EditSession


def gizmo_event(studio, phase, position, wxyz=(1.0, 0.0, 0.0, 0.0)):
    target = SimpleNamespace(position=np.asarray(position, float), wxyz=np.asarray(wxyz, float))
    return SimpleNamespace(client=object(), client_id=1, target=target, phase=phase)


def test_start_stop_frees_the_port(bar):
    st = Studio(bar, port=0).start()
    port = st.port
    assert st.url == f"http://127.0.0.1:{port}/?token={st.token}" and len(st.token) >= 32
    st.stop()
    st.stop()  # twice is harmless
    with socket.socket() as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(("127.0.0.1", port))


def test_gizmo_drag_is_coalesced_and_release_solves(studio, bar):
    s = studio.session
    y = bar.vertices[0, :, 1]
    base = int(np.argmin(y))
    tip = int(np.argmax(y))
    studio.post("create_handle", vertex=base)
    studio.post("create_handle", vertex=tip)
    assert studio.wait_idle(30)
    name = s.state.selected
    studio.post("frame", key="frame", frame=2)
    assert studio.wait_idle(30) and studio.view.gizmo_for == (name, 2)
    c = s.original_centroid(name, 2)
    # hold the worker so a burst of pose events piles up behind it
    gate = threading.Event()
    studio._worker.submit(("show", {}), key=None)
    orig = studio._run_job

    def slow(job):
        gate.wait(10)
        orig(job)

    studio._worker._fn = slow
    studio.view.on_gizmo(gizmo_event(studio, "update", c + [0.5, 0, 0]))  # an echo outside a drag: ignored
    studio.view.on_gizmo(gizmo_event(studio, "start", c))
    for k in range(1, 21):
        studio.view.on_gizmo(gizmo_event(studio, "update", c + [0.01 * k, 0, 0]))
    studio.view.on_gizmo(gizmo_event(studio, "end", c + [0.2, 0, 0]))
    dropped_before = studio._worker.dropped
    gate.set()
    assert studio.wait_idle(60)
    studio._worker._fn = orig
    assert dropped_before >= 15  # 20 updates became at most a few solves
    assert s.state.keyframe_frames() == [2]
    assert np.allclose(s.state.keyframes[2][name].translate, [0.2, 0, 0])
    V = s.previews[2]
    ids = s.state.handles[name].ids
    assert np.allclose(V[ids].mean(0), c + [0.2, 0, 0], atol=2e-3)
    # the mesh in the scene shows the solved keyframe (positions only, float32)
    assert np.allclose(studio.view.m_edited.vertices, V, atol=1e-5)
    assert not studio.errors


def held(studio):
    """Hold the worker until the returned event is set (jobs posted meanwhile wait in its queue)."""
    gate = threading.Event()
    orig = studio._run_job

    def slow(job):
        gate.wait(10)
        orig(job)

    studio._worker._fn = slow
    return gate


def bottom_and_top_at_frame_2(studio, bar):
    """Handles at the bar's two ends, the top selected, at frame 2: (its name, its original centroid there)."""
    studio.post("create_handle", vertex=int(np.argmin(bar.vertices[0, :, 1])))
    studio.post("create_handle", vertex=int(np.argmax(bar.vertices[0, :, 1])))
    studio.post("frame", key="frame", frame=2)
    assert studio.wait_idle(30)
    name = studio.session.state.selected
    return name, studio.session.original_centroid(name, 2)


def test_release_uses_the_last_pose_the_client_sent(studio, bar):
    s = studio.session
    name, c = bottom_and_top_at_frame_2(studio, bar)
    studio.view.on_gizmo(gizmo_event(studio, "start", c))
    studio.view.on_gizmo(gizmo_event(studio, "update", c + [0, 0.1, 0]))
    assert studio.wait_idle(30) and 2 in s.previews
    # the refresh after the drag's solve leaves the gizmo where the client has it
    assert np.allclose(studio.view.gizmo.position, c)
    # the handle's stored pose at "end" is not the client's last pose (a server-side
    # assignment replaced it): the release still edits to the last pose sent
    studio.view.on_gizmo(gizmo_event(studio, "end", c + [0, 0.03, 0]))
    assert studio.wait_idle(30)
    assert np.allclose(s.state.keyframes[2][name].translate, [0, 0.1, 0])
    assert np.allclose(studio.view.gizmo.position, c + [0, 0.1, 0])  # after the drag the server places it
    assert not studio.errors


def test_buttons_act_on_the_frame_and_handle_when_their_job_runs(studio, bar):
    s = studio.session
    y = bar.vertices[0, :, 1]
    studio.post("create_handle", vertex=int(np.argmin(y)), name="base")
    studio.post("create_handle", vertex=int(np.argmax(y)), name="tip")
    assert studio.wait_idle(30) and s.state.selected == "tip" and s.state.frame == 0
    studio.view.g_offset.value = "0.1 0 0"
    gate = held(studio)
    studio.post("show", key="show")
    studio.post("frame", key="frame", frame=4)  # a scrub and a selection still waiting ...
    studio.post("select", name="base")
    studio.view.on_apply_offset(None)  # ... when the button is pressed
    gate.set()
    assert studio.wait_idle(60)
    assert s.state.keyframe_frames() == [4]
    assert np.allclose(s.state.keyframes[4]["base"].translate, [0.1, 0, 0])
    studio.post("remove_keyframe", frame=None)
    studio.post("delete_handle", name=None)
    assert studio.wait_idle(30)
    assert s.state.keyframe_frames() == [] and list(s.state.handles) == ["tip"]
    studio.post("play", on=None)  # Play / pause toggles the state the job finds
    assert studio.wait_idle(30) and s.state.playing
    studio.post("play", on=None)
    assert studio.wait_idle(30) and not s.state.playing
    studio.post("select", name=None)
    studio.post("drag", name=None, frame=None, translate=(0, 0, 0), final=True)
    assert studio.wait_idle(30)
    assert studio.errors and "apply offset: no handle selected" in studio.errors[-1]


def test_colour_of_the_selected_handle(studio):
    studio.post("create_handle", vertex=0)
    assert studio.wait_idle(10)
    name = studio.session.state.selected
    assert tuple(studio.view.g_color.value) == studio.session.state.handles[name].color
    studio.post("color", name=name, color=(10, 20, 30))
    assert studio.wait_idle(10)
    assert studio.session.state.handles[name].color == (10, 20, 30)
    assert np.all(studio.view.h_points.colors == [10, 20, 30])


def test_server_side_assignments_post_nothing(studio, monkeypatch):
    posted = []  # the play loop's own "status" ticks (a background build's progress) aside
    monkeypatch.setattr(studio._worker, "submit", lambda job, key=None: job[0] != "status" and posted.append(job))
    studio.view.g_frame.value = 3  # a server-side assignment fires callbacks with client None
    studio.view.g_view.value = "overlay"
    studio.view.g_options["weights"].value = "cotan"
    assert posted == []


def test_errors_reach_the_status_line(studio):
    studio.post("create_handle", vertex=10**6)
    assert studio.wait_idle(10)
    assert studio.errors and "vertex id" in studio.errors[-1]
    assert "vertex id" in studio.view.g_status.content


def test_load_input_builtin_and_errors(tmp_path):
    from meshseq.errors import MeshseqError

    seq = load_input("twist_bar", builtins=datasets)  # what `meshseq studio twist_bar` reads
    assert seq.n_frames > 1
    with pytest.raises(MeshseqError):
        load_input(str(tmp_path / "missing.npz"), builtins=datasets)


def test_stop_finishes_posted_jobs_first(bar, tmp_path, monkeypatch):
    # a Save clicked just before Ctrl-C: it waits behind a running job when the studio stops
    st = Studio(bar, port=0, workdir=tmp_path).start()
    running, release = threading.Event(), threading.Event()
    run_job = st._run_job

    def slow_then_normal(job):
        if job[0] == "__block__":
            running.set()
            release.wait(5)
            return None
        return run_job(job)

    monkeypatch.setattr(st._worker, "_fn", slow_then_normal)
    st.post("__block__")
    assert running.wait(5), "the worker did not take the blocking job"
    spec = tmp_path / "edit.toml"
    st.post("save_spec", path="edit.toml")
    threading.Timer(0.3, release.set).start()  # the save is still queued when stop() begins
    st.stop()
    assert spec.exists() and "version" in spec.read_text()


def test_cli_rejects_bad_port(capsys):
    from meshseq.cli.app import main

    assert main(["studio", "twist_bar", "--port", "70000"]) == 2
    assert "--port" in capsys.readouterr().err


def test_studio_accepts_a_session_with_a_spec(bar, tmp_path):
    s = EditSession(bar)
    s.create_handle(0, mode="rings", rings=0, name="a")
    s.state.set_target(1, "a", [0.1, 0, 0])
    path = s.save_spec(tmp_path / "s.json")
    st = Studio(bar, spec=path, port=0)
    assert st.session.state.keyframe_frames() == [1]


@pytest.mark.slow
def test_cli_serves_prints_url_and_stops_on_ctrl_c():
    import re
    import signal
    import subprocess
    import sys
    import time
    import urllib.error
    import urllib.request

    from clihelpers import interactive_signals

    proc = subprocess.Popen([sys.executable, "-m", "meshseq", "studio", "twist_bar", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=interactive_signals())
    try:
        url = None
        t0 = time.monotonic()
        while url is None and time.monotonic() - t0 < 60:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                break
            m = re.search(r"(http://127\.0\.0\.1:\d+/)\?token=([A-Za-z0-9_-]{32,})", line)
            url = m.group(0) if m else None
        assert url, f"no URL printed; stderr: {proc.stderr.read() if proc.poll() is not None else ''}"
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read(2000).lower()
        with pytest.raises(urllib.error.HTTPError) as e:  # the page without the token: refused
            urllib.request.urlopen(m.group(1), timeout=10)
        assert e.value.code == 403
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_footprint_gizmo_release_moves_the_footprint():
    from meshseq.datasets import walker

    seq = walker(frames=30, resolution=0.5)
    st = Studio(seq, port=0).start()
    fake_tab(st)
    try:
        s = st.session
        st.post("create_handle", vertex=int(seq.groups["foot_fl"][0]), name="fl")
        st.post("detect")
        assert st.wait_idle(30) and not st.errors
        fps = s.footprints["fl"]
        assert fps and st.view.g_footprint.options[0].startswith("fl#0")
        st.view.g_footprint.value = st.view.g_footprint.options[0]
        st.post("show")
        assert st.wait_idle(10) and st.view.fp_gizmo.visible
        p = fps[0].position
        st.view.on_footprint_gizmo(gizmo_event(st, "end", p + [0.5, 0, 0]))  # no drag started: ignored
        st.view.on_footprint_gizmo(gizmo_event(st, "start", p))
        st.view.on_footprint_gizmo(gizmo_event(st, "update", p + [0.3, 0, 0]))  # only the release counts
        assert st.wait_idle(10) and ("fl", 0) not in s.footprint_edits
        st.view.on_footprint_gizmo(gizmo_event(st, "update", p + [0.2, 0, 0.1]))
        st.post("show")  # a refresh during the drag (playback) leaves the gizmo to the client
        assert st.wait_idle(10) and np.allclose(st.view.fp_gizmo.position, p)
        # the stored pose at "end" is the one a server-side assignment left: the last client pose counts
        st.view.on_footprint_gizmo(gizmo_event(st, "end", p))
        assert st.wait_idle(10)
        assert np.allclose(s.footprint_edits[("fl", 0)], [0.2, 0, 0.1])
        assert np.allclose(st.view.fp_gizmo.position, p + [0.2, 0, 0.1])
    finally:
        st.stop()


@pytest.mark.parametrize("ext", [".glb", "_%03d.obj", ".pc2"])
def test_export_formats(bar, tmp_path, ext):
    from meshseq import load

    s = EditSession(bar)
    s.create_handle(0, mode="rings", rings=1)
    s.drag("handle_1", 2, [0.1, 0, 0], final=True)
    out = s.propagate()
    path = s.export(tmp_path / f"out{ext}")
    if ext == ".pc2":
        back = load(path, faces=bar.faces)
    else:
        back = load(path)
    assert back.n_frames == out.n_frames
    assert np.allclose(back.vertices, out.vertices, atol=1e-5)


def test_stop_within_the_bound_saves_and_reports_and_leaves_no_temporary(bar, tmp_path, monkeypatch):
    # an export that hangs while writing (its temporary exists), with a Save spec queued behind it
    st = Studio(bar, port=0, workdir=tmp_path).start()
    running = threading.Event()
    run_edit = st._run_edit

    def hanging(job):
        if job[0] == "export":
            (tmp_path / ".out.abc123.tmp.npz").write_bytes(b"partial")  # what atomic_path leaves mid-write
            running.set()
            threading.Event().wait(30)  # never returns in time
            return None
        return run_edit(job)

    monkeypatch.setattr(st, "_run_edit", hanging)
    st.post("create_handle", vertex=0, name="a")
    st.post("export", path="out.npz")
    assert running.wait(10)
    st.post("save_spec", path="edit.toml")
    st.post("delete_handle", name="a")
    t0 = __import__("time").monotonic()
    report = st.stop(drain_timeout=3.0)
    took = __import__("time").monotonic() - t0
    assert took < 3.0 + 3.0, took  # the bound, plus the server's own shutdown
    assert "version" in (tmp_path / "edit.toml").read_text()  # the Save was written all the same
    assert any("not finished: export (out.npz)" in r for r in report), report
    assert any("not done: delete handle" in r for r in report), report
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
