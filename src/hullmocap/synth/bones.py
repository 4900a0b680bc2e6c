"""The synthetic person's skeleton: a motion as bone directions, turned into joint positions.

A motion frame is the pelvis position plus one unit direction per bone (:data:`BONES`); the body's
constant lengths (:class:`hullmocap.skeleton.body.BodyDims`) turn it into positions, so every motion,
procedural or retargeted from BVH, keeps the body's bone lengths exactly.

Joints: the 15 standard joints (``hullmocap.skeleton.joints.JOINT_NAMES``) followed by the wrists,
ankles and the chest (:data:`SYNTH_JOINTS`). The spine is two bones of half ``neck_pelvis``
each, pelvis -> chest -> neck: a motion whose two spine directions are equal (every built-in
one) has the one rigid spine bone of the paper's model; a BVH clip retargeted with
``spine = "bent"`` bends it at the chest as the file's spine bends. The hand centre lies on the forearm line at ``forearm`` from the
elbow; the wrist a hand half-length before it. The foot centre follows the ``[ankle]`` model of
``body.toml``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.joints import JOINT_NAMES

SYNTH_JOINTS: tuple[str, ...] = JOINT_NAMES + ("l_wrist", "r_wrist", "l_ankle", "r_ankle", "chest")
J = {name: i for i, name in enumerate(SYNTH_JOINTS)}

#: bone directions of a motion frame, in this order
BONES: tuple[str, ...] = (
    "spine",        # pelvis -> chest (the lower half of the spine)
    "hip_axis",     # r_hip -> l_hip (the pelvis is their midpoint)
    "neck_head",    # neck -> head centre
    "l_clavicle", "r_clavicle",    # neck -> shoulder
    "l_upper_arm", "l_forearm", "r_upper_arm", "r_forearm",
    "l_thigh", "l_shank", "r_thigh", "r_shank",   # shank: knee -> ankle
    "l_toe", "r_toe",               # heel-to-toe direction of the foot
    "upper_spine",  # chest -> neck (equal to "spine" where the spine is straight)
)
B = {name: i for i, name in enumerate(BONES)}

#: half-length of the hand (wrist to hand centre), as a fraction of the forearm
HAND_HALF_FRACTION = 0.26

UP = np.array([0.0, 0.0, 1.0])
FORWARD = np.array([0.0, 1.0, 0.0])   # the synthetic person starts facing +Y
LEFT = np.array([-1.0, 0.0, 0.0])     # ... so their left is -X (docs/conventions.md)


@dataclass(frozen=True)
class MotionFrames:
    """A motion: ``pelvis`` (F, 3) metres and unit bone directions ``dirs`` (F, len(BONES), 3)."""

    pelvis: np.ndarray
    dirs: np.ndarray

    def __post_init__(self):
        if self.pelvis.ndim != 2 or self.pelvis.shape[1] != 3:
            raise ValueError(f"pelvis: expected shape (F, 3), got {self.pelvis.shape}")
        if self.dirs.shape != (len(self.pelvis), len(BONES), 3):
            raise ValueError(f"dirs: expected shape ({len(self.pelvis)}, {len(BONES)}, 3), "
                             f"got {self.dirs.shape}")

    def __len__(self) -> int:
        return len(self.pelvis)

    def __getitem__(self, index) -> "MotionFrames":
        return MotionFrames(self.pelvis[index], self.dirs[index])

    @staticmethod
    def concat(parts: list["MotionFrames"]) -> "MotionFrames":
        return MotionFrames(np.concatenate([p.pelvis for p in parts]),
                            np.concatenate([p.dirs for p in parts]))


def normalize(v: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis (zero vectors stay zero)."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def orthogonal_part(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The unit component of ``v`` orthogonal to the unit ``axis`` (both (..., 3))."""
    return normalize(v - np.sum(v * axis, axis=-1, keepdims=True) * axis)


