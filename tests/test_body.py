"""body.toml: round trip, defaults, the ankle model's consistency, clear errors."""

from __future__ import annotations

import math

import pytest

from hullmocap.skeleton.body import Ankle, BodyDims


def test_round_trip_is_exact(tmp_path):
    body = BodyDims().scaled(1.0731)
    body.dump(tmp_path / "body.toml")
    assert BodyDims.load(tmp_path / "body.toml") == body
    text = (tmp_path / "body.toml").read_text()
    assert "[segments]" in text and "upper_arm = " in text and "format_version = 1" in text


def test_defaults_are_consistent_and_scale_together():
    body = BodyDims()
    assert body.ankle.neutral_shank == pytest.approx(body.segments.shank, abs=1e-4)
    tall = body.scaled(1.2)
    assert tall.segments.thigh == pytest.approx(1.2 * body.segments.thigh)
    assert tall.ankle.neutral_shank == pytest.approx(tall.segments.shank, abs=1.2e-4)


def test_a_file_without_an_ankle_table_keeps_its_shank(tmp_path):
    path = tmp_path / "body.toml"
    path.write_text("height = 1.80\n[segments]\nshank = 0.50\nthigh = 0.45\n[radii]\ntorso = 0.15\n")
    body = BodyDims.load(path)
    assert body.height == 1.80 and body.segments.thigh == 0.45 and body.radii.torso == 0.15
    assert body.ankle.neutral_shank == pytest.approx(0.50, abs=1e-12)
    assert body.segments.upper_arm == BodyDims().segments.upper_arm     # default kept
    assert Ankle.for_shank(0.5).foot_forward == Ankle().foot_forward


@pytest.mark.parametrize("text, message", [
    ("height = -1.7\n", "height: expected a positive number"),
    ("height = 'tall'\n", "height must be a number of metres"),
    ("[segments]\nthigh = 0\n", "segments.thigh: expected a positive number"),
    ("[segments]\nulna = 0.3\n", r"\[segments\] has unknown keys \['ulna'\]"),
    ("[radii]\ntorso = true\n", r"\[radii\] torso must be a number"),
    ("weight = 70\n", r"unknown keys \['weight'\]"),
    ("segments = 3\n", r"\[segments\] must be a table"),
    ("[segments]\nshank = 0.6\n[ankle]\nknee_ankle = 0.42\n", "shank = 0.6000 m disagrees"),
    ("[ankle]\nfoot_down = nan\n", "ankle.foot_down: expected a number >= 0"),
    ("height = 1.7\n[segments\n", "not valid TOML"),
])
def test_bad_files_name_the_file_and_the_key(tmp_path, text, message):
    path = tmp_path / "body.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        BodyDims.load(path)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        BodyDims.load(tmp_path / "nope.toml")


def test_neutral_shank_formula():
    a = Ankle(knee_ankle=0.4, foot_forward=0.03, foot_down=0.04)
    assert a.neutral_shank == pytest.approx(math.hypot(0.44, 0.03))


def test_format_version_is_checked(tmp_path):
    path = tmp_path / "body.toml"
    path.write_text("format_version = 99\n")
    with pytest.raises(ValueError, match="format_version 99 is newer"):
        BodyDims.load(path)
    path.write_text('format_version = "one"\n')
    with pytest.raises(ValueError, match="format_version must be an integer"):
        BodyDims.load(path)


def test_a_file_without_ankle_reproduces_the_defaults(tmp_path):
    d = BodyDims().to_toml_dict()
    del d["ankle"]
    assert BodyDims.from_toml_dict(d).ankle.knee_ankle == pytest.approx(0.42, abs=1e-12)
