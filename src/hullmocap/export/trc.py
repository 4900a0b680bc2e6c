"""``joints.trc``: the 15 joint centres as an OpenSim marker file (TRC, PathFileType 4).

Layout (docs/formats.md, "joints.trc"), tab-separated, as OpenSim's TRCFileAdapter writes and
reads it::

    PathFileType  4  (X/Y/Z)  joints.trc
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    30.0  30.0  F  15  mm  30.0  1  F
    Frame#  Time  head  <tab><tab>  neck  ...
    <tab><tab>  X1  Y1  Z1  X2  ...  Z15
    (empty line)
    1  0.00000000  x  y  z  ...

**Y up, millimetres**: a world point ``(x, y, z)`` (Z up, metres) is written
``1000 * (x, z, -y)``, the axis map of ``motion.bvh``. Frames are numbered from 1, times are
``(frame - 1) / fps`` seconds. A marker with any non-finite coordinate in a frame is written
as three empty fields (OpenSim reads them as NaN). Every value is followed by a tab, as in
OpenSim's own files, so that a missing last marker still has its three fields.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hullmocap.fileio import atomic_write_text
from hullmocap.skeleton.joints import JOINT_NAMES
from hullmocap.validate import as_array, positive

from .bvh import BVH_FROM_WORLD

__all__ = ["write_trc"]

#: decimals of the coordinates (millimetres) and of the times (seconds)
MM_DECIMALS = 4
TIME_DECIMALS = 8


def write_trc(path: str | os.PathLike, positions, fps: float,
              names: tuple[str, ...] | list[str] = JOINT_NAMES) -> None:
    """Write marker positions as a TRC file atomically.

    Parameters
    ----------
    path : path of the file (its folder is created); its name goes into the first line.
    positions : (F, M, 3) float array, metres, world axes (Z up)
        F >= 1 frames of M markers; NaN marks a missing marker (written as empty fields),
        infinities are refused.
    fps : float
        Frames per second (DataRate, CameraRate and OrigDataRate).
    names : M marker names
        Default the 15 standard joints (``JOINT_NAMES``); non-empty, distinct, without tabs,
        line breaks or surrounding spaces.
    """
    p = as_array(positions, "positions", (None, None, 3), finite=False)
    if np.isinf(p).any():
        raise ValueError("positions: expected finite numbers or NaN (missing), got infinities")
    F, M = p.shape[:2]
    if F == 0 or M == 0:
        raise ValueError(f"positions: expected at least one frame and one marker, got {p.shape}")
    fps = positive(fps, "fps")
    names = _names(names, M)
    mm = 1000.0 * p @ BVH_FROM_WORLD.T
    missing = ~np.isfinite(mm).all(axis=-1)                   # (F, M)
    rate = repr(fps)
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{Path(path).name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
        "OrigDataStartFrame\tOrigNumFrames",
        f"{rate}\t{rate}\t{F}\t{M}\tmm\t{rate}\t1\t{F}",
        "Frame#\tTime\t" + "".join(f"{n}\t\t\t" for n in names),
        "\t\t" + "".join(f"X{k}\tY{k}\tZ{k}\t" for k in range(1, M + 1)),
        "",
    ]
    mm = np.round(np.where(missing[..., None], 0.0, mm), MM_DECIMALS) + 0.0   # no "-0.0"
    for f in range(F):
        fields = [f"{f + 1}", f"{f / fps:.{TIME_DECIMALS}f}"]
        for k in range(M):
            fields += ["", "", ""] if missing[f, k] else \
                [f"{v:.{MM_DECIMALS}f}" for v in mm[f, k]]
        lines.append("".join(x + "\t" for x in fields))
    atomic_write_text(path, "\n".join(lines) + "\n")


def _names(names, count: int) -> tuple[str, ...]:
    if isinstance(names, str) or not all(isinstance(n, str) for n in names):
        raise ValueError(f"names: expected {count} marker names (strings), got {names!r}")
    names = tuple(names)
    if len(names) != count:
        raise ValueError(f"names: expected {count} names (one per marker of positions), "
                         f"got {len(names)}")
    for n in names:
        if not n or n != n.strip() or any(c in n for c in "\t\r\n"):
            raise ValueError(f"names: expected non-empty names without tabs, line breaks or "
                             f"surrounding spaces, got {n!r}")
    if len(set(names)) < len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"names: expected distinct names, got {', '.join(dup)} twice")
    return names