def foot_down(shank: np.ndarray, toe: np.ndarray) -> np.ndarray:
    """The foot's unit "down" (..., 3): the knee-to-ankle direction made orthogonal to the unit
    heel-to-toe direction ``toe``; for a foot pointed along the shank, world down (or +X)."""
    n = orthogonal_part(shank, toe)
    for fallback in (-UP, np.array([1.0, 0.0, 0.0])):
        bad = np.linalg.norm(n, axis=-1, keepdims=True) < 0.5
        if not bad.any():
            break
        n = np.where(bad, orthogonal_part(np.broadcast_to(fallback, np.shape(toe)), toe), n)
    return n


def init_pose_dirs(leg_splay: float = np.radians(6.0)) -> np.ndarray:
    """Bone directions of the initialization pose (paper section 3), (len(BONES), 3).

    Facing +Y, standing straight, arms spread horizontally, legs apart by ``leg_splay`` radians
    each (feet about hip width apart, legs not touching), feet pointing forward.
    """
    d = np.zeros((len(BONES), 3))
    d[B["spine"]] = UP
    d[B["upper_spine"]] = UP
    d[B["hip_axis"]] = LEFT
    d[B["neck_head"]] = UP
    for side, lat in (("l", LEFT), ("r", -LEFT)):
        d[B[f"{side}_clavicle"]] = lat
        d[B[f"{side}_upper_arm"]] = lat
        d[B[f"{side}_forearm"]] = lat
        leg = -np.cos(leg_splay) * UP + np.sin(leg_splay) * lat
        d[B[f"{side}_thigh"]] = leg
        d[B[f"{side}_shank"]] = leg
        d[B[f"{side}_toe"]] = FORWARD
    return d


def positions(dims: BodyDims, motion: MotionFrames) -> np.ndarray:
    """Joint positions (F, len(SYNTH_JOINTS), 3) metres of ``motion`` for the body ``dims``."""
    s, a = dims.segments, dims.ankle
    d = motion.dirs
    F = len(motion)
    p = np.zeros((F, len(SYNTH_JOINTS), 3))
    p[:, J["pelvis"]] = motion.pelvis
    p[:, J["l_hip"]] = motion.pelvis + s.pelvis_hip * d[:, B["hip_axis"]]
    p[:, J["r_hip"]] = motion.pelvis - s.pelvis_hip * d[:, B["hip_axis"]]
    p[:, J["chest"]] = motion.pelvis + 0.5 * s.neck_pelvis * d[:, B["spine"]]
    p[:, J["neck"]] = p[:, J["chest"]] + 0.5 * s.neck_pelvis * d[:, B["upper_spine"]]
    p[:, J["head"]] = p[:, J["neck"]] + s.head_neck * d[:, B["neck_head"]]
    hand_half = HAND_HALF_FRACTION * s.forearm
    for side in "lr":
        sh = p[:, J["neck"]] + s.neck_shoulder * d[:, B[f"{side}_clavicle"]]
        el = sh + s.upper_arm * d[:, B[f"{side}_upper_arm"]]
        p[:, J[f"{side}_shoulder"]] = sh
        p[:, J[f"{side}_elbow"]] = el
        p[:, J[f"{side}_hand"]] = el + s.forearm * d[:, B[f"{side}_forearm"]]
        p[:, J[f"{side}_wrist"]] = el + (s.forearm - hand_half) * d[:, B[f"{side}_forearm"]]
        kn = p[:, J[f"{side}_hip"]] + s.thigh * d[:, B[f"{side}_thigh"]]
        shank = d[:, B[f"{side}_shank"]]
        an = kn + a.knee_ankle * shank
        toe = normalize(d[:, B[f"{side}_toe"]])
        sole_down = foot_down(shank, toe)
        p[:, J[f"{side}_knee"]] = kn
        p[:, J[f"{side}_ankle"]] = an
        p[:, J[f"{side}_foot"]] = an + a.foot_forward * toe + a.foot_down * sole_down
    return p
