"""The paper's two-layer kinematic skeleton (section 7): its geometry, without any fitting.

Layer 1 is a tree rooted at the head: head -> neck -> shoulders and pelvis -> hips, plus four
limb segments (shoulder -> hand, hip -> foot) whose length changes every frame to reach the
tracked hands and feet. Layer 2 spans each layer-1 limb with two segments of constant length
(upper arm + forearm, thigh + shank) joined by a 1-DOF elbow or knee. The elbow lies on the
circle of points at ``upper`` from the shoulder and ``lower`` from the hand; the bend ``phi``
follows from the cosine theorem and ``rho``, the angle on that circle, is the one free
parameter per limb (found by :mod:`hullmocap.fit.fitter`).

Conventions (docs/conventions.md, "Skeleton"):

- A body frame is a rotation matrix ``world_from_body`` (3, 3) whose columns are the body's
  **right, forward, up**. The torso frame's up runs along the spine (pelvis to neck), its right
  along the shoulder line (l_shoulder to r_shoulder); the pelvis frame's right runs from l_hip
  to r_hip. The person's left is ``-right``.
- ``phi`` in [0, pi): elbow/knee flexion, 0 = straight.
- ``rho`` in (-pi, pi]: the angle of the elbow (knee) about the layer-1 limb axis ``a`` (unit,
  root to end), measured from ``e0``, the limb's reference direction made orthogonal to ``a``,
  toward ``e1 = a x e0``. The reference is the torso's **backward** (-forward) for the arms
  and the pelvis's **forward** for the legs, so rho = 0 is an elbow pointing back and a knee
  pointing forward, as they bend naturally. The reference is singular only for an arm
  pointing straight back or a leg straight forward (then e0 falls back to the frame's up).
- The hinge axis of a bent limb is ``normalize(u x a)``, ``u`` the elbow's unit offset from the
  limb axis: the axis about which the lower segment turns when the limb flexes (right-handed).

Everything here is plain numpy on one frame; shapes are in each docstring, lengths in metres,
angles in radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .body import BodyDims
from .joints import JOINT_INDEX
from .sample_counts import limb_points

#: limb index -> (standard-joint indices of root, middle, end)
LIMB_JOINT_INDEX = tuple((JOINT_INDEX[f"{s}_shoulder"], JOINT_INDEX[f"{s}_elbow"], JOINT_INDEX[f"{s}_hand"])
                         for s in "lr") + \
    tuple((JOINT_INDEX[f"{s}_hip"], JOINT_INDEX[f"{s}_knee"], JOINT_INDEX[f"{s}_foot"]) for s in "lr")
ARMS, LEGS = (0, 1), (2, 3)
UP = np.array([0.0, 0.0, 1.0])


def normalize(v: np.ndarray) -> np.ndarray:
    """Unit vector(s) along the last axis; zero vectors stay zero."""
    if v.ndim == 1 and v.shape[0] == 3:      # the common case in Python floats (docs/fitting.md)
        x, y, z = v.tolist()
        n = math.sqrt(x * x + y * y + z * z)
        return v / n if n > 0 else v * 0.0
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def limb_lengths(dims: BodyDims) -> np.ndarray:
    """(4, 2) constant layer-2 lengths (upper, lower) per limb in LIMB_NAMES order, metres.

    The leg's lower segment runs from the knee to the foot centre (``segments.shank``)."""
    s = dims.segments
    return np.array([[s.upper_arm, s.forearm]] * 2 + [[s.thigh, s.shank]] * 2)


def limb_radii(dims: BodyDims) -> np.ndarray:
    """(4, 2) radii (upper, lower) of the limb volumes per limb, metres."""
    r = dims.radii
    return np.array([[r.upper_arm, r.forearm]] * 2 + [[r.thigh, r.shank]] * 2)


def bend_angle(d: float | np.ndarray, upper: float, lower: float) -> np.ndarray:
    """Flexion ``phi`` (0 = straight) of a two-segment limb whose ends are ``d`` apart, by the
    cosine theorem; ``d`` is clamped to the reachable range [|upper - lower|, upper + lower]."""
    if isinstance(d, float):
        d = min(max(d, abs(upper - lower)), upper + lower)
        cos_inner = (upper * upper + lower * lower - d * d) / (2.0 * upper * lower)
        return math.pi - math.acos(min(max(cos_inner, -1.0), 1.0))
    d = np.clip(d, abs(upper - lower), upper + lower)
    cos_inner = (upper * upper + lower * lower - d * d) / (2.0 * upper * lower)
    return math.pi - np.arccos(np.clip(cos_inner, -1.0, 1.0))


def elbow_circle(d: float, upper: float, lower: float) -> tuple[float, float]:
    """(x, r): the elbow circle's centre at ``x`` along the root-to-end axis and its radius,
    for ends ``d`` apart (clamped to the reachable range, and to at least 1e-9)."""
    d = min(max(d, abs(upper - lower) + 1e-9, 1e-9), upper + lower)
    x = (upper * upper - lower * lower + d * d) / (2.0 * d)
    return x, math.sqrt(max(upper * upper - x * x, 0.0))


