"""body.toml: round trip, defaults, the ankle model's consistency, clear errors."""

from __future__ import annotations

import math
from dataclasses import fields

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


def test_plausible_bodies_pass_and_implausible_ones_are_named():
    from dataclasses import replace

    from hullmocap.skeleton.anthropometry import SEGMENT_RANGES, body_findings
    from hullmocap.skeleton.body import BodyDims, Segments

    assert set(SEGMENT_RANGES) == {f.name for f in fields(Segments)}
    for factor in (0.85, 1.0, 1.15):                      # 1.48, 1.75, 2.01 m
        assert body_findings(BodyDims().scaled(factor), "b.toml") == ([], [])
    d = BodyDims()
    long_arm = replace(d, segments=replace(d.segments, forearm=5.0))
    errors, _ = body_findings(long_arm, "b.toml")
    assert len(errors) == 1 and errors[0].startswith("b.toml: forearm 5.000 m") and "a body's is" in errors[0]
    errors, _ = body_findings(d.scaled(100), "b.toml")    # centimetres
    assert errors and "are the lengths in metres" in errors[0]
    short_spine = replace(d, segments=replace(d.segments, neck_pelvis=0.30))
    errors, warnings = body_findings(short_spine, "the estimate")
    assert errors == [] and len(warnings) == 1
    assert warnings[0].startswith("the estimate: neck_pelvis 0.300 m is outside the usual")
    assert body_findings(d.scaled(0.7), "b.toml")[1][0].startswith("b.toml: height 1.22 m")


def test_a_body_toml_beyond_the_physical_bounds_is_refused_by_run_and_check(tmp_path):
    import shutil
    from dataclasses import replace

    from hullmocap.capture.check import check_capture
    from hullmocap.pipeline.config import RunConfig
    from hullmocap.pipeline.offline import run_capture
    from hullmocap.skeleton.body import BodyDims
    from hullmocap.synth.config import SynthConfig
    from hullmocap.synth.generate import generate_capture

    cap = tmp_path / "cap"
    generate_capture(cap, SynthConfig(motion="init", frames=4, init_frames=4, size=(160, 120),
                                      background_frames=3))
    d = BodyDims()
    replace(d, segments=replace(d.segments, thigh=4.3)).dump(cap / "body.toml")
    with pytest.raises(ValueError, match=r"body.toml: thigh 4.300 m"):
        run_capture(cap, tmp_path / "out", RunConfig(volumes=False, report=False))
    assert not (tmp_path / "out").exists()
    findings = check_capture(cap)
    assert any(f.level == "error" and "thigh 4.300 m" in f.message for f in findings)
    shutil.copy(cap / "truth" / "body.toml", cap / "body.toml")
    findings = check_capture(cap)
    assert any(f.level == "ok" and "the body used: height" in f.message for f in findings)
