"""``motion.bvh``: the standard skeleton's motion as a Biovision Hierarchy file.

Layout (docs/formats.md, "motion.bvh"): the hierarchy of
:mod:`hullmocap.skeleton.standard` in its T-pose, **Y up, metres**. A world point
``(x, y, z)`` (Z up) is written ``(x, z, -y)``, so that Blender's BVH importer with its
default settings (Y up, -Z forward, scale 1) puts every joint back at its world position.
Hips has 6 channels ``Xposition Yposition Zposition Zrotation Xrotation Yrotation``, every
other joint 3, ``Zrotation Xrotation Yrotation``: the local rotation, in BVH axes, is
``Rz(z) @ Rx(x) @ Ry(y)`` (intrinsic ZXY, degrees). Hips' OFFSET is zero, so readers that add
the position channels to the offset and readers that replace it agree.
"""

from __future__ import annotations

import os

import numpy as np

from hullmocap.fileio import atomic_write_text
from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.standard import (
    BVH_JOINTS,
    BVH_PARENTS,
    END_SITES,
    check_rotations,
    end_site_offsets,
    local_rotations,
    rest_offsets,
)
from hullmocap.validate import as_array, positive

__all__ = ["write_bvh", "BVH_FROM_WORLD", "euler_zxy", "matrix_zxy"]

#: world (Z up) to BVH (Y up) axes: bvh = BVH_FROM_WORLD @ world = (x, z, -y)
BVH_FROM_WORLD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
#: decimals written: positions and offsets in metres, angles in degrees
POSITION_DECIMALS = 9
ANGLE_DECIMALS = 6
_ROOT_CHANNELS = "Xposition Yposition Zposition Zrotation Xrotation Yrotation"
_JOINT_CHANNELS = "Zrotation Xrotation Yrotation"
#: below this cos(x) the Euler decomposition is at gimbal lock and sets z = 0
_LOCK = 1e-12


def euler_zxy(r: np.ndarray) -> np.ndarray:
    """(..., 3) angles (z, x, y) in radians with ``r = Rz(z) @ Rx(x) @ Ry(y)``, for (..., 3, 3)
    rotation matrices.

    x in [-pi/2, pi/2], z and y in (-pi, pi]. Found in sequence, so that the matrix rebuilt
    from them is ``r`` to rounding even next to gimbal lock (x = +-pi/2): x from
    ``atan2(r21, hypot(r20, r22))``, z from the second column (0 at the lock itself, where only
    z + y or z - y is defined), then y from ``Rx(x).T @ Rz(z).T @ r``, which absorbs any error
    of z.
    """
    r = np.asarray(r, dtype=np.float64)
    x = np.arctan2(r[..., 2, 1], np.hypot(r[..., 2, 0], r[..., 2, 2]))
    locked = np.hypot(r[..., 0, 1], r[..., 1, 1]) < _LOCK
    z = np.where(locked, 0.0, np.arctan2(-r[..., 0, 1], r[..., 1, 1]))
    m = np.swapaxes(_rx(x), -1, -2) @ np.swapaxes(_rz(z), -1, -2) @ r
    y = np.arctan2(m[..., 0, 2], m[..., 0, 0])
    return np.stack([z, x, y], axis=-1)


def matrix_zxy(angles: np.ndarray) -> np.ndarray:
    """(..., 3, 3) ``Rz(z) @ Rx(x) @ Ry(y)`` of (..., 3) angles (z, x, y) in radians."""
    a = np.asarray(angles, dtype=np.float64)
    return _rz(a[..., 0]) @ _rx(a[..., 1]) @ _ry(a[..., 2])


def _elementary(a: np.ndarray, i: int, j: int, k: int) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(np.shape(a) + (3, 3))
    m[..., k, k] = 1.0
    m[..., i, i], m[..., j, j], m[..., i, j], m[..., j, i] = c, c, -s, s
    return m


def _rx(a):
    return _elementary(a, 1, 2, 0)


