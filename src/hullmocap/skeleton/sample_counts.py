"""How many of a limb's cylinder samples fall in occupied voxels: the inner loop of the rho
search (paper section 7.3; :mod:`hullmocap.fit.fitter`).

The search counts a limb's samples (64) inside the hull at 16 angles per limb and frame, and
once more at the result; the arms' samples inside the torso's cylinder do not count
(``torso_exclusion``). In numpy each count is a chain of small array operations over
(angles, samples, 3) whose overhead, not their arithmetic, sets its time; one compiled pass
does it (the times: docs/fitting.md, "Why these settings").
Written by hand with numba because no library counts turned points in a voxel grid. The
points are formed as :class:`hullmocap.fit.fitter._Turning` forms them in numpy (``root + along +
cos * perp + sin * side``, the cosines and sines computed by numpy), and looked up as
:meth:`hullmocap.fit.fitter.Occupancy.inside` looks them up, so the counts are the same to the bit
(tested against the numpy form and against the oracle that places the limb anew per angle).

The samples themselves are placed by compiled code too (:func:`limb_points`, the numpy form
being the tests' oracle, ``tests/oracles/fit.py``, per segment, equal to 1e-15 m; and
:func:`turning_parts`, the decomposition :class:`hullmocap.fit.fitter._Turning` turns): a dozen small
array operations per call in numpy, one compiled call.

``exclude``: (8,) float, the torso cylinder as (top x, y, z, axis x, y, z, length, radius^2)
with a unit axis, or an empty array for none: a point counts only outside it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["turned_counts", "points_inside", "limb_points", "turning_parts", "NO_EXCLUSION"]

#: ``exclude`` for no excluded volume
NO_EXCLUSION = np.zeros(0)


def turned_counts(root, along, perp, side, xi, flat, origin, size, shape, exclude=NO_EXCLUSION) -> np.ndarray:
    """(A,) int: per angle of ``xi`` (A,) radians, the samples ``root + along + cos(xi) perp +
    sin(xi) side`` (``root`` (3,), the others (P, 3) metres) that fall in an occupied voxel of
    ``flat`` (the occupancy, C order, flattened; grid ``origin`` (3,), voxel ``size``, ``shape``
    (3,) int) and outside ``exclude`` (module docstring)."""
    xi = np.asarray(xi, float)
    return _turned(root, along, perp, side, np.cos(xi), np.sin(xi), flat, origin, size,
                   np.asarray(shape, np.int64), exclude)


def points_inside(points, flat, origin, size, shape, exclude=NO_EXCLUSION) -> int:
    """How many of ``points`` (P, 3) metres fall in an occupied voxel and outside ``exclude``."""
    one = np.ones(1)
    zero = np.zeros((len(points), 3))
    return int(_turned(np.zeros(3), np.ascontiguousarray(points, float), zero, zero, one, one - 1.0,
                       flat, origin, size, np.asarray(shape, np.int64), exclude)[0])


@njit(cache=True)
def _turned(root, along, perp, side, cos, sin, flat, origin, size, shape, exclude):
    n_angles, n_points = cos.shape[0], along.shape[0]
    s1, s2 = shape[1] * shape[2], shape[2]
    excluding = exclude.shape[0] == 8
    out = np.zeros(n_angles, np.int64)
    for a in range(n_angles):
        c, s = cos[a], sin[a]
        count = 0
        for p in range(n_points):
            x = root[0] + along[p, 0] + c * perp[p, 0] + s * side[p, 0]
            y = root[1] + along[p, 1] + c * perp[p, 1] + s * side[p, 1]
            z = root[2] + along[p, 2] + c * perp[p, 2] + s * side[p, 2]
            i = int(np.floor((x - origin[0]) / size))
            j = int(np.floor((y - origin[1]) / size))
            k = int(np.floor((z - origin[2]) / size))
            if i < 0 or j < 0 or k < 0 or i >= shape[0] or j >= shape[1] or k >= shape[2]:
                continue
            if not flat[i * s1 + j * s2 + k]:
                continue
            if excluding:
                rx, ry, rz = x - exclude[0], y - exclude[1], z - exclude[2]
                t = rx * exclude[3] + ry * exclude[4] + rz * exclude[5]
                px, py, pz = rx - t * exclude[3], ry - t * exclude[4], rz - t * exclude[5]
                if 0.0 <= t <= exclude[6] and px * px + py * py + pz * pz <= exclude[7]:
                    continue
            count += 1
        out[a] = count
    return out


def limb_points(root, middle, end, hinge, radii, pattern) -> np.ndarray:
    """Cylinder samples (P, 3) of a placed limb (:func:`hullmocap.skeleton.model.limb_samples`): the
    first ``P // 2`` rows of ``pattern`` (P, 3) around root -> middle (radius ``radii[0]``), the
    rest around middle -> end (``radii[1]``), angles measured from ``hinge`` (3,) unit."""
    out = np.empty((len(pattern), 3))
    _limb_points(np.asarray(root, float), np.asarray(middle, float), np.asarray(end, float),
                 np.asarray(hinge, float), float(radii[0]), float(radii[1]), pattern, out)
    return out


@njit(cache=True)
def _limb_points(root, middle, end, hinge, r_upper, r_lower, pattern, out):
    half = pattern.shape[0] // 2
    for seg in range(2):
        a, b = (root, middle) if seg == 0 else (middle, end)
        radius = r_upper if seg == 0 else r_lower
        ax, ay, az = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        length = np.sqrt(ax * ax + ay * ay + az * az)
        if length > 0:
            ax, ay, az = ax / length, ay / length, az / length
        qx = ay * hinge[2] - az * hinge[1]                    # axis x hinge
        qy = az * hinge[0] - ax * hinge[2]
        qz = ax * hinge[1] - ay * hinge[0]
        lo, hi = (0, half) if seg == 0 else (half, pattern.shape[0])
        for p in range(lo, hi):
            along = pattern[p, 0] * length
            c, s = np.cos(pattern[p, 2]), np.sin(pattern[p, 2])
            r = radius * pattern[p, 1]
            out[p, 0] = a[0] + along * ax + r * (c * hinge[0] + s * qx)
            out[p, 1] = a[1] + along * ay + r * (c * hinge[1] + s * qy)
            out[p, 2] = a[2] + along * az + r * (c * hinge[2] + s * qz)


def turning_parts(points, root, end):
    """(along, perp, side), each (P, 3): ``points`` (P, 3) relative to ``root`` (3,) split
    into the part along the unit axis root -> ``end`` and the part across it, and that part
    turned 90 degrees about the axis (axis x perp): the samples at angle xi about the axis
    are ``root + along + cos(xi) perp + sin(xi) side``."""
    n = len(points)
    along, perp, side = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    _turning_parts(np.ascontiguousarray(points, float), np.asarray(root, float), np.asarray(end, float),
                   along, perp, side)
    return along, perp, side


@njit(cache=True)
def _turning_parts(points, root, end, along, perp, side):
    ax, ay, az = end[0] - root[0], end[1] - root[1], end[2] - root[2]
    length = np.sqrt(ax * ax + ay * ay + az * az)
    if length > 0:                         # (a limb folded onto its root: nothing to turn about)
        ax, ay, az = ax / length, ay / length, az / length
    for p in range(points.shape[0]):
        vx, vy, vz = points[p, 0] - root[0], points[p, 1] - root[1], points[p, 2] - root[2]
        t = vx * ax + vy * ay + vz * az
        along[p, 0], along[p, 1], along[p, 2] = t * ax, t * ay, t * az
        px, py, pz = vx - t * ax, vy - t * ay, vz - t * az
        perp[p, 0], perp[p, 1], perp[p, 2] = px, py, pz
        side[p, 0] = ay * pz - az * py
        side[p, 1] = az * px - ax * pz
        side[p, 2] = ax * py - ay * px
