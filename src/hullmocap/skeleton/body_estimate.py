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

from hullmocap.hull.grid import VoxelGrid

from .body import Ankle, BodyDims, Radii
from .body_measure import limb_radius, outer_radius, thigh_point
from .joints import FEATURE_INDEX, FOOT_FEATURES, HAND_FEATURES
from .model import normalize

#: metres: a thigh point measured in the silhouettes counts only this far above its foot
THIGH_ABOVE_FOOT_M = 0.05


def estimate_body(features: np.ndarray, occupancy: np.ndarray, grid: VoxelGrid, rig=None,
                  masks=None) -> BodyDims:
    """Body dimensions from the init frame's features (5, 3) metres (FEATURE_NAMES order) and
    visual hull (X, Y, Z) bool on ``grid``; with the ``rig`` and its silhouettes ``masks`` (one
    (H, W) bool per camera, or a list of such lists: several frames of the pose, each measured
    and the medians taken) the limb radii and the hip width are measured too
    (:mod:`hullmocap.skeleton.body_measure`), else they are the default body's scaled by height. Raises
    ValueError when they cannot be an initialization pose (empty hull, missing features, hands
    below the head by less than a plausible neck, feet above the hands)."""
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
    radii, pelvis_hip = dims.radii, s.pelvis_hip
    if rig is not None and masks is not None:
        radii, pelvis_hip = _measured(f, dims, rig, masks, np.array([*across, 0.0]), neck_z, arm, leg)
    lateral = abs(float((feet[0, :2] - feet[1, :2]) @ across)) / 2 - pelvis_hip
    leg = math.hypot(leg, max(lateral, 0.0))
    ua = arm * base.segments.upper_arm / (base.segments.upper_arm + base.segments.forearm)
    th = leg * base.segments.thigh / (base.segments.thigh + base.segments.shank)
    shank = leg - th
    segments = replace(s, head_neck=head_neck, upper_arm=ua, forearm=arm - ua, thigh=th, shank=shank,
                       pelvis_hip=pelvis_hip)
    a = dims.ankle
    ankle = Ankle(knee_ankle=math.sqrt(max(shank**2 - a.foot_forward**2, 1e-6)) - a.foot_down,
                  foot_forward=a.foot_forward, foot_down=a.foot_down)
    return BodyDims(height, segments, radii, ankle)


def _measured(f: np.ndarray, dims: BodyDims, rig, masks, across: np.ndarray, neck_z: float, arm: float,
              leg: float) -> tuple[Radii, float]:
    """(limb radii, pelvis_hip) measured in the silhouettes (:mod:`hullmocap.skeleton.body_measure`):
    the joints placed from the features ``f`` (5, 3), the lateral axis ``across`` (3,), the
    neck height and the arm and (vertical) leg lengths; the scaled default ``dims`` where a
    measure cannot be made, each measure clamped to half and twice it."""
    one_frame = len(masks) and isinstance(masks[0], np.ndarray) and masks[0].ndim == 2
    frames = [masks] if one_frame else list(masks)        # (cameras may differ in size: no stacking)
    s, r = dims.segments, dims.radii
    head = f[FEATURE_INDEX["head"]]
    hands, feet = f[list(HAND_FEATURES)], f[list(FOOT_FEATURES)]
    neck = np.array([head[0], head[1], neck_z])
    pelvis = neck - np.array([0.0, 0.0, s.neck_pelvis])
    ua_share = s.upper_arm / (s.upper_arm + s.forearm)
    th_share = s.thigh / (s.thigh + s.shank)
    found: dict[str, list[float]] = {k: [] for k in ("upper_arm", "forearm", "thigh", "shank", "pelvis_hip",
                                                     "thigh_outer")}
    for frame_masks in frames:
        views = list(zip(rig, frame_masks))
        hips = []
        for side, sign in ((0, -1.0), (1, 1.0)):
            shoulder = neck + sign * s.neck_shoulder * across
            elbow = shoulder + ua_share * arm * normalize(hands[side] - shoulder)
            wrist = elbow + (1 - ua_share) * arm * normalize(hands[side] - shoulder)
            hip = pelvis + sign * s.pelvis_hip * across
            down = normalize(feet[side] - hip)
            knee = hip + th_share * leg * down
            for name, a, b, default in (("upper_arm", shoulder, elbow, r.upper_arm),
                                        ("forearm", elbow, wrist, r.forearm),
                                        ("thigh", hip, knee, r.thigh),
                                        ("shank", knee, knee + (1 - th_share) * leg * down, r.shank)):
                got = limb_radius(views, a, b, default)
                if got is not None:
                    found[name].append(got)
            on_line = []                     # the hip on the line from the foot through a thigh point
            for share in (0.5, 0.7, 0.9):
                point = thigh_point(rig, views, hip + share * th_share * leg * down, down, r.thigh)
                if point is not None and feet[side][2] + THIGH_ABOVE_FOOT_M < point[2] < pelvis[2]:
                    v = point - feet[side]
                    on_line.append(feet[side] + v * (pelvis[2] - feet[side][2]) / v[2])
                    found["thigh_outer"] += outer_radius(views, point, normalize(v), sign * across, 3 * r.thigh)
            if on_line:
                hips.append(np.median(on_line, axis=0))
        if len(hips) == 2:
            found["pelvis_hip"].append(abs(float((hips[1] - hips[0]) @ across)) / 2)
    if found["thigh_outer"]:               # the thighs' outer edges: unchanged where they touch;
        found["thigh"] = [float(np.percentile(found["thigh_outer"], 25))]   # (the lower quartile:
    found.pop("thigh_outer")               # an axis point off the centre errs both ways, a merge widens)
    defaults = {"upper_arm": r.upper_arm, "forearm": r.forearm, "thigh": r.thigh, "shank": r.shank,
                "pelvis_hip": s.pelvis_hip}
    value = {k: float(np.clip(np.median(v), 0.5 * defaults[k], 2.0 * defaults[k])) if v else defaults[k]
             for k, v in found.items()}
    radii = replace(r, upper_arm=value["upper_arm"], forearm=value["forearm"], thigh=value["thigh"],
                    shank=value["shank"])
    return radii, value["pelvis_hip"]

