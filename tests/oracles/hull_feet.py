"""Oracles of :mod:`hullmocap.fit.hull_feet`: the low hull's box and its foot components in
plain numpy."""

from __future__ import annotations

import numpy as np

from hullmocap.fit.hull_feet import FootComponent, HullFeetSettings, _low_labels
from hullmocap.hull.grid import VoxelGrid


def low_box_reference(occupancy: np.ndarray, nz: int) -> tuple[int, int, int, int] | None:
    """:func:`hullmocap.fit.hull_feet.low_box` in numpy (the footprint of the lowest ``nz``
    layers, then its extent)."""
    footprint = occupancy[:, :, :nz].any(axis=2)
    xs, ys = np.flatnonzero(footprint.any(axis=1)), np.flatnonzero(footprint.any(axis=0))
    if len(xs) == 0:
        return None
    return int(xs[0]), int(xs[-1]) + 1, int(ys[0]), int(ys[-1]) + 1


def foot_components_reference(occupancy: np.ndarray, grid: VoxelGrid, slab_m: float,
                              settings: HullFeetSettings, centre_height: float) -> list[FootComponent]:
    """:func:`hullmocap.fit.hull_feet.foot_components` in numpy, component by component."""
    low = _low_labels(occupancy, grid, slab_m)
    if low is None:
        return []
    labels, n, origin, x0, y0 = low
    size = grid.voxel_size
    counts = np.bincount(labels.ravel(), minlength=n + 1)
    keep = [c for c in range(1, n + 1) if counts[c] * size ** 3 >= settings.min_volume]
    ijk = np.argwhere(labels > 0)
    lab = labels[tuple(ijk.T)]
    out = []
    for c in sorted(keep, key=lambda c: -counts[c]):
        sel = ijk[lab == c]
        pts = origin + (sel + 0.5) * size
        zmin = float(pts[:, 2].min())
        sole = pts[pts[:, 2] <= zmin + settings.sole]
        bottom = zmin - size / 2
        foot = np.array([*sole[:, :2].sum(axis=0) / len(sole), bottom + centre_height])
        out.append(FootComponent(pts, sole, foot, bottom, voxels=sel + np.array([x0, y0, 0])))
    return out
