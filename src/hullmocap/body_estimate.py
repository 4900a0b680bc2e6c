"""Body dimensions estimated from the initialization frame, when no ``body.toml`` is given.

The paper measures limb lengths by hand or marks joints in the front views; we measure what
the init pose shows and take documented proportions for the rest (docs/fitting.md, "Body
dimensions"). In the initialization pose (standing, arms spread horizontally at shoulder
height, legs slightly apart):

- ``height``: the top of the visual hull above the floor (z = 0);
- the neck lies at the height of the hands (horizontal arms), so ``head_neck`` is the tracked
  head's height above the hands;
- the arm span (hand centre to hand centre) less the shoulder width gives shoulder-to-hand,
  split into upper arm and forearm in the default proportion (0.29 : 0.33);
- hip height (neck height less ``neck_pelvis``) less the foot centre's height gives hip to
  foot centre, split into thigh and shank in the default proportion;
- everything the pose cannot show (shoulder and hip width, spine length, limb thickness, the
  ankle offsets) is the default body scaled by height.

The result is always written to ``OUT/body.toml`` so that a user can correct it and refit.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .body import Ankle, BodyDims
from .grid import VoxelGrid
from .joints import FEATURE_INDEX


def estimate_body(features: np.ndarray, occupancy: np.ndarray, grid: VoxelGrid) -> BodyDims:
    """Body dimensions from the init frame's features (5, 3) metres (FEATURE_NAMES order) and
    visual hull (X, Y, Z) bool on ``grid``. Raises ValueError when they cannot be an
    initialization pose (empty hull, missing features, hands below the head by less than a
    plausible neck, feet above the hands)."""
    f = np.asarray(features, float)
    if f.shape != (5, 3) or not np.all(np.isfinite(f)):
        raise ValueError(f"features: expected (5, 3) finite metres of the init frame, got "
                         f"shape {f.shape}" + ("" if f.shape != (5, 3) else " with missing rows"))
    occ = grid.check(occupancy)
    if not occ.any():
        raise ValueError("estimate_body: the init frame's visual hull is empty")
    z_top = grid.origin[2] + (np.flatnonzero(occ.any(axis=(0, 1))).max() + 1) * grid.voxel_size
    height = float(z_top)
    base = BodyDims()
    k = height / base.height
    dims = base.scaled(k)
    s = dims.segments
    head = f[FEATURE_INDEX["head"]]
    hands = f[[FEATURE_INDEX["l_hand"], FEATURE_INDEX["r_hand"]]]
    feet = f[[FEATURE_INDEX["l_foot"], FEATURE_INDEX["r_foot"]]]
    neck_z = float(hands[:, 2].mean())
    head_neck = float(head[2] - neck_z)
    if not 0.3 * s.head_neck < head_neck < 2.5 * s.head_neck:
        raise ValueError(f"estimate_body: the head is {head_neck:.2f} m above the hands; in the "
                         "initialization pose (arms spread horizontally) it should be about "
                         f"{s.head_neck:.2f} m for a {height:.2f} m person")
    span = float(np.linalg.norm(hands[0] - hands[1]))
    arm = span / 2 - s.neck_shoulder
    leg = neck_z - s.neck_pelvis - float(feet[:, 2].mean())
    if arm <= 0.2 * height or leg <= 0.2 * height:
        raise ValueError(f"estimate_body: arm {arm:.2f} m and leg {leg:.2f} m are implausible "
                         f"for a {height:.2f} m person; is the first frame the initialization pose?")
    # legs slightly apart: the hip-to-foot line leans out; its vertical extent is what we know.
    # Apart along the body's lateral axis (hand to hand, horizontal), whichever way the person faces
    across = hands[1, :2] - hands[0, :2]
    across = across / max(float(np.linalg.norm(across)), 1e-9)
    lateral = abs(float((feet[0, :2] - feet[1, :2]) @ across)) / 2 - s.pelvis_hip
    leg = math.hypot(leg, max(lateral, 0.0))
    ua = arm * base.segments.upper_arm / (base.segments.upper_arm + base.segments.forearm)
    th = leg * base.segments.thigh / (base.segments.thigh + base.segments.shank)
    shank = leg - th
    segments = replace(s, head_neck=head_neck, upper_arm=ua, forearm=arm - ua, thigh=th, shank=shank)
    a = dims.ankle
    ankle = Ankle(knee_ankle=math.sqrt(max(shank**2 - a.foot_forward**2, 1e-6)) - a.foot_down,
                  foot_forward=a.foot_forward, foot_down=a.foot_down)
    return BodyDims(height, segments, dims.radii, ankle)
