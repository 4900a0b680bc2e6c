"""``hullmocap run`` on synthetic capture folders: outputs, repeatability, accuracy, frame
ranges, and that a failed or interrupted run loses nothing (docs/run.md)."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hullmocap.cli.main import main
from hullmocap.export import read_joints
from hullmocap.pipeline.config import RunConfig
from hullmocap.pipeline.offline import run_capture
from hullmocap.synth.config import SynthConfig
from hullmocap.synth.generate import generate_capture


@pytest.fixture(scope="session")
def capture(tmp_path_factory):
    path = tmp_path_factory.mktemp("captures") / "wave"
    generate_capture(path, SynthConfig(motion="wave", frames=36, camera_layout="axes"))
    return path


@pytest.fixture(scope="session")
def results(capture, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "wave"
    res = CliRunner().invoke(main, ["run", str(capture), str(out)])
    assert res.exit_code == 0, res.output
    return out, res.output


@pytest.mark.slow
def test_run_writes_every_result(results, capture):
    out, text = results
    for name in ("joints.npz", "motion.bvh", "joints.trc", "features.npz", "features.csv",
                 "body.toml", "config.toml", "run.json", "volumes/grid.toml"):
        assert (out / name).is_file(), name
    j = read_joints(out / "joints.npz")
    assert j.positions.shape == (36, 15, 3) and np.isfinite(j.positions).all()
    assert np.array_equal(j.extra["frames"], np.arange(36))
    assert len(list((out / "volumes" / "hull").glob("*.rle"))) == 36
    assert "frames/s" in text and "per frame" in text
    # the paper's per-frame report: layer 1 as joint frames, which give the joints back
    from hullmocap.skeleton.body import BodyDims
    from hullmocap.skeleton.two_layer import TwoLayerPose, forward_kinematics

    dims = BodyDims.load(out / "body.toml")
    x = j.extra
    assert x["layer1_rotations"].shape == (36, 7, 3, 3) and x["layer1_translations"].shape == (36, 7, 3)
    for f in (0, 20, 35):                            # the file alone replays the joints
        pose = TwoLayerPose(x["layer1_rotations"][f], x["layer1_translations"][f], x["layer1_lengths"][f],
                            x["layer1_phi"][f], x["layer1_rho"][f])
        np.testing.assert_allclose(forward_kinematics(pose, dims), j.positions[f], atol=1e-6)


@pytest.mark.slow
def test_run_is_accurate(results, capture):
    out, _ = results
    truth = np.load(capture / "truth" / "joints.npz")["positions"]
    err = np.linalg.norm(read_joints(out / "joints.npz").positions - truth, axis=-1)
    print(f"\nhullmocap run, wave 320x240: MPJPE {err.mean() * 1000:.1f} mm")
    assert err.mean() <= 0.040


@pytest.mark.slow
def test_config_toml_repeats_the_run_exactly(results, capture, tmp_path):
    out, _ = results
    cfg = RunConfig.load(out / "config.toml")
    assert cfg.init_frame == 0 and cfg.frames == (0, 36)
    again = tmp_path / "again"
    res = CliRunner().invoke(main, ["run", str(capture), str(again), "--config", str(out / "config.toml"),
                                    "--quiet"])
    assert res.exit_code == 0, res.output
    def bar(text):                              # the progress bar's label (CliRunner: no tty)
        return any(line.strip() == "frames" for line in text.splitlines())
    assert bar(results[1]) and not bar(res.output) and "results in" in res.output   # --quiet
    a, b = np.load(out / "joints.npz"), np.load(again / "joints.npz")
    assert all(np.array_equal(a[k], b[k]) for k in a.files)


@pytest.mark.slow
def test_frames_and_init_frame_found(capture, tmp_path):
    summary = run_capture(capture, tmp_path / "r", RunConfig(frames=(4, 20), volumes=False))
    assert (summary.first, summary.stop, summary.init_frame) == (4, 20, 4)
    assert not (tmp_path / "r" / "volumes").exists()
    with pytest.raises(ValueError, match=r"frames 30:50: outside"):
        run_capture(capture, tmp_path / "r2", RunConfig(frames=(30, 50)))
    with pytest.raises(ValueError, match="initialization pose"):      # wave is no longer the pose
        run_capture(capture, tmp_path / "r3", RunConfig(frames=(25, 36)))


@pytest.mark.slow
def test_existing_results_are_kept_when_a_run_fails(results, capture, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(results[0], out)
    before = (out / "joints.npz").read_bytes()
    res = CliRunner().invoke(main, ["run", str(capture), str(out)])
    assert res.exit_code != 0 and "already exists" in res.output

    def interrupt(done, total):
        if done == 10:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        run_capture(capture, out, RunConfig(), overwrite=True, progress=interrupt)
    assert (out / "joints.npz").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]      # no temporary left


def test_bad_capture_and_config_are_one_line_errors(tmp_path):
    res = CliRunner().invoke(main, ["run", str(tmp_path / "nope"), str(tmp_path / "out")])
    assert res.exit_code != 0 and "no such capture folder" in res.output
    bad = tmp_path / "c.toml"
    bad.write_text("[fit]\nmode = 'fast'\n")
    res = CliRunner().invoke(main, ["run", str(tmp_path), str(tmp_path / "out"), "--config", str(bad)])
    assert res.exit_code != 0 and "fit mode" in res.output
    bad.write_text("[fitt]\n")
    res = CliRunner().invoke(main, ["run", str(tmp_path), str(tmp_path / "out"), "--config", str(bad)])
    assert res.exit_code != 0 and "unknown tables" in res.output


@pytest.mark.slow
def test_eval_json_against_the_truth(results, capture):
    import json

    out, _ = results
    res = CliRunner().invoke(main, ["eval", str(out), str(capture), "--json"])
    assert res.exit_code == 0, res.output
    m = json.loads(res.output)
    with np.load(capture / "truth" / "joints.npz") as z:
        held = len(z["init_frames"])
        truth = z["positions"][held:]            # the run fits every frame; the hold is left out
    pos = read_joints(out / "joints.npz").positions[held:]
    err = np.linalg.norm(pos - truth, axis=-1) * 1000
    assert m["init_frames_left_out"] == held > 0 and m["frames"] == len(truth)
    assert m["mpjpe_mm"] == pytest.approx(err.mean())
    assert set(m["mpjpe_per_joint_mm"]) == set(m["model_floor_per_joint_mm"]) and len(m["mpjpe_per_joint_mm"]) == 15
    assert m["model_floor_mm"] < 5 and m["mode"] == "improved"
    acc = lambda e: np.linalg.norm(e[2:] - 2 * e[1:-1] + e[:-2], axis=-1)
    assert m["jitter_mm"] == pytest.approx(acc(pos - truth).mean() * 1000) and 0 < m["jitter_mm"] < 30
    assert m["features"]["median_3d_mm"] < 20 and m["features"]["median_2d_px"] < 3
    for cam, s in m["silhouette"].items():
        assert s["precision_outside_band"] > 0.99 and s["recall_outside_band"] > 0.99, cam
        assert 0.9 < s["precision"] <= 1 and 0.9 < s["recall"] <= 1
    assert 0.3 < m["hull_iou"]["median"] <= 1
    assert m["flexion_error_deg"]["median_where_bent_30"] < 10
    text = CliRunner().invoke(main, ["eval", str(out), str(capture)]).output
    assert "MPJPE" in text and "model floor" in text


@pytest.mark.slow
def test_eval_scores_truth_in_the_documented_layout_alone(results, capture, tmp_path):
    """Truth as another renderer or a marker system writes it (joints.npz with positions in
    its own joint order, names, the init hold as a count; later features.npz) scores the same
    as the generator's full truth; what needs the rest (the model floor, silhouettes, the
    hull, the knees' flexion) is left out."""
    import json

    out, _ = results
    full = json.loads(CliRunner().invoke(main, ["eval", str(out), str(capture), "--json"]).output)
    with np.load(capture / "truth" / "joints.npz") as z:
        positions, names, held = z["positions"], list(z["names"]), len(z["init_frames"])
    order = np.random.default_rng(0).permutation(len(names))
    minimal = tmp_path / "cap"
    (minimal / "truth").mkdir(parents=True)
    np.savez(minimal / "truth" / "joints.npz", positions=positions[:, order],
             names=np.array(names)[order], init_frames=np.int64(held), fps=np.float64(24))
    res = CliRunner().invoke(main, ["eval", str(out), str(minimal), "--json"])
    assert res.exit_code == 0, res.output
    m = json.loads(res.output)
    assert m["mpjpe_mm"] == pytest.approx(full["mpjpe_mm"]) and m["frames"] == full["frames"]
    assert m["mpjpe_per_joint_mm"] == pytest.approx(full["mpjpe_per_joint_mm"])
    assert m["jitter_mm"] == pytest.approx(full["jitter_mm"]) and m["init_frames_left_out"] == held
    assert not {"model_floor_mm", "silhouette", "hull_iou", "features"} & set(m)
    per_limb = m["flexion_error_deg"]["per_limb_median"]
    assert np.isnan(per_limb["l_leg"]) and np.isnan(per_limb["r_leg"])
    for arm in ("l_arm", "r_arm"):                # the hand lies on the forearm's line here
        assert per_limb[arm] == pytest.approx(full["flexion_error_deg"]["per_limb_median"][arm], abs=1.0)
    text = CliRunner().invoke(main, ["eval", str(out), str(minimal)]).output
    assert "init hold left out" in text and "elbows only" in text and "model floor" not in text
    shutil.copy(capture / "truth" / "features.npz", minimal / "truth" / "features.npz")
    m = json.loads(CliRunner().invoke(main, ["eval", str(out), str(minimal), "--json"]).output)
    assert m["features"] == full["features"]


