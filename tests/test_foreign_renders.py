"""The pipeline on captures an independent renderer made (``../shared/data/foreign_renders``,
its README): their truth read as documented, and the end-to-end targets where they are met
(docs/fitting.md, "Captures another renderer made")."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import shared_path
from hullmocap.evaluation.evaluate import evaluate_results
from hullmocap.evaluation.truth import CaptureTruth
from hullmocap.pipeline.config import RunConfig
from hullmocap.pipeline.offline import run_capture

CAPTURES = ("walk01", "cmu_12_01_walk", "cmu_131_01", "mocapbank")
#: improved mode's target on every capture, mm
EACH_MM = 45.0


@pytest.mark.parametrize("name", CAPTURES)
def test_their_truth_is_read_in_the_documented_layout(name):
    truth = CaptureTruth.load(shared_path("foreign_renders", name, "truth"))
    assert list(truth.init_frames) == list(range(12))          # a count in their joints.npz
    assert min(abs(truth.fps - f) for f in (15, 24, 30)) < 0.01 and truth.features is not None
    assert truth.masks is None and truth.dims is None and truth.synth is None
    assert truth.positions.shape[1:] == (15, 3) and np.isfinite(truth.positions).all()
    assert 1.4 < truth.positions[0, 0, 2] < 1.9                 # the head's height, metres


@pytest.mark.parametrize("name", CAPTURES)
def test_the_init_pose_is_found_in_the_hold(name):
    """The paper's pose (legs next to each other), held for frames 0..11: a hold found inside
    it (its hold_frames frames all in the held ones)."""
    from hullmocap.capture.folder import Capture
    from hullmocap.silhouette.model import fit_rig
    from hullmocap.tracking.config import TrackingConfig
    from hullmocap.tracking.start import find_init_frame

    capture = Capture.open(shared_path("foreign_renders", name))
    models = fit_rig(capture.rig, [capture.background_frames(c, 30) for c in capture.camera_names])
    hold = TrackingConfig().init.hold_frames
    assert find_init_frame(capture, models, 0, capture.n_frames, 40) + hold <= 12


def test_a_forced_init_frame_outside_the_hold_is_doubted():
    from hullmocap.capture.folder import Capture
    from hullmocap.silhouette.model import fit_rig
    from hullmocap.tracking.start import init_pose_doubts

    capture = Capture.open(shared_path("foreign_renders", "mocapbank"))
    models = fit_rig(capture.rig, [capture.background_frames(c, 30) for c in capture.camera_names])
    assert init_pose_doubts(capture, models, 5) == []
    moving = init_pose_doubts(capture, models, 16)          # the arms coming down
    assert len(moving) == 1 and moving[0].startswith("init frame 16: the pose is not held")


@pytest.mark.slow
def test_walk01_end_to_end_within_the_target(tmp_path):
    """walk01 (5 cameras): the init pose found in the hold and improved mode within 45 mm."""
    capture = shared_path("foreign_renders", "walk01")
    summary = run_capture(capture, tmp_path / "out", RunConfig(volumes=False, report=False))
    assert summary.init_frame < 12
    m = evaluate_results(tmp_path / "out", capture)
    assert m["init_frames_left_out"] == 12 - summary.init_frame
    print(f"walk01 improved: {m['mpjpe_mm']:.1f} mm (target {EACH_MM})")
    assert m["mpjpe_mm"] <= EACH_MM
