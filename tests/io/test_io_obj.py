"""OBJ files and OBJ sequences, OFF and PLY single meshes."""

from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest
from iohelpers import grid_sequence

import meshseq
from meshseq import FormatError, MeshSequence, MeshWarning, UsageError
from meshseq.io import load, save
from meshseq.io.obj import natural_key, parse_obj, sequence_files

TETRA = """# a tetrahedron
v 0 0 0
v 1 0 0
v 0 1 0
v 0 0 1
f 1 3 2
f 1 2 4
f 1 4 3
f 2 3 4
"""


def _write(path, text):
    path.write_text(text)
    return path


# -- single OBJ ----------------------------------------------------------------


def test_tiny_obj_exact(tmp_path, tetra):
    V, F = tetra
    seq = load(_write(tmp_path / "t.obj", TETRA))
    assert seq.n_frames == 1 and seq.name == "t" and seq.fps == 30.0
    np.testing.assert_array_equal(seq.vertices[0], V)
    np.testing.assert_array_equal(seq.faces, F)
    assert seq.vertices.dtype == np.float64 and seq.faces.dtype == np.int64


def test_slash_forms_negative_indices_and_ignored_records(tmp_path, tetra):
    V, F = tetra
    text = (
        "mtllib x.mtl\no tet\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvn 0 0 1\n"
        "f 1/1/1 3/2/1 2/1/1\nv 0 0 1\ns off\ng part\nusemtl m\n"
        "f -4//1 -3//1 -1//1\nf 1/1 4/2 3/1\nf -3 -2 -1\n"
    )
    seq = load(_write(tmp_path / "t.obj", text))
    np.testing.assert_array_equal(seq.vertices[0], V)
    np.testing.assert_array_equal(seq.faces, F)


def test_polygons_fan_triangulated_with_warning(tmp_path):
    text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nf 1 2 3 4\nf 2 5 6 3\n"
    with pytest.warns(MeshWarning, match="fan-triangulated"):
        seq = load(_write(tmp_path / "q.obj", text))
    np.testing.assert_array_equal(seq.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])
    text5 = "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\nf 1 2 3 4 5\n"
    with pytest.warns(MeshWarning):
        seq = load(_write(tmp_path / "p.obj", text5))
    np.testing.assert_array_equal(seq.faces, [[0, 1, 2], [0, 2, 3], [0, 3, 4]])


def test_indented_lines_and_crlf(tmp_path, tetra):
    text = "\r\n".join("  " + ln if ln.startswith(("v", "f")) else ln for ln in TETRA.splitlines())
    seq = load(_write(tmp_path / "i.obj", text))
    np.testing.assert_array_equal(seq.vertices[0], tetra[0])
    np.testing.assert_array_equal(seq.faces, tetra[1])


def test_extra_vertex_values_are_ignored(tmp_path, tetra):
    text = TETRA.replace("v 0 0 1", "v 0 0 1 1.0").replace("v 1 0 0", "v 1 0 0 0.5 0.2 0.1")
    seq = load(_write(tmp_path / "c.obj", text))
    np.testing.assert_array_equal(seq.vertices[0], tetra[0])


@pytest.mark.parametrize(
    "text, match",
    [
        (TETRA.replace("v 1 0 0", "v 1 nan 0"), "finite"),
        (TETRA.replace("v 1 0 0", "v 1 inf 0"), "finite"),
        (TETRA.replace("f 2 3 4", "f 2 3 5"), "out of range"),
        (TETRA.replace("f 2 3 4", "f 2 3 0"), "index 0"),
        (TETRA.replace("f 2 3 4", "f 2 3 -9"), "out of range"),
        (TETRA.replace("f 2 3 4", "f 2 3"), "at least 3 corners"),
        (TETRA.replace("f 2 3 4", "f 2 3 x"), "integer"),
        (TETRA.replace("v 1 0 0", "v 1 zero 0"), "expected numbers"),
        (TETRA.replace("v 1 0 0", "v 1 0"), "3 coordinates"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "at least one face"),
        ("# nothing\n", "at least one"),
    ],
)
def test_malformed_obj(tmp_path, text, match):
    with pytest.raises(FormatError, match=match) as e:
        load(_write(tmp_path / "bad.obj", text))
    assert "bad.obj" in str(e.value)


