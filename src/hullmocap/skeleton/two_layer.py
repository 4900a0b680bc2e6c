"""The paper's two-layer skeleton as joint frames (paper section 7, Figure 5; docs/fitting.md,
"The model").

Layer 1: 7 joints and 10 bones, rooted at the head. Each joint has a local frame (R, t)
relative to its parent: ``t`` where it sits in its parent's frame, ``R`` its rotation relative
to its parent's (the head's R and t are relative to the world). The joints, in
:data:`LAYER1_JOINTS` order, and their parents:

    head (root) -> neck -> pelvis -> l_hip, r_hip
                        -> l_shoulder, r_shoulder

and the 10 bones: head-neck, neck-pelvis, neck-shoulder (2), pelvis-hip (2), and the four
layer-1 limb segments, shoulder to hand and hip to foot, which point along their joint's
:data:`REST_DIRECTIONS` (the arms spread sideways, the legs down: the init pose) and change
length every frame (``lengths``). Degrees of freedom: the root's translation and a rotation per
joint, 3 + 7 x 3 = 24. At rest (every R the identity) the skeleton stands in the init pose,
facing +y, the body's right along +x: the translations are :func:`rest_translations`.

Layer 2: per limb, the upper and lower segment (constant lengths from body.toml) joined by a
1-DOF elbow or knee: the bend ``phi`` follows from the layer-1 length by the cosine theorem, and
``rho`` (4 more degrees of freedom) turns the elbow/knee about the layer-1 segment, measured as
:func:`hullmocap.skeleton.model.place_limb` measures it, from :func:`hullmocap.skeleton.model.limb_reference`
of the neck's frame (arms) and the pelvis's (legs).

:func:`from_fit` expresses a fitted frame (:class:`hullmocap.fit.fitter.FrameFit`) this way and
:func:`forward_kinematics` gives the 15 standard joints back (equal to the fit's positions to
1e-6 m, tested: a nearly straight limb's rho is ill-conditioned). In paper mode every translation is the rest one, the head's rotation is the
identity (the neck bone upright in the world) and the pelvis keeps its world orientation (its
rotation relative to the neck undoes the neck's: "the pelvis joint rotation is set to the
inverse neck rotation"). Improved mode's departures show as what the paper holds fixed moving:
the head's rotation (``neck_on_axis``: the head-to-neck bone tilts), the shoulders' translations
(``shoulder_reach``: the clavicle turns; the length stays ``neck_shoulder``), the pelvis's
translation (``pelvis_from_hull``). Its ankle model fits the leg to the ankle; expressed here,
as in the paper, the leg's layer-1 segment runs hip to foot centre and its rho is measured
about that segment, so a leg's ``rho`` and ``phi`` here differ from the fit's by the foot's
offset ahead of the ankle.

The standard animation skeleton (BVH, the paper's note on HAnim: shoulder and hip rotations
multiplied by the rotation taking the layer-1 segment onto the upper arm or thigh) is
:mod:`hullmocap.skeleton.standard`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .body import BodyDims
from .joints import JOINT_INDEX as JI
from .model import (
    LIMB_JOINT_INDEX,
    bend_angle,
    limb_lengths,
    limb_reference,
    normalize,
    place_limb,
    rho_of_middle,
)

#: the layer-1 joints, root first
LAYER1_JOINTS = ("head", "neck", "pelvis", "l_shoulder", "r_shoulder", "l_hip", "r_hip")
#: each joint's parent (index into LAYER1_JOINTS; -1: the world)
LAYER1_PARENTS = (-1, 0, 1, 1, 1, 2, 2)
#: per limb (l_arm, r_arm, l_leg, r_leg): the layer-1 joint it hangs from
LIMB_JOINTS = (3, 4, 5, 6)
#: per limb: the layer-1 segment's direction in its joint's frame
REST_DIRECTIONS = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])


def rest_translations(dims: BodyDims) -> np.ndarray:
    """(7, 3) metres: each layer-1 joint's place in its parent's frame at rest (the head's: 0)."""
    s = dims.segments
    return np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -s.head_neck], [0.0, 0.0, -s.neck_pelvis],
                     [-s.neck_shoulder, 0.0, 0.0], [s.neck_shoulder, 0.0, 0.0],
                     [-s.pelvis_hip, 0.0, 0.0], [s.pelvis_hip, 0.0, 0.0]])


