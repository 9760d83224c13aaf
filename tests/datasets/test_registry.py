"""The dataset registry: names, load by name, argument errors."""

from __future__ import annotations

import pytest

from meshseq import MeshSequence, UsageError, datasets


def test_names_are_the_three_sequences():
    assert datasets.names() == ["cloth", "twist_bar", "walker"]


@pytest.mark.parametrize("name", ["twist_bar", "cloth", "walker"])
def test_load_by_name_matches_the_function(name):
    small = {"twist_bar": {"frames": 3}, "cloth": {"frames": 3}, "walker": {"frames": 3, "resolution": 0.5}}[name]
    seq = datasets.load(name, **small)
    direct = getattr(datasets, name)(**small)
    assert isinstance(seq, MeshSequence)
    assert seq.n_frames == 3
    assert (seq.vertices == direct.vertices).all() and (seq.faces == direct.faces).all()


def test_params_lists_defaults():
    p = datasets.params("walker")
    assert p["frames"] == 160 and p["legs"] == 4
    assert datasets.params("cloth")["frames"] == 87
    assert datasets.params("twist_bar")["frames"] == 20


def test_unknown_name_lists_the_valid_ones():
    with pytest.raises(UsageError, match="unknown sequence 'horse'.*cloth, twist_bar, walker"):
        datasets.load("horse")


def test_unknown_parameter_lists_the_valid_ones():
    with pytest.raises(UsageError, match=r"unknown parameter 'lgs'.*frames, speed, stride, legs"):
        datasets.load("walker", lgs=4)


@pytest.mark.parametrize(
    "name, kwargs, match",
    [
        ("walker", {"legs": 3}, r"walker: legs: expected one of 2, 4, 6, got 3"),
        ("walker", {"legs": 4.0}, r"walker: legs: expected one of 2, 4, 6, got 4.0"),
        ("walker", {"frames": 0}, r"walker: frames: expected an integer >= 1, got 0"),
        ("walker", {"frames": True}, r"walker: frames"),
        ("walker", {"speed": -1.0}, r"walker: speed: expected a number > 0"),
        ("walker", {"speed": float("nan")}, r"walker: speed"),
        ("walker", {"resolution": 10}, r"walker: resolution: expected a number >= 0.5 and <= 4"),
        ("walker", {"stride": 3.0}, r"walker: stride: 3 is too long"),
        ("walker", {"speed": 10.0, "stride": 0.5}, r"walker: speed/stride: a gait cycle"),
        ("walker", {"fps": "fast"}, r"walker: fps: expected a number"),
        ("cloth", {"u_divisions": 0}, r"cloth: u_divisions: expected an integer in 1..4096, got 0"),
        ("cloth", {"wave_amplitude": 2.0}, r"cloth: wave_amplitude"),
        ("twist_bar", {"width": 0}, r"twist_bar: width: expected a number > 0, got 0"),
        ("twist_bar", {"frames": "20"}, r"twist_bar: frames: expected an integer >= 1, got '20'"),
    ],
)
def test_bad_values_raise_usage_error_naming_the_argument(name, kwargs, match):
    with pytest.raises(UsageError, match=match):
        datasets.load(name, **kwargs)


def test_walker_stance_checks_its_arguments_too():
    with pytest.raises(UsageError, match="walker: legs"):
        datasets.walker_stance(legs=5)