def test_bad_line_number_reported(tmp_path):
    text = TETRA.replace("v 1 0 0", "v 1 zero 0")
    with pytest.raises(FormatError, match=r"bad\.obj:3: "):
        load(_write(tmp_path / "bad.obj", text))


def test_obj_write_read_exact_and_printed_precision(tmp_path):
    seq = grid_sequence(1)
    save(seq, tmp_path / "a.obj")
    np.testing.assert_array_equal(load(tmp_path / "a.obj").vertices, seq.vertices)
    save(seq, tmp_path / "b.obj", precision=9)
    back = load(tmp_path / "b.obj").vertices
    # nine significant digits: relative error at most half a unit in the ninth digit
    assert np.all(np.abs(back - seq.vertices) <= 5e-9 * np.abs(seq.vertices) + 1e-300)
    assert not np.array_equal(back, seq.vertices)


def test_single_obj_refuses_many_frames(tmp_path):
    with pytest.raises(UsageError, match="pattern"):
        save(grid_sequence(3), tmp_path / "x.obj")


# -- sequences -------------------------------------------------------------------


def test_natural_sort():
    names = ["frame10.obj", "frame2.obj", "frame1.obj", "Frame3.obj"]
    assert sorted(names, key=natural_key) == ["frame1.obj", "frame2.obj", "Frame3.obj", "frame10.obj"]


def test_folder_glob_and_pattern_sorted_naturally(tmp_path):
    seq = grid_sequence(12)
    d = tmp_path / "frames"
    d.mkdir()
    for k in range(12):
        save(seq[k], d / f"f{k}.obj")  # f0 .. f11, no zero padding
    (d / "notes.txt").write_text("ignored")
    for spec in [d, str(d / "*.obj"), str(d / "f%d.obj")]:
        back = load(spec)
        np.testing.assert_array_equal(back.vertices, seq.vertices)
        np.testing.assert_array_equal(back.faces, seq.faces)
    assert [p.name for p in sequence_files(d)][:3] == ["f0.obj", "f1.obj", "f2.obj"]


def test_sequence_round_trip_folder_and_pattern(tmp_path):
    seq = grid_sequence(6)
    written = save(seq, tmp_path / "out")
    assert [p.name for p in written][:2] == ["frame_0000.obj", "frame_0001.obj"]
    back = load(tmp_path / "out", fps=24)
    np.testing.assert_array_equal(back.vertices, seq.vertices)
    np.testing.assert_array_equal(back.faces, seq.faces)
    assert back.fps == 24
    save(seq, tmp_path / "pat" / "shape_%03d.obj", start=1, precision=12)
    assert (tmp_path / "pat" / "shape_001.obj").exists() and not (tmp_path / "pat" / "shape_000.obj").exists()
    back = load(tmp_path / "pat" / "shape_%03d.obj")
    np.testing.assert_allclose(back.vertices, seq.vertices, rtol=1e-11, atol=1e-14)


def test_existing_file_with_glob_characters(tmp_path):
    save(grid_sequence(1), tmp_path / "take[1].obj")
    assert (tmp_path / "take[1].obj").is_file()
    assert load(tmp_path / "take[1].obj").n_frames == 1


def test_trailing_slash_means_a_folder(tmp_path):
    save(grid_sequence(2), str(tmp_path / "v1.0") + "/")
    assert load(tmp_path / "v1.0").n_frames == 2


