"""Property tests over the edit-spec model and the command line: a typed result or one clear error line.

Mutations put an adversarial value (a bool, a numeric string, 1e300, NaN, a list ...) at one leaf of a
valid spec that uses every section.  The strict model must refuse every change of type (no bool to
int, no string to int or bool) and every non-finite or absurd number, naming the key path; what it
accepts must dump to strict JSON and read back the same.  The same mutations through ``meshseq edit``
give a strict-JSON report or one ``error:`` line naming the spec file, and nothing left behind.
"""

from __future__ import annotations

import copy
import io
import json
import math
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import meshseq
from clihelpers import cube_sequence, snapshot
from meshseq.errors import SpecError
from meshseq.spec.models import MAX_ABS, load_spec

FUZZ = settings(max_examples=300, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
CLI_FUZZ = settings(FUZZ, max_examples=30)

#: a valid spec using every section, each leaf of the type its key wants (floats written as floats)
BASE = {
    "version": 1,
    "solver": {"weights": "uniform", "keyframe_method": "als", "iterations": 3, "refine_iterations": 0,
               "chunk_frames": 8, "outside": "hold"},
    "handles": {"a": {"vertices": [0, 1]}, "b": {"sphere": {"frame": 0, "center": [1.0, 1.0, 1.0], "radius": 0.2}},
                "c": {"group": "g"}},
    "keyframes": [{"frame": 2, "influence": [1, 3],
                   "handles": {"a": {"translate": [0.0, 0.1, 0.0], "rotate": {"axis": [0.0, 1.0, 0.0], "degrees": 30.0}},
                               "b": {"position": [1.0, 1.2, 1.0]}}}],
    "footprints": {"handles": ["a"], "detect": {"speed_threshold": 0.001, "min_frames": 3, "merge_gap": 1},
                   "edits": [{"handle": "a", "index": 0, "translate": [0.1, 0.0, 0.0]}],
                   "terrain": {"kind": "stairs", "step_height": 0.1, "steps": 4, "direction": [1.0, 0.0, 0.0]},
                   "align_normal": True, "up": "+Y"},
    "path": {"points": [[0.0, 0.0], [1.0, 0.5]], "smoothing": 0.02, "feet": ["a"]},
    "filter": {"kind": "gaussian", "sigma": 3.0, "strength": 0.5, "filter_root": True, "blend_frames": 3},
    "morph": {"target": "t.npz", "source_interval": [0, 2], "target_interval": [1, 3], "frames": 4,
              "constraints": [{"handle": "a", "frames": [0, 1]}]},
    "mixing": {"source": "s.npz", "pairs": [{"source": "g", "target": "a"}], "rotations": False},
}

ODD = [True, False, "10", "x", "", 1e300, -1e300, math.nan, math.inf, -math.inf, 0, -1, 2.5, 3, 10**12, [], {},
       [1, 2], {"x": 1}, None]


def _leaves(doc, path=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(doc, list) and doc and not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in doc):
        for i, v in enumerate(doc):
            yield from _leaves(v, path + (i,))
    elif isinstance(doc, list):  # a vector: each number is a leaf
        for i, v in enumerate(doc):
            yield path + (i,), v
    else:
        yield path, doc


LEAVES = [p for p, _ in _leaves(BASE) if p != ("version",)]


def _set(doc, path, value):
    d = doc
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def _mutated(base, path, value):
    """``(doc, old)``: a copy of ``base`` with ``value`` at ``path``, and what was there."""
    doc = copy.deepcopy(base)
    old = doc
    for k in path:
        old = old[k]
    _set(doc, path, value)
    return doc, old


def _compatible(old, new) -> bool:
    """May a strict model accept ``new`` where the valid spec has ``old``?"""
    if new is None:
        return True  # an optional key given as nothing is the same as left out
    if isinstance(old, bool):
        return isinstance(new, bool)
    if isinstance(old, int):
        return isinstance(new, int) and not isinstance(new, bool)
    if isinstance(old, float):
        return isinstance(new, (int, float)) and not isinstance(new, bool) and math.isfinite(new) and abs(new) <= MAX_ABS
    if isinstance(old, str):
        return isinstance(new, str)
    return True


def _numbers(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _numbers(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _numbers(v)
    elif isinstance(obj, float):
        yield obj


def test_the_base_spec_is_valid():
    assert load_spec(copy.deepcopy(BASE)).to_dict()["solver"]["iterations"] == 3


@pytest.mark.slow
@FUZZ
@given(path=st.sampled_from(LEAVES), value=st.sampled_from(ODD) | st.floats() | st.integers(-10**15, 10**15) | st.text(max_size=4))
def test_mutated_spec_is_refused_with_its_key_or_accepted_with_the_right_type(path, value):
    doc, old = _mutated(BASE, path, value)
    try:
        spec = load_spec(doc, source="fuzz.toml")
    except SpecError as e:
        msg = str(e)
        assert "\n" not in msg and msg.startswith("fuzz.toml: ")
        assert e.key, msg  # every refusal names a key path
        assert str(path[0]) in e.key, (path, msg)
        return
    assert _compatible(old, value), f"{'.'.join(map(str, path))} = {value!r} was accepted where {old!r} was"
    dumped = spec.to_dict()
    text = json.dumps(dumped, allow_nan=False)
    assert all(math.isfinite(x) and abs(x) <= MAX_ABS for x in _numbers(dumped))
    assert load_spec(json.loads(text)).to_dict() == dumped


def test_every_leaf_with_every_odd_value():
    """The whole sweep (68 leaves x 20 values): each result is a SpecError with a key, or a type-correct spec."""
    refused = accepted = 0
    for path in LEAVES:
        for value in ODD:
            doc, old = _mutated(BASE, path, value)
            try:
                load_spec(doc)
            except SpecError as e:
                assert e.key and "\n" not in str(e)
                refused += 1
                continue
            assert _compatible(old, value), (path, value)
            accepted += 1
    assert refused + accepted == len(LEAVES) * len(ODD) and refused > 5 * accepted


# -- through the command line --------------------------------------------------

CUBE_SPEC = {"version": 1, "solver": {"iterations": 2, "weights": "uniform"},
             "handles": {"a": {"vertices": [0, 1]}, "b": {"vertices": [6, 7]},
                         "c": {"sphere": {"frame": 1, "center": [0.6, 0.0, 0.0], "radius": 0.2}}},
             "keyframes": [{"frame": 2, "influence": [1, 3],
                            "handles": {"a": {"translate": [0.0, 0.1, 0.0]},
                                        "b": {"rotate": {"axis": [0.0, 0.0, 1.0], "degrees": 20.0}}}}]}
CUBE_LEAVES = [p for p, _ in _leaves(CUBE_SPEC) if p != ("version",)]


@pytest.fixture(scope="module")
def cube_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzzcli")
    meshseq.save(cube_sequence(), d / "cube.npz")
    return d


@CLI_FUZZ
@given(path=st.sampled_from(CUBE_LEAVES), value=st.sampled_from(ODD + [0.5, 5.0, 1e5, -3, 7, 99]))
def test_edit_with_a_mutated_spec_writes_strict_json_or_one_error_naming_the_spec(cli, cube_dir, path, value):
    doc, _ = _mutated(CUBE_SPEC, path, value)
    spec = cube_dir / "s.json"
    spec.write_text(json.dumps(doc))  # allow_nan: JSON specs may spell NaN, the model must refuse it
    out, rep = cube_dir / "out" / "o.npz", cube_dir / "out" / "r.json"
    before = snapshot(cube_dir)
    res = cli("edit", cube_dir / "cube.npz", spec, "-o", out, "--report", rep, "--force")
    if res.code == 0:
        json.loads(rep.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in the report"))
        assert meshseq.load(out).n_frames == 4
        for p in (out, rep):
            p.unlink()
        (cube_dir / "out").rmdir()
    else:
        assert res.code == 2 and len(res.err_lines) == 1, res.err
        assert res.err_lines[0].startswith(f"error: {spec}: "), res.err_lines[0]
    assert snapshot(cube_dir) == before


@CLI_FUZZ
@given(data=st.binary(max_size=200) | st.sampled_from([b"PK\x03\x04", b"POINTCACHE2\x00" + bytes(24)]))
def test_random_bytes_on_stdin_give_one_error(cli, cube_dir, monkeypatch, data):
    class Stdin(io.TextIOWrapper):
        def isatty(self):
            return False

    monkeypatch.setattr(sys, "stdin", Stdin(io.BytesIO(data)))
    before = snapshot(cube_dir)
    res = cli("info", "-", "--faces", cube_dir / "cube.npz")
    if res.code != 0:
        assert res.code == 2 and len(res.err_lines) == 1 and res.err_lines[0].startswith("error: -: "), res.err
    assert snapshot(cube_dir) == before
