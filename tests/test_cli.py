"""The command line: subcommands listed, `synth` end to end, errors as messages, not tracebacks."""

from __future__ import annotations

import numpy as np
from click.testing import CliRunner

from hullmocap.capture.folder import Capture
from hullmocap.cli.main import main


def test_help_lists_the_subcommands():
    result = CliRunner().invoke(main, ["--help"])
    assert result.exit_code == 0 and "synth" in result.output


def test_synth_from_a_bvh_file_writes_a_capture_that_opens(tmp_path, bvh_dir):
    out = tmp_path / "walk"
    args = ["synth", str(out), "--motion", str(bvh_dir / "cmu_12_01_walk.bvh"), "--frames", "30",
            "--cameras", "3", "--size", "96x72", "--seed", "3"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert "30 frames x 3 cameras at 96x72" in result.output
    cap = Capture.open(out)
    assert cap.n_frames == 30 and len(cap.rig) == 3
    # the same capture again from its synth.toml, with one flag changed
    again = tmp_path / "again"
    result = CliRunner().invoke(main, ["synth", str(again), "--config",
                                       str(out / "truth" / "synth.toml"), "--frames", "28"])
    assert result.exit_code == 0, result.output
    a = np.load(out / "truth" / "joints.npz")["positions"]
    b = np.load(again / "truth" / "joints.npz")["positions"]
    assert np.array_equal(a[:28], b)


def test_synth_with_a_body_file(tmp_path):
    from hullmocap.skeleton.body import BodyDims
    body = BodyDims().scaled(0.9)
    body.dump(tmp_path / "body.toml")
    out = tmp_path / "small"
    r = CliRunner().invoke(main, ["synth", str(out), "--body", str(tmp_path / "body.toml"),
                                  "--frames", "12", "--cameras", "2", "--size", "64x48"])
    assert r.exit_code == 0, r.output
    truth = BodyDims.load(out / "truth" / "body.toml")
    assert truth.segments == body.segments and abs(truth.height - 0.9 * 1.745) < 0.01


def test_synth_errors_are_one_clear_line(tmp_path):
    runner = CliRunner()
    r = runner.invoke(main, ["synth", str(tmp_path / "x"), "--size", "320by240"])
    assert r.exit_code == 2 and "expected WIDTHxHEIGHT" in r.output
    r = runner.invoke(main, ["synth", str(tmp_path / "x"), "--motion", "moonwalk"])
    assert r.exit_code == 1 and "neither a built-in motion" in r.output
    assert r.exception is None or isinstance(r.exception, SystemExit)
    r = runner.invoke(main, ["synth", str(tmp_path / "x"), "--cameras", "1"])
    assert r.exit_code == 1 and "synth cameras: expected an integer >= 2" in r.output
    (tmp_path / "exists").mkdir()
    r = runner.invoke(main, ["synth", str(tmp_path / "exists"), "--frames", "12"])
    assert r.exit_code == 1 and "already exists" in r.output and "--overwrite" in r.output
    assert not (tmp_path / "x").exists()