def test_pattern_rewrite_removes_stale_frames(tmp_path):
    pat = tmp_path / "f_%04d.obj"
    save(grid_sequence(6), pat)
    save(grid_sequence(3), pat)
    assert load(pat).n_frames == 3
    with pytest.raises(UsageError, match="exists"):
        save(grid_sequence(3), pat, overwrite=False)


def test_folder_with_other_files_is_not_replaced(tmp_path):
    d = tmp_path / "mixed"
    d.mkdir()
    (d / "readme.txt").write_text("keep me")
    with pytest.raises(UsageError, match="other files"):
        save(grid_sequence(2), d)
    assert (d / "readme.txt").read_text() == "keep me"
    save(grid_sequence(2), tmp_path / "clean")
    with pytest.raises(UsageError, match="exists"):
        save(grid_sequence(2), tmp_path / "clean", overwrite=False)
    with pytest.raises(UsageError, match="input"):
        save(grid_sequence(2), tmp_path / "clean", inputs=[tmp_path / "clean"])
    save(grid_sequence(4), tmp_path / "clean")
    assert load(tmp_path / "clean").n_frames == 4


def test_faces_that_change_name_the_first_differing_file(tmp_path):
    d = tmp_path / "seq"
    d.mkdir()
    for k in range(4):
        _write(d / f"frame{k + 1}.obj", TETRA)
    _write(d / "frame10.obj", TETRA.replace("f 2 3 4", "f 2 4 3"))
    _write(d / "frame3.obj", TETRA.replace("f 2 3 4\n", ""))
    with pytest.raises(FormatError, match=r"frame3\.obj: faces differ from the first file frame1\.obj: 3 faces, expected 4"):
        load(d)
    _write(d / "frame3.obj", TETRA)
    with pytest.raises(FormatError, match=r"frame10\.obj: faces differ .*face 3 has indices \[1, 3, 2\], expected \[1, 2, 3\]"):
        load(d)
    _write(d / "frame10.obj", TETRA + "v 5 5 5\n")
    with pytest.raises(FormatError, match=r"frame10\.obj: 5 vertices, expected 4"):
        load(d)


def test_sequence_nan_in_later_frame(tmp_path):
    d = tmp_path / "seq"
    d.mkdir()
    _write(d / "a1.obj", TETRA)
    _write(d / "a2.obj", TETRA.replace("v 0 1 0", "v 0 nan 0"))
    with pytest.raises(FormatError, match="frame 1, vertex 2"):
        load(d)


