"""Initialization by GVD decomposition and colour tracking of head, hands and feet, against the
truth of synthetic captures (4 cameras, 320x240, silhouettes from the background model)."""

from __future__ import annotations

import numpy as np
import pytest

from hullmocap.features import stack, start_tracking, track_sequence
from hullmocap.gvd import NotInitPose, check_init_pose, decompose, front_facing, person_left_in_image
from hullmocap.joints import FEATURE_JOINTS, FEATURE_NAMES
from hullmocap.silhouette import fit_rig, segment_frame
from hullmocap.synth.motions import MOTIONS
from hullmocap.tracking import TrackingConfig

SIZE = dict(size=(320, 240), cameras=4)


def centre_of(rec):
    return (np.array(rec.config.volume_min) + np.array(rec.config.volume_max)) / 2


def silhouettes(rec):
    models = fit_rig(rec.rig, rec.backgrounds)
    return [segment_frame(models, images) for images in rec.images]


def left_dirs(rec):
    c = centre_of(rec)
    facing = front_facing(rec.rig, ("cam0", "cam1"), c)
    return [person_left_in_image(rec.rig[i], c, facing) for i in (0, 1)]


def _check_regions(rec, masks, label):
    truth_uv = rec.rig.project(rec.scene.joints[0, list(FEATURE_JOINTS)])
    for c, left in enumerate(left_dirs(rec)):
        dec = decompose(masks[c], left)
        cents = np.array([dec.regions[n].centroid for n in FEATURE_NAMES])
        d = np.linalg.norm(cents[:, None] - truth_uv[c][None], axis=2)       # (found, true)
        assert np.array_equal(np.argmin(d, axis=1), np.arange(5)), (label, c, np.round(d, 1))
        assert np.all(np.diag(d) < 6.0), (label, c, np.round(np.diag(d), 1))
        for n in FEATURE_NAMES:
            assert dec.regions[n].mask.sum() >= 3


@pytest.mark.parametrize("motion", sorted(MOTIONS))
def test_initialization_finds_all_five_features_in_every_motion(rendered, motion):
    rec = rendered(motion, frames=12, sample=1, **SIZE)
    _check_regions(rec, silhouettes(rec)[0], motion)


def test_initialization_in_captures_made_from_each_bvh_file(rendered, bvh_files):
    for f in bvh_files:
        rec = rendered(str(f), frames=26, sample=1, **SIZE)
        _check_regions(rec, silhouettes(rec)[0], f.name)


def test_frames_that_are_not_the_init_pose_are_refused_with_a_reason(rendered):
    rec = rendered("reach", frames=90, sample=10, **SIZE)       # hands crossed, then at the head
    masks = silhouettes(rec)
    left = left_dirs(rec)[0]
    assert check_init_pose(masks[0][0], left) == (True, "initialization pose")
    refused = [check_init_pose(m[0], left) for m in masks[4:8]]
    assert not any(ok for ok, _ in refused)
    assert all(reason for _, reason in refused)
    together = rendered("init", frames=12, sample=1, leg_splay_deg=-3.0, **SIZE)   # legs touch
    with pytest.raises(NotInitPose, match="legs touching|extremities"):
        decompose(silhouettes(together)[0][0], left)
    with pytest.raises(NotInitPose, match="no person"):
        decompose(np.zeros((240, 320), bool), left)
    with pytest.raises(ValueError, match="bool mask"):
        decompose(np.zeros((240, 320), np.uint8), left)


def run(rec, mode="paper"):
    masks = silhouettes(rec)
    tracker = start_tracking(rec.rig, ("cam0", "cam1"), centre_of(rec), rec.images[0], masks[0],
                             TrackingConfig(mode=mode))
    out = stack(track_sequence(tracker, zip(rec.images[1:], masks[1:])))
    truth = rec.scene.joints[rec.frame_indices[1:]][:, list(FEATURE_JOINTS)]
    e3 = np.linalg.norm(out["xyz"] - truth, axis=2)
    tracked = [0, 1] if mode == "paper" else list(range(len(rec.rig)))
    uv_true = np.stack([rec.rig.project(t) for t in truth], axis=1)        # (C, F, 5, 2)
    e2 = np.linalg.norm(out["uv"][tracked] - uv_true[tracked], axis=-1)
    return out, e2, e3


@pytest.mark.parametrize("mode", ["paper", "all"])
@pytest.mark.parametrize("motion", ["wave", "squat", "step"])
def test_tracking_accuracy(rendered, motion, mode):
    rec = rendered(motion, frames=90, sample=90, **SIZE)
    out, e2, e3 = run(rec, mode)
    med2, med3 = np.nanmedian(e2), np.median(e3) * 1000
    print(f"\n{motion} {mode}: median 2D {med2:.2f} px, median 3D {med3:.1f} mm; per feature 3D "
          f"{np.round(np.median(e3, axis=0) * 1000, 1)} mm; re-initializations {int(out['reinitialized'].sum())}")
    assert med2 <= 3.0 and med3 <= 20.0
    assert np.isfinite(out["xyz"]).all()


def test_reach_keeps_identities_and_recovers_after_occlusions(rendered):
    rec = rendered("reach", frames=130, sample=130, **SIZE)
    out, _, e3 = run(rec)
    truth = rec.scene.joints[rec.frame_indices[1:]][:, list(FEATURE_JOINTS)]
    # an identity swap: a feature the tracker reports as triangulated (not a guess) that lies
    # nearer the other hand's (foot's) truth than its own, the two being apart
    longest = 0
    for a, b in ((1, 2), (2, 1), (3, 4), (4, 3)):
        swapped = (np.linalg.norm(out["xyz"][:, a] - truth[:, b], axis=1)
                   < np.linalg.norm(out["xyz"][:, a] - truth[:, a], axis=1))
        swapped &= (np.linalg.norm(truth[:, a] - truth[:, b], axis=1) > 0.1) & ~out["predicted"][:, a]
        runs = np.diff(np.r_[0, swapped.astype(int), 0])
        longest = max(longest, (np.flatnonzero(runs == -1) - np.flatnonzero(runs == 1)).max(initial=0))
    seen = rec.visible[1:, :2].all(axis=1)                               # (F, 5) in both front cameras
    recovery = []
    for i in range(5):
        for e in np.flatnonzero(np.diff(np.r_[0, (~seen[:, i]).astype(int), 0]) == -1):
            back = np.flatnonzero(e3[e:e + 30, i] < 0.030)
            recovery.append(int(back[0]) if len(back) else 99)
    print(f"\nreach: longest identity swap {longest} frames; back within 30 mm after occlusions "
          f"{recovery} frames; median 3D {np.median(e3) * 1000:.1f} mm")
    assert longest <= 5
    assert recovery and max(recovery) <= 10
