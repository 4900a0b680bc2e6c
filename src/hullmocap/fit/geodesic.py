"""Which seed each occupied voxel is nearest to, measured along the hull (geodesic distance).

The feet's hull check (:mod:`hullmocap.fit.hull_feet`) asks which hip a foot's component hangs
from: flooding the hull below the hips from the two hip joints at once, each voxel takes the
label of the front that reaches it first, so the voxels of a leg take its own hip's label even
where the two legs touch at the knees or the feet (the other hip's front has the detour across
to make). Euclidean nearness cannot tell that: in a narrow gait the feet pass 4-10 cm apart.

:func:`seed_labels` is a breadth-first search from all seeds at once over face-adjacent
(6-connected) voxels: a path's length is its number of face steps. Face adjacency matters: two
legs that touch only along an edge or a corner of their voxels are not connected, and the
26-neighbour Euclidean metric (Dijkstra, steps of 1, sqrt 2, sqrt 3) lets one hip's front leak
into the other leg there (docs/fitting.md, "Why these settings"). Written by hand with numba: scipy's
``csgraph.dijkstra(..., min_only=True)`` labels the same (the tests' oracle,
``tests/oracles/geodesic.py``) but has a voxel graph built every frame; :func:`seed_votes` does
the box, the seeds, the flood and the count in one compiled call (the times: docs/fitting.md,
"Why these settings").
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["seed_labels", "seed_votes"]

#: the 6 face-neighbour offsets
STEPS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.int64)


def seed_labels(mask: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """Labels (X, Y, Z) int8 of ``mask`` (X, Y, Z) bool: for each True voxel the index + 1 of
    the seed it is geodesically nearest to, 0 where no seed reaches it (or off the mask).
    ``seeds``: (S, 3) int voxel indices (at most 127); a seed off the mask or off the grid
    floods nothing; where two seeds share a voxel the first one has it."""
    if mask.dtype != np.bool_:                   # (a bool view, a slice of the hull, is not copied)
        mask = mask.astype(np.bool_)
    return _flood(mask, _checked_seeds(seeds), STEPS)


def _checked_seeds(seeds) -> np.ndarray:
    seeds = np.asarray(seeds, np.int64).reshape(-1, 3)
    if len(seeds) > 127:                          # the labels are int8
        raise ValueError(f"seed_labels: at most 127 seeds, got {len(seeds)}")
    return seeds


@njit(cache=True)
def _flood(mask, seeds, steps):
    nx, ny, nz = mask.shape
    labels = np.zeros(mask.shape, np.int8)
    queue = np.empty((int(mask.sum()) + 1, 3), np.int64)
    head = tail = 0
    for s in range(seeds.shape[0]):
        i, j, k = seeds[s, 0], seeds[s, 1], seeds[s, 2]
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz and mask[i, j, k] and labels[i, j, k] == 0:
            labels[i, j, k] = s + 1
            queue[tail, 0], queue[tail, 1], queue[tail, 2] = i, j, k
            tail += 1
    while head < tail:
        i, j, k = queue[head, 0], queue[head, 1], queue[head, 2]
        head += 1
        lab = labels[i, j, k]
        for q in range(steps.shape[0]):
            a, b, c = i + steps[q, 0], j + steps[q, 1], k + steps[q, 2]
            if 0 <= a < nx and 0 <= b < ny and 0 <= c < nz and mask[a, b, c] and labels[a, b, c] == 0:
                labels[a, b, c] = lab
                queue[tail, 0], queue[tail, 1], queue[tail, 2] = a, b, c
                tail += 1
    return labels


def seed_votes(occupancy: np.ndarray, lo, hi, seeds: np.ndarray, points: np.ndarray, groups: np.ndarray,
               n_groups: int) -> np.ndarray:
    """What :func:`seed_labels` says of groups of voxels, in one compiled pass: the labels of
    ``occupancy[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]`` flooded from ``seeds`` (S, 3) int grid
    indices (each moved to the nearest occupied voxel within 2 of it when it is not one itself;
    none there: it floods nothing), counted at ``points`` (N, 3) int grid indices by their
    ``groups`` (N,) int in [0, n_groups): (n_groups, S + 1) int, column 0 the points unreached
    or outside the box."""
    return _votes(occupancy, np.asarray(lo, np.int64), np.asarray(hi, np.int64),
                  _checked_seeds(seeds), np.asarray(points, np.int64).reshape(-1, 3),
                  np.asarray(groups, np.int64), int(n_groups), STEPS)


@njit(cache=True)
def _votes(occupancy, lo, hi, seeds, points, groups, n_groups, steps):
    mask = occupancy[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
    nx, ny, nz = mask.shape
    moved = seeds - lo
    for s in range(moved.shape[0]):
        i, j, k = moved[s, 0], moved[s, 1], moved[s, 2]
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz and mask[i, j, k]:
            continue
        best, bi, bj, bk = 1 << 30, -1, -1, -1
        for a in range(max(i - 2, 0), min(i + 3, nx)):
            for b in range(max(j - 2, 0), min(j + 3, ny)):
                for c in range(max(k - 2, 0), min(k + 3, nz)):
                    d = (a - i) ** 2 + (b - j) ** 2 + (c - k) ** 2
                    if mask[a, b, c] and d < best:
                        best, bi, bj, bk = d, a, b, c
        moved[s, 0], moved[s, 1], moved[s, 2] = bi, bj, bk
    labels = _flood(mask, moved, steps)
    counts = np.zeros((n_groups, seeds.shape[0] + 1), np.int64)
    for q in range(points.shape[0]):
        i, j, k = points[q, 0] - lo[0], points[q, 1] - lo[1], points[q, 2] - lo[2]
        lab = 0
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz:
            lab = labels[i, j, k]
        counts[groups[q], lab] += 1
    return counts