def test_truth_that_is_not_as_documented_is_refused_naming_file_and_array(tmp_path):
    from hullmocap.evaluation.truth import CaptureTruth
    from hullmocap.skeleton.joints import JOINT_NAMES

    path = tmp_path / "joints.npz"
    good = np.zeros((5, 15, 3))
    cases = [({"fps": 24.0}, "no 'positions'"),
             ({"positions": np.zeros((5, 14, 3))}, "no 'names'"),
             ({"positions": good, "names": np.array(JOINT_NAMES[:14] + ("nose",))}, "lacks the standard joints ['r_foot']"),
             ({"positions": good, "init_frames": np.int64(9)}, "'init_frames' reaches frames 0..8"),
             ({"positions": good, "init_frames": np.array([0.5])}, "expected an integer count"),
             ({"positions": good, "fps": -1.0}, "'fps' is -1.0")]
    for arrays, message in cases:
        np.savez(path, **arrays)
        with pytest.raises(ValueError, match=re.escape(message)) as exc:
            CaptureTruth.load(tmp_path)
        assert str(path) in str(exc.value)
    np.savez(path, positions=good, init_frames=np.array([1, 2]))
    t = CaptureTruth.load(tmp_path)
    assert list(t.init_frames) == [1, 2] and t.fps is None and t.dims is None and t.synth is None
    np.savez(path, positions=good, init_frames=np.int64(3))
    assert list(CaptureTruth.load(tmp_path).init_frames) == [0, 1, 2]
    with pytest.raises(FileNotFoundError, match="joints.npz"):
        CaptureTruth.load(tmp_path / "elsewhere")


