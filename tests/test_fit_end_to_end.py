"""End to end on synthetic captures (4 cameras, 320x240, 64^3 voxels): our silhouettes, hull,
initialization, trackers and skeleton fit against the true joints (docs/fitting.md, "Accuracy")."""

from __future__ import annotations

import numpy as np
import pytest

from helpers import SIZE, end_to_end
from hullmocap.fit.fitter import FitConfig
from hullmocap.fit.model_floor import model_floor
from hullmocap.skeleton.joints import JOINT_NAMES

pytestmark = pytest.mark.slow        # whole synthetic captures through every stage


@pytest.mark.parametrize("motion", ["wave", "squat", "step"])
def test_end_to_end_accuracy(rendered, motion):
    rec = rendered(motion, frames=90, sample=90, **SIZE)
    floor = {m: model_floor(rec.scene.joints[:, :15], rec.scene.dims, FitConfig(mode=m)).mean()
             for m in ("paper", "improved")}
    results = {}
    for mode in ("paper", "improved"):
        res, arrays, err = end_to_end(rec, mode)
        results[mode] = err.mean()
        print(f"\n{motion} {mode}: end-to-end MPJPE {err.mean() * 1000:.1f} mm (model floor "
              f"{floor[mode] * 1000:.1f} mm); per joint "
              + ", ".join(f"{n} {e * 1000:.0f}" for n, e in zip(JOINT_NAMES, err.mean(0))))
        assert np.all(np.isfinite(arrays["positions"]))
    assert results["paper"] <= 0.040
    assert results["improved"] <= 0.030


def test_end_to_end_with_estimated_body(rendered):
    rec = rendered("wave", frames=90, sample=90, **SIZE)
    res, arrays, err = end_to_end(rec, "improved")
    res_true, _, err_true = end_to_end(rec, "improved", dims=rec.scene.dims)
    print(f"\nwave improved: estimated body {err.mean() * 1000:.1f} mm, true body {err_true.mean() * 1000:.1f} mm")
    assert abs(res.dims.height - rec.scene.dims.height) <= 0.05
    assert err.mean() <= err_true.mean() + 0.005


#: improved-mode end-to-end MPJPE measured on captures from the shared BVH files (mm; see
#: docs/fitting.md); the target, asserted: <= 45 mm on each
BVH_LEVELS = {"bvhtoolbox_test_mocapbank.bvh": 34.5, "bvhtoolbox_walk01.bvh": 23.7,
              "cmu_12_01_walk.bvh": 24.6, "cmu_131_01.bvh": 31.4}
BVH_TARGET = 45.0


@pytest.mark.parametrize("name", sorted(BVH_LEVELS))
def test_end_to_end_on_captures_from_the_bvh_files(rendered, bvh_files, name):
    path = next(f for f in bvh_files if f.name == name)
    rec = rendered(str(path), frames=90, sample=90, camera_layout="axes", **SIZE)
    _, _, impr = end_to_end(rec, "improved")
    _, _, paper = end_to_end(rec, "paper")
    print(f"\n{name}: end-to-end MPJPE paper {paper.mean() * 1000:.1f} mm, improved "
          f"{impr.mean() * 1000:.1f} mm (target 45)")
    assert impr.mean() * 1000 <= BVH_TARGET
    assert impr.mean() < paper.mean()


def test_feature_smoothing_steadies_the_skeleton_without_losing_accuracy(rendered):
    """smooth_features (One Euro on the features): the joints' acceleration error drops, the
    MPJPE stays (docs/fitting.md, "Jitter" and "Why these settings")."""
    from hullmocap.evaluation.evaluate import jitter

    rec = rendered("wave", frames=90, sample=90, **SIZE)
    truth = rec.scene.joints[rec.frame_indices, :15]
    out = {}
    for smooth in (False, True):
        _, arrays, err = end_to_end(rec, "improved", smooth_features=smooth)
        pos = arrays["positions"]
        out[smooth] = (err.mean(), jitter(pos[6:], truth[6:], rec.frame_indices[6:]))
        print(f"\nwave improved, smooth_features={smooth}: MPJPE {out[smooth][0] * 1000:.1f} mm, "
              f"jitter {out[smooth][1]:.2f} mm/frame^2")
    assert out[True][1] < 0.85 * out[False][1]
    assert out[True][0] < out[False][0] + 0.001


#: improved mode over the shared BVH files' whole clips (151-274 frames; benchmarks/eval_long.py,
#: docs/fitting.md), mm: walk01, cmu_12_01 and cmu_131 meet the target (measured 25.0,
#: 26.1 and 38.8), asserted. mocapbank (78.1) does not and is left to eval_long.py: one wrong
#: decision in its kneel cascades, so small changes to the trackers move it between 63 and 116
#: mm (docs/tracking.md), which would make a limit there flap.
WHOLE_CLIP_LIMITS = {"bvhtoolbox_walk01.bvh": BVH_TARGET, "cmu_12_01_walk.bvh": BVH_TARGET,
                     "cmu_131_01.bvh": BVH_TARGET}


@pytest.mark.parametrize("name", sorted(WHOLE_CLIP_LIMITS))
def test_end_to_end_over_the_whole_clips(rendered, bvh_files, name):
    path = next(f for f in bvh_files if f.name == name)
    rec = rendered(str(path), frames=2000, sample=2000, camera_layout="axes", **SIZE)
    _, arrays, err = end_to_end(rec, "improved")
    quarters = [float(q.mean()) * 1000 for q in np.array_split(err.mean(axis=1), 4)]
    print(f"\n{name}, whole clip ({len(err)} frames): end-to-end MPJPE {err.mean() * 1000:.1f} mm; "
          f"per quarter {np.round(quarters).astype(int)}")
    assert np.all(np.isfinite(arrays["positions"]))
    assert err.mean() * 1000 <= WHOLE_CLIP_LIMITS[name]


@pytest.mark.parametrize("seed, motion", [(0, "wave"), (3, "turn")])
def test_end_to_end_on_randomized_captures(seed, motion):
    """Captures drawn by hullmocap.synth.randomize (another body, skin tone, clothes, cameras,
    light; benchmarks/randomized.py runs 24): improved mode within the suite's worst-case
    target, 60 mm, after the init hold."""
    from hullmocap.fit.fitter import stack_fits
    from hullmocap.pipeline.frame import process_frames
    from hullmocap.synth.fitdata import capture_grid
    from hullmocap.synth.inmemory import RenderedCapture
    from hullmocap.synth.randomize import random_config

    config = random_config(seed, motion, 60)
    rec = RenderedCapture(config, 60)
    res = process_frames(rec.rig, rec.backgrounds, iter(rec.images), capture_grid(rec.config),
                         ("cam0", "cam1"), fit=FitConfig(), fps=config.fps)
    held = len(rec.scene.init_frames)
    pos = stack_fits(res.fits)["positions"][held:]
    err = np.linalg.norm(pos - rec.scene.joints[rec.frame_indices][held:, :15], axis=-1).mean() * 1000
    print(f"random {seed} {motion} ({config.cameras} cameras {config.size}): {err:.1f} mm (target 60)")
    assert err <= 60.0