def rho_basis(axis: np.ndarray, reference: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(e0, e1): ``reference`` made orthogonal to the unit ``axis`` (``fallback`` where the
    two are within ~8 degrees of parallel), and ``axis x e0``. All (3,)."""
    e0 = reference - (reference @ axis) * axis
    n = math.sqrt(e0 @ e0)
    if n < 0.15:
        e0 = fallback - (fallback @ axis) * axis
        n = math.sqrt(e0 @ e0)
    e0 = e0 / n
    return e0, cross(axis, e0)


def limb_reference(limb: int, torso: np.ndarray, pelvis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(reference, fallback) directions (3,) of ``rho`` for a limb (module docstring)."""
    if limb in ARMS:
        return -torso[:, 1], torso[:, 2]
    return pelvis[:, 1], pelvis[:, 2]


@dataclass
class LimbPose:
    """One layer-2 limb in the world: ``root``, ``middle`` (elbow/knee), ``end`` (3,) metres,
    ``phi``, ``rho`` radians, ``hinge`` (3,) unit, ``reach`` = layer-1 length / (upper + lower)."""

    root: np.ndarray
    middle: np.ndarray
    end: np.ndarray
    phi: float
    rho: float
    hinge: np.ndarray
    reach: float


def place_limb(root: np.ndarray, target: np.ndarray, rho: float, upper: float, lower: float,
               e_ref: np.ndarray, e_fallback: np.ndarray) -> LimbPose:
    """Layer 2 of one limb: the elbow at angle ``rho`` on its circle, the end on the segment
    from the elbow toward ``target`` at the constant ``lower`` length (equal to ``target``
    whenever it is reachable). ``root``, ``target``, ``e_ref``, ``e_fallback``: (3,)."""
    v = target - root
    d = math.sqrt(v @ v)
    if d < 1e-9:
        axis = -e_fallback
    else:
        axis = v / d
    e0, e1 = rho_basis(axis, e_ref, e_fallback)
    x, r = elbow_circle(d, upper, lower)
    u = math.cos(rho) * e0 + math.sin(rho) * e1
    middle = root + x * axis + r * u
    to_end = target - middle
    n = math.sqrt(to_end @ to_end)
    end = middle + lower * (to_end / n if n > 1e-12 else axis)
    hinge = cross(u, axis)
    return LimbPose(root, middle, end, float(bend_angle(d, upper, lower)), float(rho),
                    hinge / math.sqrt(hinge @ hinge), d / (upper + lower))


def rho_of_middle(root: np.ndarray, end: np.ndarray, middle: np.ndarray,
                  e_ref: np.ndarray, e_fallback: np.ndarray) -> float:
    """The ``rho`` of a given elbow/knee position (3,) on the limb root -> end (the angle of its
    offset from the axis): the inverse of :func:`place_limb` for exact limbs."""
    axis = normalize(end - root)
    e0, e1 = rho_basis(axis, e_ref, e_fallback)
    w = middle - root
    w = w - (w @ axis) * axis
    return math.atan2(float(w @ e1), float(w @ e0))


def cylinder_offsets(samples: int) -> np.ndarray:
    """Unit cylinder sample pattern (samples, 3): columns (t along the segment in (0, 1), radius
    fraction in (0, 1], angle) for one limb structure (both segments): the first
    ``samples // 2`` rows for the upper segment, the rest for the lower one, each half spread
    over its whole segment, deterministic and even (golden-angle spiral over the length, radii
    at sqrt-spaced fractions so that the samples fill the cross-section evenly).
    :func:`limb_samples` places them. Why both halves cover their whole segment:
    docs/fitting.md, "Why these settings" (``samples``)."""
    if samples < 2:
        raise ValueError(f"cylinder_offsets: expected at least 2 samples (both segments), got {samples}")
    upper = samples // 2
    return np.concatenate([_segment_pattern(upper), _segment_pattern(samples - upper)])


def _segment_pattern(n: int) -> np.ndarray:
    """(n, 3) rows of :func:`cylinder_offsets` spread over one segment."""
    k = np.arange(n)
    t = (k + 0.5) / n
    radius = np.sqrt(((k * 7) % n + 0.5) / n)
    angle = (k * 2.399963229728653) % (2 * math.pi)
    return np.stack([t, radius, angle], 1)


def limb_samples(pose: "LimbPose", radii, pattern: np.ndarray) -> np.ndarray:
    """Cylinder samples (P, 3) of one placed limb: the first ``P // 2`` rows of ``pattern``
    (:func:`cylinder_offsets`) around the upper segment (radius ``radii[0]``), the rest around
    the lower one (``radii[1]``); compiled (:func:`hullmocap.skeleton.sample_counts.limb_points`)."""
    return limb_points(pose.root, pose.middle, pose.end, pose.hinge, radii, pattern)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of (..., 3) arrays (numpy's np.cross costs ten times more on small ones)."""
    if a.ndim == 1 and b.ndim == 1:
        (a0, a1, a2), (b0, b1, b2) = a.tolist(), b.tolist()
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)
