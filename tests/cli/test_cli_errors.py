"""Every user error: exit status 2, exactly one ``error:`` line naming the file, nothing written."""

from __future__ import annotations

import numpy as np
import pytest

from clihelpers import cube_sequence, run_subprocess, snapshot, write_mdd, write_obj, write_pc2


def _cube_arrays():
    seq = cube_sequence()
    return seq.vertices, seq.faces


def make_corrupt(kind: str, d):
    """Write a corrupted input of ``kind`` in folder ``d``; return the path to pass to the command."""
    Vs, F = _cube_arrays()
    if kind == "truncated_pc2":
        write_obj(d / "c.obj", Vs[0], F)
        p = write_pc2(d / "c.pc2", Vs)
        p.write_bytes(p.read_bytes()[:-7])
        return p
    if kind == "wrong_magic_pc2":
        write_obj(d / "c.obj", Vs[0], F)
        p = write_pc2(d / "c.pc2", Vs)
        data = bytearray(p.read_bytes())
        data[:12] = b"POINTCACHE3\0"
        p.write_bytes(bytes(data))
        return p
    if kind == "pc2_count_mismatch_obj":
        write_obj(d / "c.obj", Vs[0][:7], F[np.all(F < 7, axis=1)])   # 7 vertices, the cache has 8
        return write_pc2(d / "c.pc2", Vs)
    if kind == "wrong_header_mdd":
        write_obj(d / "c.obj", Vs[0], F)
        p = write_mdd(d / "c.mdd", Vs)
        data = bytearray(p.read_bytes())
        data[:4] = (1000).to_bytes(4, "big")          # says 1000 frames; the size disagrees
        p.write_bytes(bytes(data))
        return p
    if kind == "truncated_mdd":
        write_obj(d / "c.obj", Vs[0], F)
        p = write_mdd(d / "c.mdd", Vs)
        p.write_bytes(p.read_bytes()[:5])
        return p
    if kind == "obj_faces_change":
        seqdir = d / "frames"
        seqdir.mkdir()
        write_obj(seqdir / "f_0001.obj", Vs[0], F)
        F2 = F.copy()
        F2[3] = F2[3][::-1]
        write_obj(seqdir / "f_0002.obj", Vs[1], F2)
        write_obj(seqdir / "f_0003.obj", Vs[2], F)
        return seqdir
    if kind == "nan_obj":
        p = write_obj(d / "c.obj", Vs[0], F)
        text = p.read_text().splitlines()
        text[2] = "v nan 0.0 1.0"
        p.write_text("\n".join(text) + "\n")
        return p
    if kind == "nan_npz":
        Vb = Vs.copy()
        Vb[1, 2, 0] = np.nan
        p = d / "c.npz"
        np.savez(p, vertices=Vb, faces=F)
        return p
    if kind == "out_of_range_obj":
        p = write_obj(d / "c.obj", Vs[0], F)
        p.write_text(p.read_text() + "f 1 2 99\n")
        return p
    if kind == "out_of_range_npz":
        Fb = F.copy()
        Fb[0, 0] = 50
        p = d / "c.npz"
        np.savez(p, vertices=Vs, faces=Fb)
        return p
    if kind == "not_npz":
        p = d / "c.npz"
        p.write_bytes(b"this is not a zip archive")
        return p
    raise AssertionError(kind)


KINDS = ["truncated_pc2", "wrong_magic_pc2", "pc2_count_mismatch_obj", "wrong_header_mdd", "truncated_mdd",
         "obj_faces_change", "nan_obj", "nan_npz", "out_of_range_obj", "out_of_range_npz", "not_npz"]


def _check_one_error(res, name_in_message):
    assert res.code == 2, (res.code, res.err)
    lines = res.err_lines
    assert len(lines) == 1, res.err
    assert lines[0].startswith("error: ")
    assert "Traceback" not in res.err
    assert name_in_message in lines[0], lines[0]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("command", ["info", "convert", "render"])
