"""Property tests: readers fed random and mutated bytes give a MeshSequence or a MeshseqError, nothing else."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from iohelpers import as_float32, grid_sequence

from meshseq import MeshseqError, MeshSequence, MeshWarning
from meshseq.io import save
from meshseq.io import load as io_load

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)

@pytest.fixture(scope="module")
def tmp(tmp_path_factory) -> Path:
    """One folder for every example of this module (a function-scoped tmp_path would be shared anyway)."""
    return tmp_path_factory.mktemp("fuzz")


def _valid(tmp: Path, ext: str) -> bytes:
    """A small valid file of each format (written once, by our own writers)."""
    target = tmp / f"valid.{ext}"
    if not target.exists():
        seq = as_float32(grid_sequence(3, nx=3, ny=2))
        save(seq if ext in ("pc2", "mdd", "npz") else seq[0], target)
    return target.read_bytes()


def _check(tmp: Path, ext: str, data: bytes, faces=None):
    path = tmp / f"case.{ext}"
    path.write_bytes(data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshWarning)
        try:
            seq = io_load(path, faces=faces)
        except MeshseqError:
            return
    assert isinstance(seq, MeshSequence)
    assert np.all(np.isfinite(seq.vertices)) and seq.faces.min() >= 0 and seq.faces.max() < seq.n_vertices


@st.composite
def mutated(draw, base: bytes):
    data = bytearray(base)
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "cut", "insert", "delete"]))
        if not data:
            break
        i = draw(st.integers(0, len(data) - 1))
        if op == "flip":
            data[i] = draw(st.integers(0, 255))
        elif op == "cut":
            del data[i:]
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=8))
        else:
            del data[i : i + draw(st.integers(1, 16))]
    return bytes(data)


_FACES = grid_sequence(1, nx=3, ny=2).faces


@pytest.mark.parametrize("ext", ["pc2", "mdd", "npz", "obj", "off", "ply"])
@FUZZ
@given(data=st.binary(max_size=300))
def test_random_bytes(tmp, ext, data):
    _check(tmp, ext, data, faces=_FACES if ext in ("pc2", "mdd") else None)


@pytest.mark.parametrize("ext", ["pc2", "mdd", "npz", "obj", "off", "ply"])
@FUZZ
@given(st.data())
def test_mutated_valid_files(tmp, ext, data):
    blob = data.draw(mutated(_valid(tmp, ext)))
    _check(tmp, ext, blob, faces=_FACES if ext in ("pc2", "mdd") else None)


SCENE = settings(FUZZ, max_examples=25)


@pytest.mark.parametrize("ext", ["glb", "gltf", "usda", "usdc"])
@SCENE
@given(st.data())
def test_mutated_scene_files(tmp, ext, data):
    """glTF and USD too (not Alembic: its C++ reader can crash on corrupted offsets, see docs/formats.md)."""
    pytest.importorskip("pxr" if ext.startswith("usd") else "pygltflib")
    _check(tmp, ext, data.draw(mutated(_valid(tmp, ext))))


_OBJ_LINE = st.one_of(
    st.builds(lambda a: "v " + " ".join(a), st.lists(st.sampled_from(["0", "1", "-2.5", "1e3", "nan", "x", "1e999", ""]), max_size=5)),
    st.builds(lambda a: "f " + " ".join(a), st.lists(st.sampled_from(["1", "2", "3", "-1", "0", "4/1", "2//3", "9", "a", "-7"]), max_size=6)),
    st.sampled_from(["vt 0 0", "vn 0 0 1", "# c", "", "g x", "s 1", "l 1 2", "f", "v"]),
)


@FUZZ
@given(st.lists(_OBJ_LINE, max_size=25))
def test_obj_text(tmp, lines):
    _check(tmp, "obj", ("\n".join(lines)).encode())
