"""Temporal synchronization (hullmocap.capture.sync, `hullmocap sync`) on unsynchronized copies of
synthetic captures: each camera's image sequence is cut from a synchronized capture at a known
start, so its offset is known exactly."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hullmocap.capture.folder import Capture
from hullmocap.capture.sync import (
    LOW_CONFIDENCE,
    SyncConfig,
    _frame_loss,
    _periodicity,
    estimate_offsets,
    motion_energy,
    ncc_curve,
    open_for_sync,
    peak_margin,
    write_offsets,
)
from hullmocap.cli.main import main
from hullmocap.fileio import read_toml, write_toml
from hullmocap.synth.unsync import unsynced_copy

FRAMES = 120          # frames of each synchronized capture
REF_START = 30        # the reference camera's video starts at this frame of it (90 frames)
CAMS = ("cam0", "cam1", "cam2", "cam3")


@pytest.fixture(scope="session")
def synced(tmp_path_factory, bvh_dir):
    """``synced(motion)``: a synchronized 4-camera 160x120 capture of FRAMES frames (one per
    motion and session)."""
    from hullmocap.synth.config import SynthConfig
    from hullmocap.synth.generate import generate_capture

    root, made = tmp_path_factory.mktemp("sync"), {}

    def get(motion: str) -> Path:
        if motion not in made:
            name = Path(motion).stem
            source = str(bvh_dir / motion) if motion.endswith(".bvh") else motion
            frames = 70 if motion == "init" else FRAMES
            generate_capture(root / name, SynthConfig(
                motion=source, frames=frames, cameras=4, size=(160, 120), background_frames=10,
                camera_layout="ring"))   # the layout docs/sync.md's figures were measured with
            made[motion] = root / name
        return made[motion]

    return get


def unsynced(base: Path, out: Path, offsets: dict[str, int], lengths: dict[str, int],
             ref_start: int = REF_START) -> Path:
    """A copy of capture ``base`` in which camera c's offset is exactly ``offsets[c]``
    (:func:`hullmocap.synth.unsync.unsynced_copy`)."""
    return unsynced_copy(base, out, offsets, lengths, ref_start)


# ---- the parts ------------------------------------------------------------------------------


def test_motion_energy_counts_changed_pixels_over_the_gap():
    masks = [np.zeros((10, 10), bool) for _ in range(6)]
    for j, m in enumerate(masks):
        m[2:8, 2:4 + j] = True                                   # a bar growing by a column
    e, area = motion_energy(iter(masks), gap=2)
    assert area == np.median([12, 18, 24, 30, 36, 42])
    assert np.isnan(e[:2]).all()
    np.testing.assert_allclose(e[2:], 12 / area)                  # two columns of 6 pixels
    e, area = motion_energy(iter([np.zeros((4, 4), bool)] * 5))
    assert area == 0.0 and np.isnan(e).all()
    with pytest.raises(ValueError, match="gap"):
        motion_energy([], gap=0)


def test_ncc_peaks_at_the_offset_difference():
    rng = np.random.default_rng(1)
    a = rng.normal(size=200)
    b = np.roll(a, 7)                 # b[k + 7] = a[k]: offset_b - offset_a = 7
    lags = np.arange(-20, 21)
    r = ncc_curve(a, b, lags, min_overlap=30)
    i, peak, margin = peak_margin(r)
    assert lags[i] == 7 and peak == pytest.approx(1.0) and margin > 0.5
    assert np.isnan(ncc_curve(a[:20], b[:20], lags, min_overlap=30)).all()


def test_periodicity_of_a_repeating_signal():
    t = np.arange(150)
    p, lag = _periodicity(np.sin(2 * np.pi * t / 21), 60, 30)
    assert p > 0.99 and lag == 21
    p, _ = _periodicity(np.random.default_rng(0).normal(size=150), 60, 30)
    assert p < 0.5


def test_frame_loss_is_capped_but_keeps_ranking_past_the_cap():
    cfg = SyncConfig()
    f = np.array([0.0, 0.0005, 0.00125, 0.002, 0.01, 0.05, 0.1, 0.5])
    loss = np.array([_frame_loss(v, cfg) for v in f])
    np.testing.assert_allclose(loss[:4], [0, 0, 0.5, 1.0])
    assert np.all(np.diff(loss[3:7]) > 0) and loss[6] == pytest.approx(1 + cfg.tail)
    assert loss[-1] == loss[-2]                      # the tail ends at tail_span x error_cap
    assert _frame_loss(0.5, SyncConfig(tail=0.0)) == 1.0


# ---- accuracy -------------------------------------------------------------------------------


@pytest.mark.parametrize("motion, offsets, lengths, confident", [
    # reach is slow: the silhouettes pin some cameras' frame only with the motion energy's
    # help, so its confidence may be low although the offsets are exact (docs/sync.md)
    ("reach", {"cam0": 0, "cam1": 30, "cam2": -30, "cam3": 13},
     {"cam0": 90, "cam1": 100, "cam2": 60, "cam3": 95}, False),
    ("cmu_131_01.bvh", {"cam0": 0, "cam1": -23, "cam2": 17, "cam3": 5},
     {"cam0": 90, "cam1": 67, "cam2": 103, "cam3": 85}, True),
])
@pytest.mark.slow
def test_offsets_recovered_exactly_on_motions_that_do_not_repeat(synced, tmp_path, motion,
                                                                 offsets, lengths, confident):
    copy = unsynced(synced(motion), tmp_path / "copy", offsets, lengths)
    with pytest.raises(ValueError, match="frame counts differ"):
        Capture.open(copy)                          # unsynchronized: the loader refuses
    result = estimate_offsets(copy)
    assert result.refined and result.reference == "cam0"
    assert result.n_frames == lengths
    assert result.offsets == offsets
    assert result.peak_confidence == pytest.approx(dict.fromkeys(CAMS, 1.0), abs=0.05)
    if confident:
        assert result.low_confidence == [], result.confidence


#: per repeating motion, the cameras whose offsets the silhouettes may leave unsure: wave's cam1
#: and cam3 (each a frame off, at confidence 0.00-0.01), every camera of step (its confidence
#: capped by the walk's repetition); every other camera's offset must be exact and confident
UNSURE = {"wave": ("cam1", "cam3"), "step": ("cam1", "cam2", "cam3")}


@pytest.mark.parametrize("motion", ["wave", "step"])
@pytest.mark.slow
def test_repeating_motions_right_or_flagged_unsure(synced, tmp_path, monkeypatch, motion):
    """Each camera's offset is exact and confident, or (the cameras of ``UNSURE`` only) the
    outcome is "unsure" and says so: low confidence, ``LOW`` in ``hullmocap sync``'s table, and
    ``--write`` refuses to write anything."""
    from hullmocap.capture import sync

    offsets = {"cam0": 0, "cam1": 21, "cam2": -12, "cam3": 8}
    lengths = {"cam0": 90, "cam1": 99, "cam2": 78, "cam3": 90}
    copy = unsynced(synced(motion), tmp_path / "copy", offsets, lengths)
    results, estimate = [], sync.estimate_offsets

    def kept(*args, **kwargs):                    # the command's own result, kept for the test
        results.append(estimate(*args, **kwargs))
        return results[-1]

    monkeypatch.setattr(sync, "estimate_offsets", kept)
    before = (copy / "capture.toml").read_bytes()
    run = CliRunner().invoke(main, ["sync", str(copy), "--write"])
    (result,) = results
    table = {line.split()[0]: line for line in run.stdout.splitlines() if line.startswith("cam")}
    for cam in CAMS[1:]:
        if cam in UNSURE[motion] and cam in result.low_confidence:
            assert table[cam].endswith("LOW"), table[cam]          # unsure, and said so
        else:
            assert result.offsets[cam] == offsets[cam] and cam not in result.low_confidence, \
                (cam, result.offsets, result.confidence)
            assert not table[cam].endswith("LOW"), table[cam]
    if result.low_confidence:                     # an unsure offset is never written
        assert run.exit_code == 1 and "offsets not written: low confidence" in run.output
        assert (copy / "capture.toml").read_bytes() == before
    else:
        assert run.exit_code == 0 and result.offsets == offsets
    if motion == "step":                             # walking in place repeats every 1.4 s
        assert result.periodicity["cam0"] > 0.9 and abs(result.period["cam0"] - 42) <= 1
        assert result.low_confidence == list(CAMS[1:]), result.confidence
        assert any("repeats" in n for n in result.notes)


@pytest.mark.slow
def test_static_person_gives_low_confidence_and_is_not_written(synced, tmp_path):
    offsets = {"cam0": 0, "cam1": 7, "cam2": -5, "cam3": 0}
    lengths = {"cam0": 40, "cam1": 40, "cam2": 45, "cam3": 40}
    copy = unsynced(synced("init"), tmp_path / "copy", offsets, lengths, ref_start=20)
    result = estimate_offsets(copy, max_lag=10)
    assert result.low_confidence == list(CAMS[1:]), result.confidence
    assert any("almost no motion" in n for n in result.notes)
    before = (copy / "capture.toml").read_bytes()
    run = CliRunner().invoke(main, ["sync", str(copy), "--max-lag", "10", "--write"])
    assert run.exit_code == 1
    assert "LOW" in run.stdout and "offsets not written: low confidence" in run.output
    assert (copy / "capture.toml").read_bytes() == before


@pytest.mark.slow
def test_without_calibration_motion_energy_alone(synced, tmp_path):
    offsets = {"cam0": 0, "cam1": 30, "cam2": -30, "cam3": 13}
    lengths = {"cam0": 90, "cam1": 100, "cam2": 60, "cam3": 95}
    copy = unsynced(synced("reach"), tmp_path / "copy", offsets, lengths)
    (copy / "calibration.toml").unlink()             # names then come from videos/
    result = estimate_offsets(copy)
    assert not result.refined and result.cameras == CAMS
    assert any("no calibration.toml" in n for n in result.notes)
    assert all(abs(result.offsets[c] - offsets[c]) <= 2 for c in CAMS), result.offsets


# ---- writing capture.toml -------------------------------------------------------------------


@pytest.mark.slow
def test_cli_write_then_capture_open_lines_the_frames_up(synced, tmp_path):
    base = synced("cmu_131_01.bvh")
    offsets = {"cam0": 0, "cam1": 12, "cam2": -26, "cam3": -8}
    lengths = {"cam0": 90, "cam1": 100, "cam2": 64, "cam3": 82}
    copy = unsynced(base, tmp_path / "copy", offsets, lengths)
    settings = read_toml(copy / "capture.toml")
    settings["fps"] = 25.0
    settings["volume"]["voxels"] = 48
    settings["notes"] = {"session": "A"}             # a key this version does not know
    write_toml(copy / "capture.toml", settings)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)    # the unknown [notes] key
        run = CliRunner().invoke(main, ["sync", str(copy), "--write"])
    assert run.exit_code == 0, run.output
    assert "wrote [sync] offsets" in run.stdout
    for cam in CAMS[1:]:
        assert f"{cam:<12} {offsets[cam]:>+6d}" in run.stdout

    written = read_toml(copy / "capture.toml")
    assert written["sync"]["offsets"] == offsets
    assert written["fps"] == 25.0 and written["volume"]["voxels"] == 48
    assert written["notes"] == {"session": "A"}
    assert written["front_cameras"] == settings["front_cameras"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)    # the unknown [notes] key
        synced_copy, original = Capture.open(copy), Capture.open(base)
    first, stop = synced_copy.frame_range
    assert (first, stop) == (26, min(lengths[c] - offsets[c] for c in CAMS)) == (26, 88)
    for k in (first, (first + stop) // 2, stop - 1):
        for got, want in zip(synced_copy.frame(k), original.frame(REF_START + k)):
            np.testing.assert_array_equal(got, want)


def test_write_offsets_checks_cameras_and_leaves_the_file(synced, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(synced("reach"), copy, ignore=shutil.ignore_patterns("truth"))
    before = (copy / "capture.toml").read_bytes()
    with pytest.raises(ValueError, match="unknown cameras"):
        write_offsets(copy, {"cam0": 0, "camX": 3})
    with pytest.raises(ValueError, match="integer frames"):
        write_offsets(copy, {"cam1": 1.5})
    assert (copy / "capture.toml").read_bytes() == before
    (copy / "capture.toml").unlink()
    path = write_offsets(copy, {"cam1": -2})         # created when absent
    assert read_toml(path) == {"sync": {"offsets": {"cam1": -2}}}
    assert Capture.open(copy).frame_range == (2, FRAMES)


# ---- bad input ------------------------------------------------------------------------------


def test_max_lag_longer_than_the_videos(synced, tmp_path):
    offsets = {"cam0": 0, "cam1": 5, "cam2": -5, "cam3": 0}
    lengths = {"cam0": 70, "cam1": 60, "cam2": 70, "cam3": 70}
    copy = unsynced(synced("reach"), tmp_path / "copy", offsets, lengths)
    with pytest.raises(ValueError, match=r"max_lag 45 is too large .*cam1: 60.*max_lag <= 30"):
        estimate_offsets(copy, max_lag=45)
    run = CliRunner().invoke(main, ["sync", str(copy), "--max-lag", "45"])
    assert run.exit_code == 1 and "max_lag 45 is too large" in run.output
    assert "Traceback" not in run.output
    for bad, match in ((dict(max_lag=-1), "max_lag"), (dict(frames=0), "frames"),
                       (dict(frames=(50, 20)), "frames"),
                       (dict(frames=(100, 120)), "past the end")):
        with pytest.raises(ValueError, match=match):
            estimate_offsets(copy, **bad)


def test_unsynchronized_folder_problems_are_named(synced, tmp_path):
    offsets = {"cam0": 0, "cam1": 5, "cam2": -5, "cam3": 0}
    lengths = {"cam0": 70, "cam1": 60, "cam2": 70, "cam3": 70}
    copy = unsynced(synced("reach"), tmp_path / "copy", offsets, lengths)
    src = open_for_sync(copy)                        # unlike Capture.open: counts may differ
    assert {c: v.n_frames for c, v in src.videos.items()} == lengths
    src.close()
    shutil.rmtree(copy / "background" / "cam2")
    with pytest.raises(FileNotFoundError, match="camera cam2"):
        estimate_offsets(copy)
    run = CliRunner().invoke(main, ["sync", str(copy)])
    assert run.exit_code == 1 and "camera cam2" in run.output and "Traceback" not in run.output
    with pytest.raises(FileNotFoundError, match="no such capture folder"):
        estimate_offsets(tmp_path / "nowhere")


def test_config_is_checked():
    for bad in (dict(gap=0), dict(min_overlap=2.5), dict(error_floor=0.01, error_cap=0.005),
                dict(refine="yes"), dict(low_confidence=2), dict(bootstrap=1), dict(tail=2),
                dict(tail_span=1), dict(period_moves=-0.5)):
        with pytest.raises(ValueError, match="sync"):
            SyncConfig(**bad)
    assert SyncConfig().low_confidence == LOW_CONFIDENCE