@dataclass(frozen=True)
class TwoLayerPose:
    """One frame of the two-layer model (module docstring): ``rotations`` (7, 3, 3) and
    ``translations`` (7, 3) metres, local, in LAYER1_JOINTS order (the head's translation is
    the root's world position); ``lengths`` (4,) metres, the layer-1 limb segments; ``phi``,
    ``rho`` (4,) radians."""

    rotations: np.ndarray
    translations: np.ndarray
    lengths: np.ndarray
    phi: np.ndarray
    rho: np.ndarray

    def world(self) -> tuple[np.ndarray, np.ndarray]:
        """(frames (7, 3, 3), positions (7, 3)) of the layer-1 joints in the world."""
        frames, positions = np.zeros((7, 3, 3)), np.zeros((7, 3))
        for j, parent in enumerate(LAYER1_PARENTS):
            if parent < 0:
                frames[j], positions[j] = self.rotations[j], self.translations[j]
            else:
                frames[j] = frames[parent] @ self.rotations[j]
                positions[j] = positions[parent] + frames[parent] @ self.translations[j]
        return frames, positions


def from_fit(fit, dims: BodyDims) -> TwoLayerPose:
    """The two-layer pose of a fitted frame (:class:`hullmocap.fit.fitter.FrameFit`: its positions,
    torso and pelvis frames) of the body ``dims``."""
    p = np.asarray(fit.positions, float)
    frames = np.zeros((7, 3, 3))
    head, neck = p[JI["head"]], p[JI["neck"]]
    frames[0] = _align(np.array([0.0, 0.0, -1.0]), neck - head)
    frames[1], frames[2] = np.asarray(fit.torso, float), np.asarray(fit.pelvis, float)
    places = np.array([p[JI[n]] for n in LAYER1_JOINTS])
    ends = np.zeros((4, 3))
    for limb, (r, m, e) in enumerate(LIMB_JOINT_INDEX):
        j = LIMB_JOINTS[limb]
        parent = frames[LAYER1_PARENTS[j]]
        frames[j] = _align(parent @ REST_DIRECTIONS[limb], p[e] - p[r]) @ parent
        ends[limb] = p[e]
    rotations, translations = np.zeros((7, 3, 3)), np.zeros((7, 3))
    for j, parent in enumerate(LAYER1_PARENTS):
        if parent < 0:
            rotations[j], translations[j] = frames[j], places[j]
        else:
            rotations[j] = frames[parent].T @ frames[j]
            translations[j] = frames[parent].T @ (places[j] - places[parent])
    lengths = np.linalg.norm(ends - places[list(LIMB_JOINTS)], axis=1)
    upper_lower = limb_lengths(dims)
    phi, rho = np.zeros(4), np.zeros(4)
    for limb, (r, m, e) in enumerate(LIMB_JOINT_INDEX):
        ref, fb = limb_reference(limb, frames[1], frames[2])
        phi[limb] = float(bend_angle(lengths[limb], *upper_lower[limb]))
        rho[limb] = rho_of_middle(p[r], p[e], p[m], ref, fb)
    return TwoLayerPose(rotations, translations, lengths, phi, rho)


def forward_kinematics(pose: TwoLayerPose, dims: BodyDims) -> np.ndarray:
    """The 15 standard joints (15, 3) metres of a two-layer pose of the body ``dims``."""
    frames, places = pose.world()
    out = np.zeros((15, 3))
    for j, name in enumerate(LAYER1_JOINTS):
        out[JI[name]] = places[j]
    upper_lower = limb_lengths(dims)
    for limb, (r, m, e) in enumerate(LIMB_JOINT_INDEX):
        j = LIMB_JOINTS[limb]
        end = places[j] + pose.lengths[limb] * (frames[j] @ REST_DIRECTIONS[limb])
        ref, fb = limb_reference(limb, frames[1], frames[2])
        limb_pose = place_limb(places[j], end, float(pose.rho[limb]), *upper_lower[limb], ref, fb)
        out[m], out[e] = limb_pose.middle, end
    return out


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking direction ``a`` (3,) onto direction ``b`` (3,)."""
    a, b = normalize(a), normalize(b)
    v = np.cross(a, b)
    c = float(a @ b)
    s = math.sqrt(float(v @ v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        axis = normalize(np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0]))
        return 2.0 * np.outer(axis, axis) - np.eye(3)           # a half turn about a perpendicular
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]]) / s
    angle = math.atan2(s, c)
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)