@pytest.mark.slow
def test_eval_needs_a_synthetic_capture(results, tmp_path):
    out, _ = results
    res = CliRunner().invoke(main, ["eval", str(out), str(tmp_path)])
    assert res.exit_code != 0 and "no truth/ folder" in res.output


@pytest.mark.slow
def test_eval_refuses_results_it_cannot_read_and_names_the_file(results, capture, tmp_path):
    out, _ = results
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    text = (bad / "config.toml").read_text()
    (bad / "config.toml").write_text(text.replace("[fit]\n", "[fit]\nsmoothness = 3\n", 1))
    res = CliRunner().invoke(main, ["eval", str(bad), str(capture)])
    assert res.exit_code != 0 and "config.toml" in res.output and "smoothness" in res.output, res.output
    (bad / "config.toml").write_text(text)
    with np.load(bad / "joints.npz") as f:
        arrays = dict(f)
    arrays["frames"] = arrays["frames"][:-3]                     # not one per fitted frame
    np.savez_compressed(bad / "joints.npz", **arrays)
    res = CliRunner().invoke(main, ["eval", str(bad), str(capture)])
    assert res.exit_code != 0 and "joints.npz" in res.output and "frames" in res.output, res.output


@pytest.mark.slow
def test_demo(tmp_path):
    res = CliRunner().invoke(main, ["demo", str(tmp_path / "demo"), "--frames", "24"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "demo" / "results" / "eval.json").is_file()
    assert (tmp_path / "demo" / "results" / "motion.bvh").is_file()
    assert "MPJPE" in res.output and "demo in" in res.output


@pytest.mark.slow
def test_fit_refits_from_the_saved_volumes(results, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(results[0], out)
    before = {k: v for k, v in np.load(out / "joints.npz").items()}
    res = CliRunner().invoke(main, ["fit", str(out)])          # same settings: same result
    assert res.exit_code == 0, res.output
    after = np.load(out / "joints.npz")
    assert all(np.array_equal(before[k], after[k]) for k in before)
    res = CliRunner().invoke(main, ["fit", str(out), "--mode", "paper"])
    assert res.exit_code == 0, res.output
    assert RunConfig.load(out / "config.toml").fit.mode == "paper"
    assert not np.array_equal(np.load(out / "joints.npz")["positions"], before["positions"])
    shutil.rmtree(out / "volumes")
    res = CliRunner().invoke(main, ["fit", str(out)])
    assert res.exit_code != 0 and "volumes/grid.toml" in res.output


def _files(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_fit_redraws_what_showed_the_previous_fit(results, capture, tmp_path):
    """A refit leaves no picture or score of the old fit: report.html is redrawn (overlays from
    the capture run.json names), eval.json re-scored; where the capture is gone, the report is
    redrawn without overlays and the overlay video and scores are removed."""
    import json

    from hullmocap.evaluation.evaluate import evaluate_results

    out = tmp_path / "out"
    shutil.copytree(results[0], out)
    assert json.loads((out / "run.json").read_text())["capture"] == str(capture.resolve())
    (out / "eval.json").write_text(json.dumps(evaluate_results(out, capture)))
    before = _files(out)
    assert (out / "overlay.mp4").is_file() and (out / "report.html").is_file()
    res = CliRunner().invoke(main, ["fit", str(out), "--mode", "paper"])
    assert res.exit_code == 0, res.output
    assert "report.html in a browser" in res.output and "note:" not in res.output
    after = _files(out)
    for name in ("report.html", "overlay.mp4", "pictures/limb_angles.png", "eval.json"):
        assert after[Path(name)] != before[Path(name)], name
    assert json.loads((out / "eval.json").read_text()) == evaluate_results(out, capture)
    run_before, run_after = json.loads(before[Path("run.json")]), json.loads(after[Path("run.json")])
    assert run_after["seconds"] == run_before["seconds"]            # the run's own, as measured
    assert run_after["refit"]["fit_mode"] == "paper" and run_after["refit"]["fit_seconds"] > 0
    assert "fit again by hullmocap fit (paper mode)" in (out / "report.html").read_text()
    # the capture gone: no overlays, no scores, said
    meta = json.loads((out / "run.json").read_text())
    (out / "run.json").write_text(json.dumps({**meta, "capture": str(tmp_path / "moved")}))
    res = CliRunner().invoke(main, ["fit", str(out), "--mode", "improved"])
    assert res.exit_code == 0, res.output
    assert "redrawn without overlays" in res.output and "overlay.mp4 removed" in res.output
    assert "eval.json removed" in res.output
    assert (out / "report.html").is_file() and not (out / "overlay.mp4").exists()
    assert not (out / "eval.json").exists() and not list((out / "pictures").glob("overlay_*"))
    res = CliRunner().invoke(main, ["fit", str(out), "--no-report"])
    assert res.exit_code == 0, res.output
    assert "report.html removed" in res.output and not (out / "report.html").exists()
    assert not (out / "pictures").exists()
    res = CliRunner().invoke(main, ["fit", str(out), "--capture", str(tmp_path)])
    assert res.exit_code != 0 and "no capture.toml" in res.output


@pytest.mark.slow
def test_an_interrupted_fit_leaves_the_results_as_they_were(results, tmp_path, monkeypatch):
    import hullmocap.pipeline.offline as runner

    out = tmp_path / "out"
    shutil.copytree(results[0], out)
    before = _files(out)

    def half_written(folder, fits, dims, fps, extra=None):      # joints.npz, then Ctrl-C
        (Path(folder) / "joints.npz").write_bytes(b"half")
        raise KeyboardInterrupt
    monkeypatch.setattr(runner, "write_results", half_written)
    with pytest.raises(KeyboardInterrupt):
        runner.refit(out, RunConfig().fit)
    assert _files(out) == before
    assert not list(out.glob(".refit.*"))


@pytest.mark.slow
def test_check_says_what_to_fix(capture, tmp_path):
    res = CliRunner().invoke(main, ["check", str(capture)])
    assert res.exit_code == 0, res.output
    assert "initialization pose found at frame 0" in res.output and "ready for hullmocap run" in res.output
    res = CliRunner().invoke(main, ["check", str(tmp_path / "nope")])
    assert res.exit_code == 1 and "no such capture folder" in res.output
    broken = tmp_path / "broken"
    shutil.copytree(capture, broken, ignore=shutil.ignore_patterns("truth"))
    for png in sorted((broken / "videos" / "cam2").glob("*.png"))[-3:]:
        png.unlink()                                              # cam2 three frames short
    res = CliRunner().invoke(main, ["check", str(broken)])
    assert res.exit_code == 1 and "frame counts differ" in res.output and "cam2: 33" in res.output


def test_check_warns_of_cameras_on_one_axis(tmp_path):
    from hullmocap.capture.check import check_capture

    path = tmp_path / "ring"
    generate_capture(path, SynthConfig(motion="init", frames=3, init_frames=3, size=(160, 120),
                                       camera_layout="ring"))
    warnings = [f.message for f in check_capture(path) if f.level == "warning"]
    assert any("nearly the same axis" in w for w in warnings), warnings


def _interrupt_at(frame):
    def progress(done, total):
        if done == frame:
            raise KeyboardInterrupt
    return progress


def _same_results(a, b):
    ja, jb = np.load(a / "joints.npz"), np.load(b / "joints.npz")
    assert ja.files == jb.files and all(np.array_equal(ja[k], jb[k]) for k in ja.files)
    fa, fb = np.load(a / "features.npz"), np.load(b / "features.npz")
    assert fa.files == fb.files
    assert all(np.array_equal(fa[k], fb[k], equal_nan=fa[k].dtype.kind == "f") for k in fa.files)
    assert (a / "body.toml").read_text() == (b / "body.toml").read_text()


@pytest.mark.slow
def test_resume_after_an_interruption_gives_the_same_results(results, capture, tmp_path):
    out = tmp_path / "resumed"
    config = RunConfig(checkpoint_every=10)
    with pytest.raises(KeyboardInterrupt):
        run_capture(capture, out, config, progress=_interrupt_at(25))
    partial = tmp_path / ".resumed.partial"
    assert (partial / "checkpoint.toml").is_file() and not out.exists()
    # the results so far in one chunk per checkpoint, the stages' state in the last state file
    assert sorted(p.name for p in partial.glob("checkpoint*")) == [
        "checkpoint-results-00000.npz", "checkpoint-results-00001.npz", "checkpoint-state-00001.npz",
        "checkpoint.toml"]
    seen = []
    run_capture(capture, out, config, resume=True, progress=lambda d, t: seen.append(d))
    assert seen[0] == 21                      # continued after the checkpoint at 20 frames
    assert not partial.exists() and not list(out.glob("checkpoint*"))
    _same_results(results[0], out)


@pytest.mark.slow
def test_resume_from_a_checkpoint_while_the_body_frames_are_held(results, capture, tmp_path):
    """A checkpoint every 3 frames: the first is taken while the init frames are held back for
    the body (no fitter yet), resumed from after 3 frames; the same results."""
    out = tmp_path / "resumed"
    config = RunConfig(checkpoint_every=3)
    with pytest.raises(KeyboardInterrupt):
        run_capture(capture, out, config, progress=_interrupt_at(5))
    seen = []
    run_capture(capture, out, config, resume=True, progress=lambda d, t: seen.append(d))
    assert seen[0] == 4
    _same_results(results[0], out)


class _WritesAFileWhenUnpickled:
    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return open, (self.path, "w")


def test_an_old_pickle_checkpoint_is_refused_unopened(capture, tmp_path):
    """A ``checkpoint.pkl`` (hullmocap before checkpoint_format 1) is never unpickled: --resume
    refuses it, naming the folder and saying to run again without --resume, and leaves it."""
    import pickle

    from hullmocap.pipeline.checkpoint import CheckpointError

    partial = tmp_path / ".out.partial"
    partial.mkdir()
    marker = tmp_path / "unpickled"
    (partial / "checkpoint.pkl").write_bytes(pickle.dumps(_WritesAFileWhenUnpickled(marker)))
    with pytest.raises(CheckpointError, match="without --resume") as exc:
        run_capture(capture, tmp_path / "out", RunConfig(), resume=True)
    assert str(partial) in str(exc.value) and "checkpoint.pkl" in str(exc.value)
    res = CliRunner().invoke(main, ["run", str(capture), str(tmp_path / "out"), "--resume"])
    assert res.exit_code != 0 and "without --resume" in res.output, res.output
    assert not marker.exists() and (partial / "checkpoint.pkl").is_file()
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_a_checkpoint_names_no_module_and_resumes_after_the_code_moves(results, capture, tmp_path):
    """The checkpoint files are data only (TOML and npz, no pickle, no module or class names):
    a checkpoint resumes after every class it holds the state or the settings of has moved to
    another module under another name (where a pickle no longer loads), to the same results. A
    checkpoint of a newer checkpoint_format is refused."""
    import pickle
    import zipfile

    from hullmocap.camera.model import Camera, Rig
    from hullmocap.fit.fitter import FitConfig, FitState, FrameFit, SkeletonFitter
    from hullmocap.fit.hull_feet import HullFeet, HullFeetSettings
    from hullmocap.fit.smoothing import OneEuroFilter
    from hullmocap.hull.grid import VoxelGrid
    from hullmocap.pipeline.checkpoint import CheckpointError
    from hullmocap.pipeline.frame import FramePipeline
    from hullmocap.silhouette.model import BackgroundModel, SilhouetteConfig
    from hullmocap.skeleton.body import BodyDims
    from hullmocap.tracking.config import InitPoseConfig, TrackingConfig
    from hullmocap.tracking.reference import ReferenceTracker
    from hullmocap.tracking.start import InitPoseRecovery
    from hullmocap.tracking.state import Track, TrackerState
    from hullmocap.tracking.tracker import FeatureTracker, FrameFeatures

    out = tmp_path / "resumed"
    config = RunConfig(checkpoint_every=10)
    with pytest.raises(KeyboardInterrupt):
        run_capture(capture, out, config, progress=_interrupt_at(25))
    partial = tmp_path / ".resumed.partial"
    classes = [FramePipeline, FeatureTracker, ReferenceTracker, TrackerState, Track, FrameFeatures,
               InitPoseRecovery, SkeletonFitter, FitState, FrameFit, HullFeet, HullFeetSettings,
               OneEuroFilter, BackgroundModel, BodyDims, Rig, Camera, VoxelGrid,
               RunConfig, SilhouetteConfig, TrackingConfig, InitPoseConfig, FitConfig]
    text = (partial / "checkpoint.toml").read_text()
    for path in sorted(partial.glob("checkpoint*")):
        data = path.read_bytes()
        assert not data.startswith(b"\x80"), f"{path.name} is a pickle"
        if path.suffix == ".npz":
            assert zipfile.is_zipfile(path)
            with np.load(path, allow_pickle=False) as npz:
                assert all(npz[k].dtype != object for k in npz.files)
                text += " ".join(npz.files)
    for word in ["hullmocap.", "pickle"] + [c.__name__ for c in classes]:
        assert word not in text, word
    # a newer format is refused, naming it
    toml = partial / "checkpoint.toml"
    original = toml.read_text()
    toml.write_text(original.replace("checkpoint_format = 1", "checkpoint_format = 2"))
    with pytest.raises(CheckpointError, match="checkpoint_format 2.*without --resume"):
        run_capture(capture, out, config, resume=True)
    toml.write_text(original)
    # every class moves to another module under another name: a pickle of them no longer loads
    names = [(cls, cls.__module__, cls.__qualname__) for cls in classes]
    seen = []
    try:
        for cls in classes:
            cls.__module__, cls.__qualname__ = "hullmocap_moved.elsewhere", "Renamed" + cls.__name__
        with pytest.raises((pickle.PicklingError, AttributeError, ModuleNotFoundError)):
            pickle.loads(pickle.dumps(FitState(*[np.zeros(3)] * 4)))
        run_capture(capture, out, config, resume=True, progress=lambda d, t: seen.append(d))
    finally:
        for cls, module, qualname in names:
            cls.__module__, cls.__qualname__ = module, qualname
    assert seen[0] == 21
    _same_results(results[0], out)


@pytest.mark.slow
def test_memory_stays_flat_over_a_long_capture(capture):
    """Frames are streamed: over 80 frames (the capture's frames fed again and again) the
    memory the pipeline holds grows by its per-frame results only (a few KB per frame), not by
    images, masks or hulls."""
    import tracemalloc

    from hullmocap.capture.folder import Capture
    from hullmocap.pipeline.frame import FramePipeline
    from hullmocap.pipeline.offline import capture_grid

    with Capture.open(capture) as cap:
        frames = [images for _, images in cap.frames()]
        pipe = FramePipeline(cap.rig, [cap.background_frames(c, 10) for c in cap.camera_names],
                             capture_grid(cap), cap.front_cameras)
    for images in frames:  # a whole pass first: every compiled part is compiled before measuring
        pipe.push(images)
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    for i in range(70):
        pipe.push(frames[i % len(frames)])
    grown = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    print(f"\nmemory held after 70 more frames: {grown / 1e3:.0f} KB ({grown / 70 / 1e3:.1f} KB per frame)")
    assert grown / 70 < 20e3


@pytest.mark.slow
def test_partial_hulls_of_camera_pairs_equal_one_carve(results, capture, tmp_path):
    """hull_groups "pairs" (the default: a partial hull per camera pair, RLE-encoded and
    intersected, as the paper's camera PCs do) gives the same hulls as one carve of all."""
    out, _ = results
    assert RunConfig.load(out / "config.toml").hull_groups == "pairs"
    other = tmp_path / "all"
    run_capture(capture, other, RunConfig(hull_groups="all", report=False))
    for k in (0, 17, 35):
        name = f"volumes/hull/{k:06d}.rle"
        assert (out / name).read_bytes() == (other / name).read_bytes()
    a, b = np.load(out / "joints.npz"), np.load(other / "joints.npz")
    assert np.array_equal(a["positions"], b["positions"])
    with pytest.raises(ValueError, match="every camera"):
        run_capture(capture, tmp_path / "bad", RunConfig(hull_groups=[["cam0", "cam1"]]))
