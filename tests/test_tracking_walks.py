"""Feature tracking on captures made from the shared BVH files (walks, a stance with the hands
together): per-feature 3D errors against the truth (4 cameras, 320x240, 90 frames, silhouettes
from the background model). The limits are today's figures with a margin, not issue 4's
targets (median <= 30 mm, mean <= 50 mm per feature), which the feet in walks and the hands
held together do not meet yet (docs/tracking.md, "Walks")."""

from __future__ import annotations

import numpy as np
import pytest

from test_tracking import SIZE, run

#: per shared file: per feature (head, l_hand, r_hand, l_foot, r_foot) the limits in mm of the
#: median and the mean 3D error, paper mode (measured: docs/tracking.md)
LIMITS = {
    "bvhtoolbox_walk01.bvh": ([15, 15, 25, 60, 55], [15, 20, 30, 180, 150]),
    "cmu_12_01_walk.bvh": ([15, 20, 30, 45, 30], [15, 50, 60, 70, 75]),
    "cmu_131_01.bvh": ([20, 15, 20, 30, 45], [20, 30, 30, 75, 90]),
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
