"""Geodesic nearest-seed labels (hullmocap.fit.geodesic) against scipy's Dijkstra, and the case
they are for: two legs that touch."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from hullmocap.fit.geodesic import seed_labels
from oracles.geodesic import seed_labels_slow, voxel_graph


def _distances(mask, seed):
    """Geodesic distance (X, Y, Z) from one seed voxel (inf where unreached) on the oracle's
    graph."""
    graph, index = voxel_graph(mask)
    d = dijkstra(graph, directed=False, indices=int(index[tuple(seed)]))
    out = np.full(mask.shape, np.inf)
    out[index >= 0] = d[index[index >= 0]]
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_seed_labels_match_dijkstra(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((14, 12, 10)) < 0.62
    seeds = np.argwhere(mask)[rng.choice(int(mask.sum()), 3, replace=False)]
    fast, slow = seed_labels(mask, seeds), seed_labels_slow(mask, seeds)
    assert fast.dtype == np.int8 and fast.shape == mask.shape
    assert not fast[~mask].any()
    d = np.stack([_distances(mask, s) for s in seeds])              # (3, X, Y, Z)
    best = d.min(axis=0)
    ties = (np.isclose(d, best) & np.isfinite(best)).sum(axis=0) > 1
    assert np.array_equal(fast[~ties], slow[~ties])
    # every labelled voxel is nearest to its seed (ties included), the unreached are 0
    lab = fast[mask & np.isfinite(best)]
    assert (lab > 0).all()
    dm = d[:, mask & np.isfinite(best)]
    assert np.allclose(dm[lab - 1, np.arange(len(lab))], best[mask & np.isfinite(best)])
    assert not fast[mask & ~np.isfinite(best)].any()


def test_seeds_off_the_mask_flood_nothing():
    mask = np.zeros((5, 5, 5), bool)
    mask[1:4, 1:4, 1:4] = True
    out = seed_labels(mask, np.array([[0, 0, 0], [2, 2, 2], [9, 9, 9]]))
    assert set(np.unique(out[mask])) == {2}
    with pytest.raises(ValueError, match="127"):
        seed_labels(mask, np.zeros((128, 3), int))


def test_touching_legs_keep_their_hips_labels():
    """Two legs from a pelvis bar down to the floor, touching at the knees (one voxel of
    contact), the left foot in line behind the right: each foot takes its own hip's label."""
    mask = np.zeros((20, 30, 30), bool)
    mask[4:16, 10:20, 26:30] = True                      # pelvis
    mask[5:8, 12:18, 0:27] = True                        # left leg (x 5-7)
    mask[12:15, 12:18, 0:27] = True                      # right leg (x 12-14)
    mask[8:12, 12:18, 12:14] = True                      # the knees touch
    mask[5:8, 18:28, 0:3] = True                         # left foot forward
    mask[12:15, 2:12, 0:3] = True                        # right foot back
    labels = seed_labels(mask, np.array([[6, 15, 28], [13, 15, 28]]))
    assert (labels[5:8, 18:28, 0:3] == 1).all() and (labels[12:15, 2:12, 0:3] == 2).all()


def test_seed_votes_count_the_labels_of_a_box():
    """seed_votes: the labels of a box of the mask (seed_labels on that box), counted per group
    of points; a seed one voxel off the mask moves onto it; points outside the box count as 0."""
    from hullmocap.fit.geodesic import seed_votes
    rng = np.random.default_rng(5)
    mask = rng.random((16, 14, 12)) < 0.6
    lo, hi = np.array([2, 1, 0]), np.array([15, 13, 10])
    box = mask[2:15, 1:13, 0:10]
    on = np.argwhere(box)[[3, 200]] + lo                      # two seeds on the mask
    points = np.argwhere(mask)[::7]
    groups = rng.integers(0, 4, len(points))
    counts = seed_votes(mask, lo, hi, on, points, groups, 4)
    labels = seed_labels(box, on - lo)
    want = np.zeros((4, 3), int)
    for p, g in zip(points, groups):
        q = p - lo
        inside = np.all((q >= 0) & (q < box.shape))
        want[g, labels[tuple(q)] if inside else 0] += 1
    assert np.array_equal(counts, want)
    # a seed off the mask moves to the nearest occupied voxel within 2 voxels
    m = np.zeros((6, 6, 6), bool)
    m[3, 3, 3] = True
    c = seed_votes(m, [0, 0, 0], [6, 6, 6], np.array([[2, 2, 2]]), np.array([[3, 3, 3]]), np.zeros(1, int), 1)
    assert c.tolist() == [[0, 1]]
