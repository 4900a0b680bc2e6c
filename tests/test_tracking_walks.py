"""Feature tracking on captures made from the shared BVH files (walks, a stance with the hands
together): per-feature 3D errors against the truth (4 cameras, 320x240, 90 frames, silhouettes
from the background model). The limits are the current figures with a margin, not the
targets (median <= 30 mm, mean <= 50 mm per feature), which the feet in walks and the hands
held together do not meet yet (docs/tracking.md, "Walks")."""

from __future__ import annotations

import numpy as np
import pytest

from test_tracking import SIZE, run

#: per shared file: per feature (head, l_hand, r_hand, l_foot, r_foot) the limits in mm of the
#: median and the mean 3D error, paper mode (measured: docs/tracking.md)
LIMITS = {
    "bvhtoolbox_walk01.bvh": ([15, 15, 25, 30, 25], [15, 20, 30, 55, 45]),
    "cmu_12_01_walk.bvh": ([15, 20, 30, 25, 25], [15, 25, 25, 32, 34]),
    "cmu_131_01.bvh": ([20, 15, 20, 25, 40], [20, 30, 30, 42, 50]),
    "bvhtoolbox_test_mocapbank.bvh": ([15, 70, 60, 20, 15], [15, 65, 65, 20, 15]),
}


@pytest.mark.parametrize("name", sorted(LIMITS))
def test_feature_errors_on_captures_from_each_bvh_file(rendered, bvh_files, name):
    path = next(f for f in bvh_files if f.name == name)
    rec = rendered(str(path), frames=90, sample=90, camera_layout="axes", **SIZE)
    out, _, e3 = run(rec)
    median, mean = np.median(e3, axis=0) * 1000, e3.mean(axis=0) * 1000
    print(f"\n{name} paper: median {np.round(median).astype(int)} mm, mean "
          f"{np.round(mean).astype(int)} mm; re-detections {int(out['reinitialized'].sum())}")
    assert np.isfinite(out["xyz"]).all()
    assert np.all(median <= LIMITS[name][0]), (np.round(median), LIMITS[name][0])
    assert np.all(mean <= LIMITS[name][1]), (np.round(mean), LIMITS[name][1])


@pytest.mark.parametrize("name", ["bvhtoolbox_walk01.bvh", "cmu_12_01_walk.bvh", "cmu_131_01.bvh"])
def test_feet_passed_back_by_the_fit_keep_the_trackers_on_their_feet(rendered, bvh_files, name):
    """In the pipeline (improved fit), a foot the hull check moves by more than a foot's length
    is passed back to the trackers (FeatureTracker.relocate): the trackers' own feet (what
    features.npz holds) then stay on the right foot. Measured mean errors (2026-12-25): walk01
    42/35 mm, cmu_12_01 22/24, cmu_131 32/40, as the trackers alone (docs/tracking.md, "Why
    these settings")."""
    from hullmocap.skeleton.joints import FEATURE_JOINTS
    from test_fit_end_to_end import end_to_end

    path = next(f for f in bvh_files if f.name == name)
    rec = rendered(str(path), frames=90, sample=90, camera_layout="axes", **SIZE)
    res, _, _ = end_to_end(rec, "improved")
    xyz = np.stack([f.xyz for f in res.features])[1:]
    truth = rec.scene.joints[rec.frame_indices[1:]][:, list(FEATURE_JOINTS)]
    mean = np.linalg.norm(xyz - truth, axis=-1).mean(axis=0) * 1000
    print(f"\n{name} pipeline trackers: mean {np.round(mean).astype(int)} mm")
    assert np.all(mean[3:] <= 60), np.round(mean)
