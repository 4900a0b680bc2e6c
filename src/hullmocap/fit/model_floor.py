"""The model floor: what the skeleton model's own constraints cost, apart from any estimation.

The fitter (:mod:`hullmocap.fit.fitter`) is given perfect inputs: the true head, hands and feet, the
true torso frame and spine axis (what the torso PCA estimates), and for each limb the rho that
puts the elbow or knee nearest its true position (what the rho search estimates); the feature
smoothing is off (it would only add its lag to perfect inputs). The MPJPE
left is the model floor: no estimate of the inputs can do better with that model, so an
end-to-end error close to it means the estimation is good and the model is the limit.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hullmocap.hull.grid import VoxelGrid
from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.joints import FEATURE_JOINTS
from hullmocap.skeleton.joints import JOINT_INDEX as JI
from hullmocap.skeleton.model import LIMB_JOINT_INDEX

from .fitter import FitConfig, FrameFit, GivenInputs, SkeletonFitter, body_frame


def perfect_torso(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(frame (3, 3), spine-axis point (3,)) of true standard joints (15, 3): up from the
    pelvis to the neck, right along the shoulder line."""
    up = joints[JI["neck"]] - joints[JI["pelvis"]]
    right = joints[JI["r_shoulder"]] - joints[JI["l_shoulder"]]
    return body_frame(right, up), joints[JI["pelvis"]].copy()


def floor_fit(joints: np.ndarray, dims: BodyDims, config: FitConfig = FitConfig(),
              start: int = 0) -> list[FrameFit]:
    """Fit frames ``start ..`` of true standard joints (F, 15, 3) metres with perfect inputs
    (module docstring); frame ``start`` must be an initialization pose."""
    joints = np.asarray(joints, float)
    if joints.ndim != 3 or joints.shape[1:] != (15, 3):
        raise ValueError(f"joints: expected shape (F, 15, 3), got {joints.shape}")
    grid = VoxelGrid.from_bounds([-1.0, -1.0, 0.0], [1.0, 1.0, 1.0], 2)
    empty = np.zeros(grid.shape, bool)
    # perfect inputs are not filtered: the floor is the model's, not the smoother's lag
    fitter = SkeletonFitter(dims, grid, replace(config, smooth_features=False))
    middles = [m for _, m, _ in LIMB_JOINT_INDEX]
    out = [fitter.start(joints[start, list(FEATURE_JOINTS)], empty)]
    for f in range(start + 1, len(joints)):
        given = GivenInputs(torso=perfect_torso(joints[f]), middles=joints[f, middles])
        out.append(fitter.fit_given(joints[f, list(FEATURE_JOINTS)], empty, given))
    return out


def model_floor(joints: np.ndarray, dims: BodyDims, config: FitConfig = FitConfig(),
                start: int = 0) -> np.ndarray:
    """Per-frame, per-joint error (F - start, 15) metres of the floor fit (:func:`floor_fit`)."""
    fits = floor_fit(joints, dims, config, start)
    positions = np.array([f.positions for f in fits])
    return np.linalg.norm(positions - joints[start:], axis=-1)