def test_empty_folder_and_pattern(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(FormatError, match="no .obj files"):
        load(tmp_path / "empty")
    with pytest.raises(FormatError, match="no .obj files"):
        load(str(tmp_path / "none_%04d.obj"))
    with pytest.raises(FormatError, match="no .obj files"):
        load(str(tmp_path / "*.obj"))


def test_patterns_must_name_obj_files(tmp_path):
    save(grid_sequence(2), tmp_path / "x.pc2")
    with pytest.raises(FormatError, match="must match .obj files only, it matches x.pc2"):
        load(str(tmp_path / "x.*"))
    with pytest.raises(UsageError, match="end in .obj"):
        save(grid_sequence(2), tmp_path / "f_%03d.ply")


def test_top_level_wrappers(tmp_path):
    seq = grid_sequence(3)
    written = meshseq.save(seq, tmp_path / "w")
    assert written == [tmp_path / "w" / f"frame_{k:04d}.obj" for k in range(3)]
    back = meshseq.load(tmp_path / "w")
    assert isinstance(back, MeshSequence) and back.name == "w"
    np.testing.assert_array_equal(back.vertices, seq.vertices)


@pytest.mark.parametrize(
    "text",
    [
        TETRA,
        TETRA.replace("f 1 3 2", "f 1/4/2 3/1/1 2//7"),
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nf 1 2 3 4\nf 2 5 3\n",
        "v 0 0 0\nv 1 0 0\tv\nv 0 1 0\nf\t1 2 3\n",
        "# head\nv 1e-3 -2.5e+2 3\nv 1 0 0\nv 0 1 0\ng x\nf 1 2 3\n# tail\n",
    ],
)
def test_fast_and_line_by_line_parsers_agree(text):
    from meshseq.io.obj import _parse_fast, _parse_slow

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        fast = _parse_fast(text.encode(), "x", True, None)
        slow = _parse_slow(text, "x", True, None)
    if fast is None:
        assert "\tv" in text  # a stray token: only the slow path may decide
        return
    np.testing.assert_array_equal(fast[0], slow[0])
    np.testing.assert_array_equal(fast[1], slow[1])
    assert fast[2] == slow[2]


def test_fast_parser_takes_the_usual_layout():
    from meshseq.io.obj import _parse_fast

    seq = grid_sequence(1)
    from meshseq.io.obj import _format_obj

    assert _parse_fast(_format_obj(seq.vertices[0], seq.faces, 17).encode(), "x", True, None) is not None
    assert _parse_fast(TETRA.replace("f 2 3 4", "f -3 -2 -1").encode(), "x", True, None) is None


def test_parse_obj_reuses_identical_faces():
    V, F, key = parse_obj(TETRA)
    V2, F2, _ = parse_obj(TETRA.replace("v 1 0 0", "v 2 0 0"), faces_like=(key, F))
    assert F2 is F and V2[1, 0] == 2


# -- OFF -----------------------------------------------------------------------


def test_off_variants(tmp_path, tetra):
    V, F = tetra
    body = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n"
    for head in ["OFF\n4 4 6\n", "OFF 4 4 6\n", "# c\nOFF\n# counts\n4 4 0\n"]:
        seq = load(_write(tmp_path / "t.off", head + body))
        np.testing.assert_array_equal(seq.vertices[0], V)
        np.testing.assert_array_equal(seq.faces, F)
    coff = "COFF\n4 4 0\n" + body.replace("0 0 1\n", "0 0 1 255 0 0 255\n")
    np.testing.assert_array_equal(load(_write(tmp_path / "c.off", coff)).vertices[0], V)
    quad = "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n"
    with pytest.warns(MeshWarning):
        assert load(_write(tmp_path / "q.off", quad)).n_faces == 2


@pytest.mark.parametrize(
    "text, match",
    [
        ("PLY\n", "header 'OFF'"),
        ("", "empty"),
        ("OFF\n4 4 0\n0 0 0\n", "lines follow"),
        ("OFF\nfour 4 0\n", "counts"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "out of range"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", "count and that many"),
        ("OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n", "finite"),
    ],
)
def test_malformed_off(tmp_path, text, match):
    with pytest.raises(FormatError, match=match):
        load(_write(tmp_path / "bad.off", text))


def test_off_round_trip(tmp_path):
    seq = grid_sequence(1)
    save(seq, tmp_path / "g.off")
    back = load(tmp_path / "g.off")
    np.testing.assert_array_equal(back.vertices, seq.vertices)
    np.testing.assert_array_equal(back.faces, seq.faces)
    with pytest.raises(UsageError, match="one frame"):
        save(grid_sequence(2), tmp_path / "h.off")


# -- PLY -----------------------------------------------------------------------


@pytest.mark.parametrize("ascii_", [False, True])
@pytest.mark.parametrize("float32", [False, True])
def test_ply_round_trip(tmp_path, ascii_, float32):
    seq = grid_sequence(1)
    save(seq, tmp_path / "g.ply", ascii=ascii_, float32=float32)
    back = load(tmp_path / "g.ply")
    expect = seq.vertices.astype(np.float32).astype(np.float64) if float32 else seq.vertices
    np.testing.assert_array_equal(back.vertices, expect)
    np.testing.assert_array_equal(back.faces, seq.faces)


def _ply_binary(endian, V, polys, extra_vertex_prop=True):
    fmt = {"<": "binary_little_endian", ">": "binary_big_endian"}[endian]
    head = f"ply\nformat {fmt} 1.0\nelement vertex {len(V)}\nproperty float x\nproperty float y\nproperty float z\n"
    if extra_vertex_prop:
        head += "property uchar red\n"
    head += f"element face {len(polys)}\nproperty list uchar int vertex_indices\nproperty float quality\nend_header\n"
    out = head.encode()
    for v in V:
        out += struct.pack(endian + "fff", *v) + (b"\x07" if extra_vertex_prop else b"")
    for p in polys:
        out += struct.pack(endian + "B" + "i" * len(p), len(p), *p) + struct.pack(endian + "f", 0.5)
    return out


@pytest.mark.parametrize("endian", ["<", ">"])
def test_ply_binary_with_polygons_and_extra_properties(tmp_path, endian):
    V = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0)]
    (tmp_path / "p.ply").write_bytes(_ply_binary(endian, V, [(0, 1, 2, 3), (1, 4, 2)]))
    with pytest.warns(MeshWarning, match="fan-triangulated"):
        seq = load(tmp_path / "p.ply")
    np.testing.assert_array_equal(seq.vertices[0], V)
    np.testing.assert_array_equal(seq.faces, [[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    (tmp_path / "t.ply").write_bytes(_ply_binary(endian, V[:3], [(0, 1, 2)]))
    np.testing.assert_array_equal(load(tmp_path / "t.ply").faces, [[0, 1, 2]])


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda b: b[:-3], "truncated"),
        (lambda b: b"plx" + b[3:], "magic"),
        (lambda b: b.replace(b"end_header", b"end_headxx"), "end_header"),
        (lambda b: b.replace(b"binary_little_endian", b"binary_middle_endian"), "format"),
        (lambda b: b.replace(b"property float x", b"property float w"), "x, y, z"),
        (lambda b: b.replace(b"element face 2", b"element face 9"), "truncated"),
    ],
)
def test_malformed_ply(tmp_path, mutate, match):
    V = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0)]
    good = _ply_binary("<", V, [(0, 1, 2, 3), (1, 4, 2)])
    (tmp_path / "bad.ply").write_bytes(mutate(good))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        with pytest.raises(FormatError, match=match):
            load(tmp_path / "bad.ply")


