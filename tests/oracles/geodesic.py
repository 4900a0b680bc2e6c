"""Oracle of :func:`hullmocap.fit.geodesic.seed_labels`: scipy's multi-source Dijkstra on the
graph of the voxels and their face neighbours."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from hullmocap.fit.geodesic import STEPS


def seed_labels_slow(mask: np.ndarray, seeds: np.ndarray) -> np.ndarray:
    """:func:`hullmocap.fit.geodesic.seed_labels` by scipy's multi-source Dijkstra on
    :func:`voxel_graph` (unit edges). Ties between seeds at the same distance may be broken
    differently; everything else is the same."""
    graph, index = voxel_graph(mask)
    seeds = np.asarray(seeds, np.int64).reshape(-1, 3)
    nodes, which = [], []
    for s, (i, j, k) in enumerate(seeds):
        inside = all(0 <= v < n for v, n in zip((i, j, k), mask.shape))
        if inside and index[i, j, k] >= 0 and index[i, j, k] not in nodes:
            nodes.append(int(index[i, j, k]))
            which.append(s)
    labels = np.zeros(mask.shape, np.int8)
    if not nodes:
        return labels
    dist, _, sources = dijkstra(graph, directed=False, indices=nodes, min_only=True, return_predecessors=True)
    seed_of = dict(zip(nodes, which))
    lab = np.array([seed_of[int(x)] + 1 if np.isfinite(v) else 0 for x, v in zip(sources, dist)], np.int8)
    labels[index >= 0] = lab[index[index >= 0]]
    return labels


def voxel_graph(mask: np.ndarray):
    """(sparse graph of the True voxels of ``mask`` and their face neighbours, unit edges;
    index (X, Y, Z) int of each voxel's node, -1 off the mask)."""
    mask = np.asarray(mask, bool)
    index = -np.ones(mask.shape, np.int64)
    ijk = np.argwhere(mask)
    index[tuple(ijk.T)] = np.arange(len(ijk))
    rows, cols, lens = [], [], []
    for step in STEPS:
        if tuple(step) <= (0, 0, 0):
            continue                                   # each undirected edge once
        other = ijk + step
        ok = np.all((other >= 0) & (other < mask.shape), axis=1)
        a, b = ijk[ok], other[ok]
        keep = mask[tuple(b.T)]
        rows.append(index[tuple(a[keep].T)])
        cols.append(index[tuple(b[keep].T)])
        lens.append(np.ones(int(keep.sum())))
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(lens)
    graph = coo_matrix((w, (r, c)), shape=(len(ijk), len(ijk))).tocsr()
    return graph, index
