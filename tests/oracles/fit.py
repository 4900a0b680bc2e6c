"""Oracles of the rho search's counts and samples (:mod:`hullmocap.fit.fitter`,
:mod:`hullmocap.skeleton.sample_counts`): the limb placed anew for every angle, and the turned
samples counted in numpy."""

from __future__ import annotations

import math

import numpy as np

from hullmocap.fit.fitter import Occupancy, SkeletonFitter, _Cylinder, _Turning
from hullmocap.skeleton.model import LimbPose, cross, limb_samples, place_limb


def counts_slow(fitter: SkeletonFitter, limb, root, target, upper, lower, ref, fb, xi,
                occ: Occupancy) -> np.ndarray:
    """The rho search's counts (len(xi),) int of ``fitter``: the limb placed anew at each angle
    of ``xi`` and its samples looked up one angle at a time."""
    return np.array([occ.inside(limb_samples(place_limb(root, target, float(a), upper, lower, ref, fb),
                                             fitter.radii[limb], fitter.pattern)).sum() for a in xi])


def counts_numpy(turn: _Turning, xi: np.ndarray, occ: Occupancy,
                 exclude: _Cylinder | None = None) -> np.ndarray:
    """:meth:`hullmocap.fit.fitter._Turning.counts` in numpy: the samples turned to every angle
    at once (A, P, 3), looked up, those in ``exclude`` taken out."""
    c, s = np.cos(xi)[:, None, None], np.sin(xi)[:, None, None]
    pts = turn.root + turn.along + c * turn.perp + s * turn.side      # (A, P, 3)
    inside = occ.inside(pts)
    if exclude is not None:
        inside &= ~exclude.contains(pts)
    return inside.sum(axis=1)


def cylinder_points(a: np.ndarray, b: np.ndarray, radius: float, pattern: np.ndarray,
                    normal: np.ndarray) -> np.ndarray:
    """World points (P, 3) of a cylinder pattern (P, 3) (rows t, radius share, angle, as
    :func:`hullmocap.skeleton.model.cylinder_offsets`) around the segment a -> b (both (3,)),
    its angles measured from ``normal`` (3,), a unit vector orthogonal to the segment."""
    axis = b - a
    length = math.sqrt(axis @ axis)
    axis = axis / length if length > 0 else axis
    q = cross(axis, normal)
    t, rf, ang = pattern[:, 0], pattern[:, 1], pattern[:, 2]
    radial = np.cos(ang)[:, None] * normal + np.sin(ang)[:, None] * q
    return a + (t * length)[:, None] * axis + (radius * rf)[:, None] * radial


def limb_samples_numpy(pose: LimbPose, radii, pattern: np.ndarray) -> np.ndarray:
    """:func:`hullmocap.skeleton.model.limb_samples` from :func:`cylinder_points`: the first
    half of ``pattern`` around the upper segment, the rest around the lower one."""
    half = len(pattern) // 2
    return np.concatenate([
        cylinder_points(pose.root, pose.middle, radii[0], pattern[:half], pose.hinge),
        cylinder_points(pose.middle, pose.end, radii[1], pattern[half:], pose.hinge)])