def test_corrupt_input_clean_error_and_nothing_written(cli, tmp_path, kind, command):
    d = tmp_path / "in"
    d.mkdir()
    bad = make_corrupt(kind, d)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    before = snapshot(tmp_path)
    if command == "info":
        res = cli("info", bad)
    elif command == "convert":
        res = cli("convert", bad, out_dir / "o.npz")
    else:
        res = cli("render", bad, "-o", out_dir / "o.png", "--size", "32x24")
    _check_one_error(res, bad.name if kind != "obj_faces_change" else "f_0002.obj")
    assert snapshot(tmp_path) == before            # no output, no temporary left, input untouched


@pytest.mark.parametrize("kind", ["truncated_pc2", "obj_faces_change", "nan_npz"])
@pytest.mark.slow
def test_corrupt_input_subprocess_exit_status(tmp_path, kind):
    bad = make_corrupt(kind, tmp_path)
    before = snapshot(tmp_path)
    res = run_subprocess("convert", bad, tmp_path / "o.npz")
    _check_one_error(res, bad.name if kind != "obj_faces_change" else "f_0002.obj")
    assert snapshot(tmp_path) == before


def test_debug_shows_the_traceback(tmp_path):
    bad = make_corrupt("truncated_pc2", tmp_path)
    res = run_subprocess("--debug", "info", bad)
    assert res.code != 0 and "Traceback" in res.err and "FormatError" in res.err


def test_missing_input(cli, tmp_path):
    res = cli("info", tmp_path / "nope.npz")
    _check_one_error(res, "nope.npz")


def test_unknown_extension(cli, cube_npz, tmp_path):
    res = cli("convert", cube_npz, tmp_path / "o.xyz")
    _check_one_error(res, "o.xyz")
    assert not (tmp_path / "o.xyz").exists()


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--size", "big"], "--size"),
        (["--size", "0x10"], "--size"),
        (["--frames", "x:y"], "--frames"),
        (["--frames", "3:3"], "--frames"),
        (["--frame", "99"], "frame 99"),
        (["--at", "0,a"], "--at"),
        (["--filmstrip", "0"], "--filmstrip"),
        (["--frame", "1", "--at", "2"], "--frame"),
        (["--labels", "a,b,c"], "--labels"),
        (["--faces", "x.obj"], "--faces"),
        (["--fps", "-3"], "--fps"),
    ],
)
def test_render_bad_arguments(cli, cube_npz, tmp_path, args, needle):
    out = tmp_path / "o.png"
    res = cli("render", cube_npz, "-o", out, *args)
    _check_one_error(res, needle)
    assert not out.exists()


def test_render_video_refuses_png_only_flags(cli, cube_npz, tmp_path):
    res = cli("render", cube_npz, "-o", tmp_path / "o.mp4", "--filmstrip", "3")
    _check_one_error(res, "--filmstrip")
    res = cli("render", cube_npz, "-o", tmp_path / "o.avi")
    _check_one_error(res, "o.avi")


def test_typer_usage_errors_are_one_line(cli, cube_npz):
    res = cli("info", cube_npz, "--no-such-flag")
    _check_one_error(res, "--no-such-flag")
    res = cli("render", cube_npz)        # missing -o
    assert res.code == 2 and res.err_lines[0].startswith("error: ")


def test_output_below_a_file_is_one_error_line(cli, cube_npz, tmp_path):
    blocker = tmp_path / "blocker"
    blocker.write_text("a file, not a folder")
    before = snapshot(tmp_path)
    for args in (["convert", cube_npz, blocker / "o.npz"],
                 ["render", cube_npz, "-o", blocker / "o.png", "--size", "32x24", "--frame", "0"]):
        res = cli(*args)
        assert res.code == 2 and len(res.err_lines) == 1 and res.err_lines[0].startswith("error: "), res.err
        assert "blocker is a file" in res.err
    assert snapshot(tmp_path) == before


def test_os_errors_are_one_line(cli, cube_npz, tmp_path, monkeypatch):
    import errno

    import meshseq

    def full_disk(seq, path, **kw):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(meshseq.io, "save", full_disk)  # what the command line writes through
    res = cli("convert", cube_npz, tmp_path / "o.npz")
    assert res.code == 2 and res.err_lines == [f"error: {tmp_path / 'o.npz'}: No space left on device"]
