"""The catalogue of bad inputs: every one gives exit 2, one ``error:`` line saying where, nothing created.

Options of every command, outputs that do not say their format, pipes, and edit specs that are
wrong in type, range, meaning or syntax (each error must name the spec file and the key path).
Faults of the environment (signals, full disks, read-only folders) are in test_cli_faults.py,
corrupt files in test_cli_errors.py, random documents and bytes in test_cli_fuzz.py.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import meshseq
from clihelpers import ROOT, cube_sequence, snapshot, write_obj

GOOD_SPEC = """version = 1
[handles]
bottom = { group = "bottom" }
top = { group = "top" }
[[keyframes]]
frame = 2
[keyframes.handles]
top = { translate = [0.0, 0.2, 0.0] }
"""


@pytest.fixture
def work(tmp_path):
    """``in/bar.npz`` (twist bar, 5 frames, groups bottom/middle/top, diagonal ~3.4), ``in/cube.npz``, ``in/cube.obj``."""
    d = tmp_path / "in"
    d.mkdir()
    meshseq.save(meshseq.datasets.load("twist_bar", frames=5), d / "bar.npz")
    meshseq.save(cube_sequence(), d / "cube.npz")
    seq = cube_sequence()
    write_obj(d / "cube.obj", seq.vertices[0], seq.faces)
    (d / "notes.txt").write_text("a file")
    (d / "exists.npz").write_bytes(b"")
    (tmp_path / "out").mkdir()
    return tmp_path


def _fails_cleanly(cli, work, args, needle):
    """Run ``meshseq args``: one error line holding ``needle``, and not a byte changed below ``work``."""
    before = snapshot(work)
    res = cli(*args)
    _one_error(res, needle)
    assert snapshot(work) == before
    return res


def _one_error(res, needle):
    assert res.code == 2, (res.code, res.out, res.err)
    assert len(res.err_lines) == 1 and res.err_lines[0].startswith("error: "), res.err
    assert "Traceback" not in res.err
    assert needle in res.err_lines[0], res.err_lines[0]


# (args with IN/OUT placeholders, what the one line must say)
OPTIONS = [
    (["convert", "IN/bar.npz", "OUT/o.npz", "--frames", "0:10:0"], "--frames: expected a non-zero step"),
    (["convert", "IN/bar.npz", "OUT/o.npz", "--frames", "1000"], "--frames: frame 1000 out of range for 5 frames"),
    (["convert", "IN/bar.npz", "OUT/o.npz", "--frames", "4:2"], "--frames: 4:2 selects no frame of 5"),
    (["convert", "IN/bar.npz", "OUT/o.npz", "--frames", "a:b"], "--frames: expected k, a:b or a:b:step"),
    (["convert", "IN/bar.npz", "OUT/o.npz", "--frames", "1:2:3:4"], "--frames: expected k, a:b or a:b:step"),
    (["convert", "IN/bar.npz", "OUT/o.npz", "--fps", "0"], "--fps: expected a positive number"),
    (["convert", "IN/bar.npz", "OUT/o.npz", "--fps", "nan"], "--fps: expected a positive number"),
    (["convert", "IN/bar.npz", "OUT/o.npz", "--fps", "inf"], "--fps: expected a positive number"),
    (["convert", "IN/bar.npz", "OUT/o.npz", "--fps", "x"], "--fps"),
    (["convert", "IN/bar.npz", "OUT/o.npz", "--fps", "1e308"], "--fps: expected a positive number up to 10000"),
    (["example", "twist_bar", "-o", "OUT/o.npz", "--frames", "100000000"], "--frames: expected a positive number of frames up to"),
    (["convert", "IN/bar.npz"], "convert: expected one output, -o OUT"),
    (["convert", "IN/bar.npz", "OUT/a.npz", "-o", "OUT/b.npz"], "got both"),
    (["convert", "IN/bar.npz", "-o", "OUT/noext"], "no extension to choose a format by"),
    (["convert", "IN/bar.npz", "-o", "-"], "-: writing to stdout needs --format npz|pc2|mdd"),
    (["convert", "IN/bar.npz", "-o", "-", "--format", "obj"], "-: writing to stdout needs --format"),
    (["convert", "IN/bar.npz", "-o", "OUT/o.npz", "--format", "xyz"], "--format: expected one of"),
    (["convert", "IN/bar.npz", "-o", "OUT/o.pc2", "--format", "npz"], "--format npz: expected an output that is npz"),
    (["convert", "IN/bar.npz", "-o", "OUT/o.npz", "--format", "folder"], "--format folder: expected a folder name"),
    (["convert", "IN/bar.npz", "-o", "OUT/g/*.obj"], "a glob names files to read, not an output"),
    (["convert", "IN/bar.npz", "-o", "OUT/o.xyz"], "unknown extension '.xyz'"),
    (["convert", "IN/bar.npz", "-o", "IN/notes.txt/o.npz"], "notes.txt is a file, not a folder"),
    (["convert", "IN/bar.npz", "-o", "IN/exists.npz"], "output exists (use --force to replace it)"),
    (["convert", "IN/bar.npz", "-o", "IN/bar.npz", "--force"], "refusing to write over the input file"),
    (["convert", "IN/missing.npz", "-o", "OUT/o.npz"], "missing.npz: no such file"),
    (["convert", "IN/bar.npz", "-o", "OUT/o.npz", "--faces", "IN/cube.obj"], "--faces: only for .pc2/.mdd"),
    (["convert", "IN/bar.npz", "-o", "OUT/one.obj"], "a single .obj holds one frame"),
    (["convert", "IN/bar.npz", "-o", "OUT/o.npz", "--bogus"], "No such option: --bogus"),
    (["info", "IN/missing.npz"], "missing.npz: no such file"),
    (["info", "IN/bar.npz", "--faces", "IN/cube.obj"], "--faces: only for .pc2/.mdd"),
    (["info", "IN/bar.npz", "-o", "IN/exists.npz"], "output exists"),
    (["example", "nosuch", "-o", "OUT/o.npz"], "example: unknown sequence 'nosuch'"),
    (["example", "walker"], "example: expected an output file, -o OUT"),
    (["example"], "example: expected a NAME"),
    (["example", "twist_bar", "-o", "OUT/o.npz", "--frames", "0"], "--frames: expected a positive number of frames"),
    (["example", "twist_bar", "-o", "OUT/o.npz", "-p", "legs"], "--param: expected key=value"),
    (["example", "twist_bar", "-o", "OUT/o.npz", "-p", "1x=2"], "--param: expected a parameter name"),
    (["example", "twist_bar", "-o", "OUT/o.npz", "-p", "a=[1,"], "--param a: expected a JSON list/object"),
    (["example", "twist_bar", "-o", "OUT/noext"], "no extension to choose a format by"),
    (["render", "IN/bar.npz", "-o", "OUT/o.txt"], "expected an output ending in .png, .gif or .mp4"),
    (["render", "IN/bar.npz", "-o", "OUT/o.gif", "--frame", "1"], "--frame: only for a .png output"),
    (["render", "IN/bar.npz", "-o", "OUT/o.png", "--size", "0x0"], "--size"),
    (["render", "IN/bar.npz", "-o", "OUT/o.png", "--at", "a,b"], "--at: expected frame numbers"),
    (["edit", "IN/bar.npz", "SPEC", "-o", "OUT/o.npz", "--report", "OUT/o.npz"],
     "--report: expected a file other than the output"),
    (["edit", "IN/bar.npz", "SPEC", "-o", "OUT/o.npz", "--report", "IN/exists.npz"], "output exists"),
    (["edit", "IN/bar.npz", "SPEC", "-o", "OUT/noext"], "no extension to choose a format by"),
    (["edit", "IN/bar.npz", "IN/missing.toml", "-o", "OUT/o.npz"], "missing.toml: file not found"),
    (["edit", "IN/bar.npz", "IN/notes.txt", "-o", "OUT/o.npz"], "expected a .toml or .json file"),
    (["deform", "IN/bar.npz", "SPEC", "-o", "OUT/o.obj"], "MESH: expected a .obj, .off or .ply mesh"),
    (["deform", "IN/cube.obj", "SPEC", "-o", "OUT/o.obj"], "keyframes[0].frame: expected frame 0 (a single mesh), got 2"),
    (["deform", "IN/cube.obj", "IN/overlap.toml", "-o", "OUT/o.obj"], "handles 'a' and 'b' share 1 vertex/vertices"),
    (["footprints", "IN/bar.npz", "--threshold", "0"], "--threshold: expected a positive number"),
    (["footprints", "IN/bar.npz", "--min-frames", "0"], "--min-frames: expected at least 1"),
    (["footprints", "IN/bar.npz", "--merge-gap", "-1"], "--merge-gap: expected 0 or more"),
    (["footprints", "IN/bar.npz", "--handles", "nose"], "--handles: unknown handle 'nose'"),
    (["footprints", "IN/bar.npz"], "--handles: expected handle names"),
    (["groups", "IN/bar.npz", "--frame", "9"], "--frame: expected a frame in 0..4, got 9"),
    (["pick", "IN/bar.npz", "--near", "1,2"], "--near: expected three finite numbers"),
    (["pick", "IN/bar.npz"], "Missing option '--near'"),
]


def _fill(args, work, spec):
    out = []
    for a in args:
        a = a.replace("IN/", f"{work / 'in'}/").replace("OUT/", f"{work / 'out'}/")
        out.append(str(spec) if a == "SPEC" else a)
    return out


@pytest.mark.parametrize("args, needle", OPTIONS, ids=[" ".join(a[:1] + a[2:])[:60] for a, _ in OPTIONS])
def test_bad_option(cli, work, args, needle):
    spec = work / "in" / "edit.toml"
    spec.write_text(GOOD_SPEC)
    (work / "in" / "overlap.toml").write_text("version = 1\n[handles]\na = { vertices = [0, 1] }\nb = { vertices = [1] }\n"
                                              "[[keyframes]]\n[keyframes.handles]\na = {}\n")
    _fails_cleanly(cli, work, _fill(args, work, spec), needle)


# (spec text, the key path and message the one line must hold); the bar has 5 frames, diagonal ~3.4
_KF = "version = 1\n[handles]\nbottom = {{ group = \"bottom\" }}\ntop = {{ group = \"top\" }}\n" \
      "[[keyframes]]\nframe = 2\n[keyframes.handles]\ntop = {{ {} }}\n"
SPECS = [
    ("version = 1\n[solver]\niterations = true\n", "solver.iterations: expected an integer, got True"),
    ("version = 1\n[solver]\niterations = \"3\"\n", "solver.iterations: expected an integer, got '3'"),
    ("version = 1\n[solver]\niterations = 2.5\n", "solver.iterations: expected an integer, got 2.5"),
    ("version = 1\n[solver]\niterations = 5000\n", "solver.iterations: "),
    ("version = 1\n[solver]\nchunk_frames = 0\n", "solver.chunk_frames: "),
    ("version = 1\n[solver]\nweights = \"harmonic\"\n", "solver.weights: expected 'uniform' or 'cotan', got 'harmonic'"),
    ("version = 1\n[solver]\ncolour = 1\n", "solver.colour: unknown key"),
    ("version = 2\n", "version: unsupported version (expected 1), got 2"),
    ("version = 1\n[[keyframes]]\nframe = \"10\"\n", "keyframes[0].frame: expected an integer, got '10'"),
    ("version = 1\n[[keyframes]]\nframe = true\n", "keyframes[0].frame: expected an integer, got True"),
    ("version = 1\n[[keyframes]]\nframe = -1\n", "keyframes[0].frame: "),
    ("version = 1\n[[keyframes]]\nframe = 1\n[[keyframes]]\nframe = 1\n", "keyframes[1].frame: frame 1 is already keyframes[0]"),
    ("version = 1\n[[keyframes]]\nframe = 3\ninfluence = [0, 2]\n", "keyframes[0].influence: expected an interval containing frame 3"),
    (_KF.format("translate = [1e300, 0, 0]"), "keyframes[0].handles.top.translate: expected 3 numbers within ±1e+09"),
    (_KF.format("translate = [nan, 0, 0]"), "keyframes[0].handles.top.translate: expected 3 finite numbers"),
    (_KF.format("translate = [inf, 0, 0]"), "keyframes[0].handles.top.translate: expected 3 finite numbers"),
    (_KF.format("translate = [1, 0]"), "keyframes[0].handles.top.translate: expected 3 numbers, got 2"),
    (_KF.format("translate = [true, 0, 0]"), "keyframes[0].handles.top.translate: expected 3 finite numbers, got True"),
    (_KF.format("translate = [\"1\", 0, 0]"), "keyframes[0].handles.top.translate: expected 3 finite numbers, got '1'"),
    (_KF.format("translate = [1, 0, 0], position = [0, 0, 0]"), "expected at most one of translate, position"),
    (_KF.format("rotate = { axis = [0, 1, 0], degrees = 1e300 }"), "rotate.degrees: expected a number within ±3600"),
    (_KF.format("rotate = { axis = [0, 1, 0], degrees = true }"), "rotate.degrees: expected a finite number, got True"),
    (_KF.format("rotate = { axis = [0, 0, 0], degrees = 30 }"), "axis: expected a non-zero vector"),
    (_KF.format("rotate = { axis = [0, 1, 0] }"), "expected both axis and degrees"),
    (_KF.format("rotate = { matrix = [[1, 0, 0], [0, 1, 0], [0, 0, -1]] }"),
     "keyframes[0].handles.top.rotate.matrix: expected a rotation matrix (det +1), got a reflection (det -1)"),
    (_KF.format("rotate = { matrix = [[2, 0, 0], [0, 1, 0], [0, 0, 1]] }"), "rotate.matrix: expected a rotation matrix (orthonormal rows)"),
    (_KF.format("rotate = { quat_wxyz = [0, 0, 0, 0] }"), "quat_wxyz: expected a non-zero quaternion"),
    (_KF.format("translate = [1000, 0, 0]"),
     "keyframes[0].handles.top.translate: expected a length within 100 bounding-box diagonals"),
    (_KF.format("position = [0, -900, 0]"), "keyframes[0].handles.top.position: expected a point within 100 bounding-box diagonals"),
    ("version = 1\n[handles]\na = { sphere = { center = [0, 0, 0], radius = 0 } }\n", "handles.a.sphere.radius: "),
    ("version = 1\n[handles]\na = { sphere = { center = [0, 0, 0], radius = -1 } }\n", "handles.a.sphere.radius: "),
    ("version = 1\n[handles]\na = { sphere = { center = [0, 0, 0], radius = 1e6 } }\n",
     "handles.a.sphere.radius: expected a length within 100 bounding-box diagonals"),
    ("version = 1\n[handles]\na = { sphere = { frame = 7, center = [0, 0, 0], radius = 0.2 } }\n",
     "handles.a.sphere.frame: expected a frame in 0..4, got 7"),
    ("version = 1\n[handles]\na = { sphere = { center = [9, 9, 9], radius = 0.2 } }\n", "handles.a.sphere: no vertex within radius 0.2"),
    ("version = 1\n[handles]\na = { group = \"nose\" }\n[[keyframes]]\nframe = 1\n[keyframes.handles]\na = {}\n",
     "handles.a.group: unknown group 'nose' (expected one of: bottom, middle, top)"),
    ("version = 1\n[handles]\na = { group = 3 }\n", "handles.a.group: expected a string, got 3"),
    ("version = 1\n[handles]\na = { vertices = [0, 1.5] }\n", "handles.a.vertices: expected non-negative integer vertex indices"),
    ("version = 1\n[handles]\na = { vertices = [true] }\n", "handles.a.vertices: expected non-negative integer vertex indices"),
    ("version = 1\n[handles]\na = { vertices = [99999] }\n[[keyframes]]\nframe = 1\n[keyframes.handles]\na = {}\n",
     "handles.a.vertices: vertex index 99999 out of range for 834 vertices"),
    ("version = 1\n[handles]\na = { group = \"top\" }\nb = { group = \"top\" }\n[[keyframes]]\nframe = 1\n"
     "[keyframes.handles]\na = {}\n", "handles 'a' and 'b' share 81 vertex/vertices"),
    ("version = 1\n[handles]\na = { group = \"top\", vertices = [1] }\n", "handles.a: expected exactly one of vertices, sphere, group"),
    (_KF.format("translate = [0, 0.1, 0]").replace("frame = 2", "frame = 9"), "keyframes[0].frame: expected a frame in 0..4, got 9"),
    (_KF.format("translate = [0, 0.1, 0]").replace("\ntop = { translate", "\near = { translate"),
     "keyframes[0].handles.ear: unknown handle (expected one of: bottom, top)"),
    ("version = 1\n[handles\n", "invalid TOML"),
    ("version = 1\n[footprints]\nhandles = [\"a\"]\nalign_normal = \"yes\"\n", "footprints.align_normal: expected true or false, got 'yes'"),
    ("version = 1\n[footprints]\nhandles = [\"a\"]\n[footprints.detect]\nmin_frames = 2.0\n", "footprints.detect.min_frames: expected an integer"),
    ("version = 1\n[filter]\nsigma = true\n", "filter.sigma: expected a finite number, got True"),
    ("version = 1\n[filter]\nsigma = inf\n", "filter.sigma: expected a finite number, got inf"),
    ("version = 1\n[filter]\nstrength = 1e12\n", "filter.strength: "),
    ("version = 1\n[path]\npoints = [[0, 0], [nan, 1]]\n", "path.points[1][0]: expected a finite number"),
    ("version = 1\n[path]\npoints = [[0, 0], [1, 1]]\nfile = \"p.csv\"\n", "path: give exactly one of points or file"),
    ("version = 1\n[morph]\ntarget = \"t.npz\"\nsource_interval = [0, 2]\ntarget_interval = [0, 2]\nframes = 1\n", "morph.frames: "),
    ("version = 1\n[morph]\ntarget = \"t.npz\"\nsource_interval = [true, 2]\ntarget_interval = [0, 2]\n",
     "morph.source_interval[0]: expected an integer, got True"),
    ("version = 1\n[mixing]\nsource = \"s.npz\"\nrotations = 1\n[[mixing.pairs]]\nsource = \"a\"\ntarget = \"b\"\n",
     "mixing.rotations: expected true or false, got 1"),
]


@pytest.mark.parametrize("text, needle", SPECS, ids=[f"spec{i}" for i in range(len(SPECS))])
def test_bad_spec_names_the_file_and_key(cli, work, text, needle):
    spec = work / "in" / "edit.toml"
    spec.write_text(text)
    res = _fails_cleanly(cli, work, ["edit", work / "in" / "bar.npz", spec, "-o", work / "out" / "o.npz",
                                     "--report", work / "out" / "r.json"], needle)
    assert res.err_lines[0].startswith(f"error: {spec}: "), res.err_lines[0]


def test_bad_json_spec_names_the_line(cli, work):
    spec = work / "in" / "edit.json"
    spec.write_text('{"version": 1,\n "handles": }')
    res = cli("edit", work / "in" / "bar.npz", spec, "-o", work / "out" / "o.npz")
    _one_error(res, f"{spec}: invalid JSON at line 2")


# -- pipes --------------------------------------------------------------------

def _stdin(monkeypatch, data: bytes):
    class Stdin(io.TextIOWrapper):
        def isatty(self):
            return False

    monkeypatch.setattr(sys, "stdin", Stdin(io.BytesIO(data)))


@pytest.mark.parametrize("data, needle", [(b"", "-: expected a sequence on stdin (NPZ, PC2 or MDD), got nothing"),
                                          (b"PK\x03\x04garbage", "-: npz on stdin:"),
                                          (b"POINTCACHE2\x00" + bytes(20), "-: a PC2 point cache on stdin needs --faces"),
                                          (bytes(range(64)), "-: a MDD point cache on stdin needs --faces")])
def test_bad_stdin(cli, work, monkeypatch, data, needle):
    _stdin(monkeypatch, data)
    _fails_cleanly(cli, work, ["convert", "-", "-o", work / "out" / "o.npz"], needle)


@pytest.mark.slow
def test_pipes_round_trip(work):
    """``example … -o - --format npz | convert - -o - --format pc2 | convert - --faces …``: real pipes."""
    env = dict(os.environ)
    run = [sys.executable, "-m", "meshseq"]
    npz = subprocess.run(run + ["example", "twist_bar", "--frames", "4", "-o", "-", "--format", "npz"],
                         capture_output=True, env=env, check=True)
    assert npz.stdout[:4] == b"PK\x03\x04" and npz.stderr.decode().startswith("wrote - (npz): 4 frames")
    faces = work / "out" / "rest.obj"
    subprocess.run(run + ["convert", "-", "-o", faces, "--frames", "0"], input=npz.stdout, env=env, check=True,
                   capture_output=True)
    pc2 = subprocess.run(run + ["convert", "-", "-o", "-", "--format", "pc2"], input=npz.stdout, env=env,
                         capture_output=True, check=True)
    assert pc2.stdout[:12] == b"POINTCACHE2\x00"
    out = work / "out" / "back.npz"
    r = subprocess.run(run + ["convert", "-", "--faces", faces, "-o", out], input=pc2.stdout, env=env,
                       capture_output=True, text=False)
    assert r.returncode == 0, r.stderr
    a, b = meshseq.datasets.load("twist_bar", frames=4), meshseq.load(out)
    np.testing.assert_array_equal(a.faces, b.faces)
    np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-6)   # PC2 holds float32
    assert sorted(p.name for p in (work / "out").iterdir()) == ["back.npz", "rest.obj"]


# -- the API ------------------------------------------------------------------

@pytest.mark.parametrize("ext", ["npz", "pc2", "obj", "ply", "off"])
def test_save_refuses_non_finite_vertices(tmp_path, ext):
    seq = cube_sequence() if ext in ("npz", "pc2") else cube_sequence()[0]
    seq.vertices[seq.n_frames - 1, 7, 1] = np.nan                  # in place, after validation
    target = tmp_path / f"o.{ext}"
    with pytest.raises(meshseq.UsageError, match=r"refusing to write NaN or inf \(frame \d, vertex 7"):
        meshseq.save(seq, target)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(meshseq.MeshseqError, match="expected finite values"):
        meshseq.MeshSequence(seq.vertices, seq.faces)


# -- mesh checks (counted independently of the code under test) ---------------

def _tetra():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    F = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    return V, F


@pytest.mark.parametrize("case, want", [
    ("closed", dict(closed=True, boundary_loops=0, non_manifold_edges=0, duplicate_faces=0, isolated_vertices=0)),
    ("open", dict(closed=False, boundary_loops=1, boundary_edges=3, non_manifold_edges=0)),
    ("duplicate", dict(closed=True, duplicate_faces=1, boundary_loops=0, non_manifold_edges=0)),
    ("doubled_triangle", dict(closed=False, duplicate_faces=1, boundary_loops=1, boundary_edges=3)),
    ("fin", dict(closed=False, non_manifold_edges=1, boundary_loops=1)),
    ("isolated", dict(closed=True, isolated_vertices=1)),
])
def test_info_reports_mesh_defects(cli, tmp_path, case, want):
    V, F = _tetra()
    if case == "open":
        F = F[:3]
    elif case == "duplicate":
        F = np.vstack([F, F[1][::-1]])
    elif case == "doubled_triangle":
        V, F = V[:3], np.array([[0, 1, 2], [0, 2, 1]])
    elif case == "fin":   # a fifth vertex makes a third face on edge (0, 1)
        V = np.vstack([V, [0.5, -1, 0]])
        F = np.vstack([F, [0, 1, 4]])
    elif case == "isolated":
        V = np.vstack([V, [5.0, 5, 5]])
    p = write_obj(tmp_path / f"{case}.obj", V, F)
    res = cli("info", p, "--json")
    assert res.code == 0, res.err
    info = json.loads(res.out)
    assert {k: info[k] for k in want} == want
    table = cli("info", p)
    assert ("(closed)" in table.out) == want["closed"]
    for w in table.err_lines:
        assert w.startswith("warning: ")
    if case in ("duplicate", "fin", "isolated"):
        kind = {"duplicate": "duplicate face", "fin": "non-manifold edge", "isolated": "isolated vert"}[case]
        assert any(kind in w for w in table.err_lines), table.err


@pytest.mark.parametrize("weights", ["uniform", "cotan"])
def test_an_isolated_vertex_is_held_by_both_weight_kinds(cli, tmp_path, weights):
    bar = meshseq.datasets.load("twist_bar", frames=1)
    V = np.vstack([bar.vertices[0], [[3.0, 1.0, 0.0]]])
    p = write_obj(tmp_path / "iso.obj", V, bar.faces)
    spec = tmp_path / "d.toml"
    top = bar.groups["top"].tolist()
    spec.write_text(f"version = 1\n[solver]\nweights = \"{weights}\"\n[handles]\nbottom = {{ vertices = "
                    f"{bar.groups['bottom'].tolist()} }}\ntop = {{ vertices = {top} }}\n[[keyframes]]\nframe = 0\n"
                    "[keyframes.handles]\ntop = { translate = [0.0, 0.2, 0.0] }\n")
    res = cli("deform", p, spec, "-o", tmp_path / "o.obj", "--report", tmp_path / "r.json")
    assert res.code == 0, res.err
    out = meshseq.load(tmp_path / "o.obj")
    np.testing.assert_array_equal(out.vertices[0][-1], V[-1])            # held where it was
    np.testing.assert_allclose(out.vertices[0][top].mean(0), V[top].mean(0) + [0, 0.2, 0], atol=1e-6)
    json.loads((tmp_path / "r.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in the report"))


@pytest.mark.slow
def test_native_output_stays_off_the_terminal(tmp_path):
    """What native code writes on fds 1 and 2 during a command (CHOLMOD's printf) is not shown; ours is."""
    code = (
        "import os, sys\n"
        "import meshseq.cli.common as c\n"
        "orig = c.load_input\n"
        "def noisy(*a, **k):\n"
        "    os.write(1, b'CHOLMOD warning: not positive definite\\n')\n"
        "    os.write(2, b'ERROR: EXCEPTION from C++\\n')\n"
        "    return orig(*a, **k)\n"
        "import meshseq.cli.cmd_io as io_cmds\n"
        "io_cmds.load_input = noisy\n"
        "from meshseq.cli.app import main\n"
        f"sys.exit(main(['info', {str(ROOT / 'tests')!r} + '/../examples/nosuch.npz']))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 2 and "CHOLMOD" not in p.stdout + p.stderr and "EXCEPTION" not in p.stderr
    assert p.stderr.strip().startswith("error: ") and len(p.stderr.strip().splitlines()) == 1
    meshseq.save(cube_sequence(), tmp_path / "c.npz")
    p = subprocess.run([sys.executable, "-c", code.replace(f"{str(ROOT / 'tests')!r} + '/../examples/nosuch.npz'",
                                                           repr(str(tmp_path / "c.npz")) + ", '--json'")],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["vertices"] == 8 and "CHOLMOD" not in p.stdout and "EXCEPTION" not in p.stderr


def test_success_is_one_summary_line_and_quiet_silences_it(cli, work):
    import re

    spec = work / "in" / "edit.toml"
    spec.write_text(GOOD_SPEC)
    out = work / "out" / "e.npz"
    res = cli("edit", work / "in" / "bar.npz", spec, "-o", out, "--report", work / "out" / "r.json")
    assert res.code == 0 and res.out == ""
    assert re.fullmatch(   # the last line (edit prints its quality table before it)
        rf"wrote {re.escape(str(out))}: 5 frames, 834 vertices, 1664 faces \(report .*r\.json\) in [0-9.]+ s",
        res.err_lines[-1]), res.err
    assert not any(line.startswith("error") for line in res.err_lines)
    res = cli("-q", "convert", out, "-o", work / "out" / "e.pc2")
    assert res.code == 0 and res.err == "" and (work / "out" / "e.obj").exists()
    # the global flag may also follow the command, as users type it
    res = cli("edit", work / "in" / "bar.npz", spec, "-o", work / "out" / "e2.npz", "--quiet")
    assert res.code == 0 and res.err == "" and (work / "out" / "e2.npz").exists()
    res = cli("convert", out, "-o", work / "out" / "e3.npz", "-q")
    assert res.code == 0 and res.err == "" and (work / "out" / "e3.npz").exists()
    res = cli("convert", out, "-o", work / "out" / "e4.npz")  # not quiet again: the flag does not stick
    assert res.code == 0 and res.err_lines[-1].startswith("wrote ")


def _bomb(kind: str, d):
    """Files whose headers promise far more data than they hold (a reader must not allocate it first)."""
    import struct
    import zipfile

    if kind in ("pc2", "mdd"):
        head = (struct.pack("<12siiffi", b"POINTCACHE2\0", 1, 2**30, 0.0, 1.0, 2**30) if kind == "pc2"
                else struct.pack(">ii", 2**30, 2**30))
        (d / f"b.{kind}").write_bytes(head + bytes(100))
        return d / f"b.{kind}", ["--faces", d / "cube.obj"]
    if kind.startswith("npz"):
        buf = io.BytesIO()
        shape = (10**9, 1000, 3) if kind == "npz" else (2 * 10**8, 3)
        np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
        with zipfile.ZipFile(d / "b.npz", "w", compression=zipfile.ZIP_DEFLATED) as z:
            z.writestr("vertices.npy", buf.getvalue() + bytes(64 if kind == "npz" else 10**6))
            f = io.BytesIO()
            np.save(f, np.array([[0, 1, 2]]))
            z.writestr("faces.npy", f.getvalue())
        return d / "b.npz", []
    text = {"ply": "ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\n"
                   "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n",
            "off": "OFF\n4000000000 1 0\n0 0 0\n",
            "obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999999999999999\n"}[kind]
    (d / f"b.{kind}").write_text(text)
    return d / f"b.{kind}", []


@pytest.mark.parametrize("kind, says", [("pc2", "header says 1073741824 samples"), ("mdd", "header says 1073741824 frames"),
                                        ("npz", "header says shape (1000000000, 1000, 3)"),
                                        ("npz_deflated", "header says shape (200000000, 3)"),
                                        ("ply", "header says 4000000000 rows"), ("off", "header says 4000000000 vertices"),
                                        ("obj", "out of range for 3 vertices")])
def test_header_bombs_are_refused_before_allocating(cli, work, kind, says):
    path, extra = _bomb(kind, work / "in")
    _one_error(cli("info", path, *extra), says)


def test_out_of_memory_is_one_line(cli, work, monkeypatch):
    def too_big(*a, **k):
        raise MemoryError("Unable to allocate 621. GiB for an array with shape (100000000, 834)")

    monkeypatch.setattr(meshseq.datasets, "load", too_big)
    _fails_cleanly(cli, work, ["example", "twist_bar", "-o", work / "out" / "o.npz"], "error: out of memory (Unable to allocate 621.")
