"""Limb thickness and hip width measured in the initialization frames' silhouettes
(hullmocap.skeleton.body_measure, through estimate_body and the pipeline) against the synthetic truth,
on people whose proportions are not the default body's (whose scaled defaults would be exact)."""

from __future__ import annotations

import numpy as np
import pytest

from hullmocap.hull.carve import HullCarver
from hullmocap.pipeline.frame import process_frames
from hullmocap.silhouette.model import fit_rig, segment_frame
from hullmocap.skeleton.body_estimate import estimate_body
from hullmocap.synth.fitdata import capture_grid

BODIES = {
    "thick limbs, wide hips": {"radii": {"upper_arm": 0.065, "forearm": 0.05, "thigh": 0.09, "shank": 0.065},
                               "segments": {"pelvis_hip": 0.11}},
    "thin thighs, narrow hips": {"radii": {"thigh": 0.065}, "segments": {"pelvis_hip": 0.075}},
}
LIMBS = ("upper_arm", "forearm", "thigh", "shank")


@pytest.fixture(scope="session")
def init_pose_captures():
    """Per body: (capture of the held init pose, 12 frames 320x240 4 cameras, its silhouettes)."""
    from hullmocap.synth.config import SynthConfig
    from hullmocap.synth.inmemory import RenderedCapture

    out = {}
    for name, body in BODIES.items():
        rec = RenderedCapture(SynthConfig(motion="wave", frames=12, size=(320, 240), camera_layout="axes",
                                          body=body), 12)
        models = fit_rig(rec.rig, rec.backgrounds)
        out[name] = (rec, [segment_frame(models, images) for images in rec.images])
    return out


@pytest.mark.parametrize("name", sorted(BODIES))
def test_limb_radii_and_hip_width_are_measured_in_the_silhouettes(init_pose_captures, name):
    rec, masks = init_pose_captures[name]
    truth = rec.scene.dims
    grid = capture_grid(rec.config)
    features = truth_features(rec, 3)
    hull = HullCarver(rec.rig, grid).carve(masks[3])
    scaled = estimate_body(features, hull, grid)
    measured = estimate_body(features, hull, grid, rec.rig, masks[1:6])
    for limb in LIMBS:
        t, m, s = (getattr(d.radii, limb) for d in (truth, measured, scaled))
        print(f"\n{name}: {limb} radius truth {t * 1000:.1f} mm, measured {m * 1000:.1f}, scaled default {s * 1000:.1f}")
        assert abs(m - t) <= 0.006, limb
    t, m, s = truth.segments.pelvis_hip, measured.segments.pelvis_hip, scaled.segments.pelvis_hip
    print(f"{name}: pelvis_hip truth {t * 1000:.1f} mm, measured {m * 1000:.1f}, scaled default {s * 1000:.1f}")
    assert abs(m - t) <= 0.008 and abs(m - t) < abs(s - t)
    for limb in LIMBS:                        # where the person is not the default, the measure is nearer
        t, m, s = (getattr(d.radii, limb) for d in (truth, measured, scaled))
        if abs(s - t) > 0.005:
            assert abs(m - t) < 0.6 * abs(s - t), limb
    # the hull and the features alone cannot tell: the defaults stay
    assert scaled.radii.thigh == pytest.approx(0.075 * truth.height / 1.745, rel=0.02)


def test_the_pipeline_measures_the_body_it_estimates(init_pose_captures):
    rec, _ = init_pose_captures["thick limbs, wide hips"]
    res = process_frames(rec.rig, rec.backgrounds, (rec.images[i] for i in range(len(rec.images))),
                         capture_grid(rec.config), ("cam0", "cam1"))
    truth = rec.scene.dims
    for limb in LIMBS:
        assert abs(getattr(res.dims.radii, limb) - getattr(truth.radii, limb)) <= 0.006, limb
    assert abs(res.dims.segments.pelvis_hip - truth.segments.pelvis_hip) <= 0.008


def truth_features(rec, k: int) -> np.ndarray:
    from hullmocap.skeleton.joints import FEATURE_JOINTS

    return rec.scene.joints[rec.frame_indices[k]][list(FEATURE_JOINTS)]


def test_one_frames_masks_of_cameras_of_different_sizes(init_pose_captures):
    """One frame's masks (not a list of frames), cameras of different image sizes: measured,
    no stacking of the masks into one array."""
    rec, masks = init_pose_captures["thick limbs, wide hips"]
    grid = capture_grid(rec.config)
    frame = [m if k else np.pad(m, ((0, 4), (0, 6))) for k, m in enumerate(masks[3])]     # cam0 larger
    dims = estimate_body(truth_features(rec, 3), HullCarver(rec.rig, grid).carve(masks[3]), grid, rec.rig, frame)
    assert abs(dims.radii.upper_arm - rec.scene.dims.radii.upper_arm) <= 0.006


def test_turning_parts_of_a_limb_folded_onto_its_root():
    from hullmocap.skeleton.sample_counts import turning_parts

    pts = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0]])
    along, perp, side = turning_parts(pts, np.zeros(3), np.zeros(3))
    assert np.all(np.isfinite(along)) and np.all(np.isfinite(perp)) and np.all(np.isfinite(side))
