"""The edit spec: loading TOML / JSON, key-path errors, round trip, the published JSON Schema."""

import json

import pytest

from meshseq.errors import SpecError
from meshseq.spec import load_spec, save_spec, spec_json_schema
from meshseq.spec.models import SCHEMA_PATH, schema_text

ISSUE_EXAMPLE = """
version = 1

[solver]
weights = "uniform"
keyframe_method = "als"
iterations = 10
refine_iterations = 0
outside = "hold"

[handles]
nose = { vertices = [101, 102, 103] }
left_hind = { sphere = { frame = 0, center = [0.21, 0.02, -0.40], radius = 0.06 } }

[[keyframes]]
frame = 12
influence = [4, 30]
[keyframes.handles]
nose = { translate = [0.0, 0.15, 0.0] }
left_hind = { position = [0.3, 0.0, -0.4], rotate = { axis = [0, 1, 0], degrees = 20 } }
"""


def base(**kw):
    d = {"version": 1, "handles": {"nose": {"vertices": [1, 2]}, "tail": {"group": "tail"}},
         "keyframes": [{"frame": 0, "handles": {}}, {"frame": 5, "handles": {}},
                       {"frame": 9, "handles": {"nose": {"translate": [0, 1, 0]}}}]}
    d.update(kw)
    return d


def test_issue_example_loads():
    spec = load_spec(ISSUE_EXAMPLE)
    assert spec.solver.weights == "uniform"
    assert spec.handles["left_hind"].sphere.radius == 0.06
    kf = spec.keyframes[0]
    assert kf.influence == [4, 30]
    assert kf.handles["left_hind"].rotate.degrees == 20
    assert not spec.has_advanced()


def test_the_issue_error_message():
    d = base()
    d["keyframes"][2]["handles"]["nose"]["translate"] = [0, 1]
    with pytest.raises(SpecError, match=r"^keyframes\[2\]\.handles\.nose\.translate: expected 3 numbers, got 2$"):
        load_spec(d)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d["solver"].update(weights="harmonic"), r"^solver\.weights: expected 'uniform' or 'cotan', got 'harmonic'"),
        (lambda d: d["solver"].update(outside="wrap"), r"^solver\.outside: expected 'hold', 'linear' or 'none'"),
        (lambda d: d["solver"].update(iterations=-1), r"^solver\.iterations: expected greater than or equal to 0"),
        (lambda d: d["solver"].update(colour="red"), r"^solver\.colour: unknown key"),
        (lambda d: d["handles"].update(bad={}), r"^handles\.bad: expected exactly one of vertices, sphere, group"),
        (lambda d: d["handles"].update(bad={"vertices": [1, -2]}), r"^handles\.bad\.vertices: expected non-negative integer"),
        (lambda d: d["handles"].update(bad={"sphere": {"center": [0, 0, 0], "radius": -1}}), r"^handles\.bad\.sphere\.radius: expected greater than 0"),
        (lambda d: d["keyframes"][1].update(frame="x"), r"^keyframes\[1\]\.frame: expected an integer, got .x."),
        (lambda d: d["keyframes"][1].update(influence=[7, 9]), r"^keyframes\[1\]\.influence: expected an interval containing frame 5"),
        (lambda d: d["keyframes"][1].update(frame=9), r"^keyframes\[2\]\.frame: frame 9 is already keyframes\[1\]"),
        (lambda d: d["keyframes"][2]["handles"].update(ear={"translate": [0, 0, 0]}), r"^keyframes\[2\]\.handles\.ear: unknown handle \(expected one of: nose, tail\)"),
        (lambda d: d["keyframes"][2]["handles"]["nose"].update(position=[0, 0, 0]), r"^keyframes\[2\]\.handles\.nose: expected at most one of translate, position"),
        (lambda d: d["keyframes"][2]["handles"]["nose"].update(rotate={"axis": [0, 0, 0], "degrees": 3}), r"^keyframes\[2\]\.handles\.nose\.rotate\.axis: expected a non-zero vector"),
        (lambda d: d["keyframes"][2]["handles"]["nose"].update(translate=[0, "a", 0]), r"translate: expected 3 finite numbers, got 'a'"),
        (lambda d: d.update(version=2), r"^version: unsupported version \(expected 1\), got 2"),
        (lambda d: d.pop("version"), r"^version: required key is missing"),
    ],
)
def test_error_messages_name_the_key(mutate, message):
    d = base(solver={})
    mutate(d)
    with pytest.raises(SpecError, match=message):
        load_spec(d)


def test_files_toml_and_json(tmp_path):
    p = tmp_path / "e.toml"
    p.write_text(ISSUE_EXAMPLE)
    a = load_spec(p)
    q = tmp_path / "e.json"
    save_spec(a, q)
    b = load_spec(q)
    assert a.to_dict() == b.to_dict()
    r = tmp_path / "f.toml"
    save_spec(b, r)
    assert load_spec(r).to_dict() == a.to_dict()
    assert load_spec(str(r)).to_dict() == a.to_dict()


def test_syntax_errors_name_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("version = 1\n[solver\n")
    with pytest.raises(SpecError, match=r"bad\.toml: invalid TOML"):
        load_spec(p)
    j = tmp_path / "bad.json"
    j.write_text('{"version": 1,')
    with pytest.raises(SpecError, match=r"bad\.json: invalid JSON at line 1"):
        load_spec(j)
    with pytest.raises(SpecError, match=r"nothere\.toml: file not found"):
        load_spec(tmp_path / "nothere.toml")
    with pytest.raises(SpecError, match=r"expected a \.toml or \.json file"):
        load_spec(tmp_path / "spec.yaml")


def test_errors_in_files_name_file_and_key(tmp_path):
    p = tmp_path / "e.toml"
    p.write_text(ISSUE_EXAMPLE.replace("[0.0, 0.15, 0.0]", "[0.0, 0.15]"))
    with pytest.raises(SpecError, match=r"e\.toml: keyframes\[0\]\.handles\.nose\.translate: expected 3 numbers, got 2"):
        load_spec(p)


def test_to_dict_round_trip_is_exact():
    d = load_spec(ISSUE_EXAMPLE).to_dict()
    assert load_spec(json.loads(json.dumps(d))).to_dict() == d


def test_json_schema_is_published_and_up_to_date():
    schema = spec_json_schema()
    assert schema["type"] == "object"
    assert {"version", "solver", "handles", "keyframes"} <= set(schema["properties"])
    assert SCHEMA_PATH.exists(), "run: python -m meshseq.spec.models"
    assert SCHEMA_PATH.read_text() == schema_text(), "stale schema: run python -m meshseq.spec.models"


def test_schema_validates_the_example_with_jsonschema():
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.validate(load_spec(ISSUE_EXAMPLE).to_dict(), spec_json_schema())


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_json = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 50) | st.floats(allow_nan=True) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.sampled_from(
        ["version", "solver", "handles", "keyframes", "frame", "translate", "position", "rotate", "vertices",
         "sphere", "group", "weights", "influence", "axis", "degrees", "x"]), inner, max_size=4),
    max_leaves=12,
)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(st.dictionaries(st.sampled_from(["version", "solver", "handles", "keyframes", "colour"]), _json, max_size=4))
def test_any_document_gives_a_spec_or_a_spec_error(doc):
    try:
        spec = load_spec(doc)
    except SpecError as e:
        assert "\n" not in str(e)
    else:
        assert load_spec(spec.to_dict()).to_dict() == spec.to_dict()