def _ry(a):
    return _elementary(a, 2, 0, 1)


def _rz(a):
    return _elementary(a, 0, 1, 2)


def write_bvh(path: str | os.PathLike, root_positions, global_rotations, dims: BodyDims,
              fps: float) -> None:
    """Write ``motion.bvh`` atomically.

    Parameters
    ----------
    path : path of the file to write (its folder is created).
    root_positions : (F, 3) float array, metres, world axes
        The Hips (pelvis) position per frame, F >= 1, finite.
    global_rotations : (F, J, 3, 3) float array
        ``world_from_rest`` rotations of :data:`~hullmocap.skeleton.standard.BVH_JOINTS`, as
        :func:`~hullmocap.skeleton.standard.standard_rotations` returns them (orthonormal
        within 1e-5; they are re-orthonormalized).
    dims : BodyDims
        The rest offsets of the hierarchy.
    fps : float
        Frames per second; ``Frame Time`` is ``1 / fps``.
    """
    root = as_array(root_positions, "root_positions", (None, 3))
    if not len(root):
        raise ValueError("root_positions: expected at least one frame, got 0")
    F, J = len(root), len(BVH_JOINTS)
    g = check_rotations(global_rotations, "global_rotations", (F, J))
    fps = positive(fps, "fps")
    if not isinstance(dims, BodyDims):
        raise ValueError(f"dims: expected a hullmocap.skeleton.body.BodyDims, got {type(dims).__name__}")
    m = BVH_FROM_WORLD
    local = m @ local_rotations(g) @ m.T                      # (F, J, 3, 3), BVH axes
    angles = np.degrees(euler_zxy(local)).reshape(F, 3 * J)
    values = np.concatenate([root @ m.T, angles], axis=1)
    lines = ["HIERARCHY"]
    _hierarchy(0, 0, rest_offsets(dims) @ m.T, end_site_offsets() @ m.T, lines)
    lines += ["MOTION", f"Frames: {F}", f"Frame Time: {1.0 / fps!r}"]
    pos_fmt, ang_fmt = f"%.{POSITION_DECIMALS}f", f"%.{ANGLE_DECIMALS}f"
    row_fmt = " ".join([pos_fmt] * 3 + [ang_fmt] * (3 * J))
    values[:, :3] = np.round(values[:, :3], POSITION_DECIMALS) + 0.0   # no "-0.000"
    values[:, 3:] = np.round(values[:, 3:], ANGLE_DECIMALS) + 0.0
    lines += [row_fmt % tuple(row) for row in values]
    atomic_write_text(path, "\n".join(lines) + "\n")


def _hierarchy(j: int, depth: int, offsets: np.ndarray, ends: np.ndarray,
               lines: list[str]) -> None:
    """Append joint ``j`` and its subtree (BVH axes offsets) to ``lines``."""
    pad, inner = "\t" * depth, "\t" * (depth + 1)
    lines.append(f"{pad}{'ROOT' if j == 0 else 'JOINT'} {BVH_JOINTS[j]}")
    lines.append(f"{pad}{{")
    lines.append(f"{inner}OFFSET {_vec(offsets[j])}")
    channels = _ROOT_CHANNELS if j == 0 else _JOINT_CHANNELS
    lines.append(f"{inner}CHANNELS {len(channels.split())} {channels}")
    for child, parent in enumerate(BVH_PARENTS):
        if parent == j:
            _hierarchy(child, depth + 1, offsets, ends, lines)
    for (name, _), end in zip(END_SITES, ends):
        if name == BVH_JOINTS[j]:
            lines += [f"{inner}End Site", f"{inner}{{", f"{inner}\tOFFSET {_vec(end)}",
                      f"{inner}}}"]
    lines.append(f"{pad}}}")


def _vec(v: np.ndarray) -> str:
    return " ".join(f"{x:.{POSITION_DECIMALS}f}" for x in np.round(v, POSITION_DECIMALS) + 0.0)