# -- golden text -----------------------------------------------------------------


def test_golden_obj_off_ply_text(tmp_path):
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0.1, 0.2, 1 / 3]])
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    seq = MeshSequence(V, F)
    save(seq, tmp_path / "g.obj")
    assert (tmp_path / "g.obj").read_text() == (
        "# written by meshseq\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0.10000000000000001 0.20000000000000001 0.33333333333333331\n"
        "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    )
    save(seq, tmp_path / "g9.obj", precision=9)
    assert "v 0.1 0.2 0.333333333\n" in (tmp_path / "g9.obj").read_text()
    save(seq, tmp_path / "g.off")
    assert (tmp_path / "g.off").read_text().startswith("OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0.10000000000000001 ")
    assert (tmp_path / "g.off").read_text().endswith("3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n")
    save(seq, tmp_path / "g.ply", ascii=True, float32=True)
    assert (tmp_path / "g.ply").read_text() == (
        "ply\nformat ascii 1.0\ncomment written by meshseq\nelement vertex 4\nproperty float x\nproperty float y\n"
        "property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0\n1 0 0\n0 1 0\n0.100000001 0.200000003 0.333333343\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n"
    )
    binary = tmp_path / "b.ply"
    save(seq, binary)
    data = binary.read_bytes()
    header_end = data.index(b"end_header\n") + len(b"end_header\n")
    assert len(data) - header_end == 4 * 3 * 8 + 4 * (1 + 3 * 4)
    np.testing.assert_array_equal(np.frombuffer(data, "<f8", count=12, offset=header_end).reshape(4, 3), V)
