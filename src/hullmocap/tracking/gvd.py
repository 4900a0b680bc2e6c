"""Initialization: decompose the init-pose silhouette into head, hands and feet (paper
section 4) with a Generalized Voronoi Diagram.

The GVD of a silhouette is its medial axis (scikit-image), each axis point carrying its
clearance to the boundary. In the initialization pose (facing the front cameras, arms spread
horizontally, legs apart) the axis is a tree with five terminal branches: head, two hands, two
feet. Along each terminal branch the region boundary is a constriction, a local minimum of the
clearance (neck, wrist, ankle), searched within a stretch of the branch whose length is
proportional to the silhouette's height; a line through it, across the branch, cuts the
terminal region off. Labels: the head is the topmost terminal, the feet the two lowest, the
hands the other two; left and right follow the person's left as the camera sees it
(:func:`person_left_in_image`).

Frames that are not in the initialization pose are refused with the reason
(:class:`NotInitPose`): a wrong number of terminals, legs touching, arms not spread.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from skimage.morphology import medial_axis

from hullmocap.skeleton.joints import FEATURE_NAMES

#: where the constriction of each feature is searched, as (from, to) arclength along its
#: branch from the tip, in units of the silhouette's height
CUT_WINDOWS = {"head": (0.06, 0.20), "hand": (0.03, 0.10), "foot": (0.03, 0.07)}


#: a terminal branch reaching less than this (times the silhouette's height) beyond its
#: junction's inscribed disk is a spur of the boundary, not an extremity
MIN_PROTRUSION = 0.04


#: a silhouette shorter than this (pixels) gets a hint about resolution in NotInitPose
SMALL_PERSON_PX = 100


class NotInitPose(ValueError):
    """The silhouette is not the initialization pose; ``reason`` says why."""

    def __init__(self, reason: str):
        super().__init__(f"not the initialization pose: {reason}")
        self.reason = reason


@dataclass(frozen=True)
class FeatureRegion:
    """One feature's terminal region in one image: ``mask`` (H, W) bool, ``bbox`` (x, y, w, h)
    pixels, ``centroid`` (u, v) and ``tip`` (u, v) of its medial-axis branch."""

    name: str
    mask: np.ndarray
    bbox: tuple[int, int, int, int]
    centroid: np.ndarray
    tip: np.ndarray


@dataclass(frozen=True)
class Decomposition:
    """The five regions (``regions[name]``, FEATURE_NAMES order) and the medial axis
    (``skeleton`` (H, W) bool, ``clearance`` (H, W) float pixels), for inspection."""

    regions: dict
    skeleton: np.ndarray
    clearance: np.ndarray
    height: int


def person_left_in_image(camera, centre, facing) -> np.ndarray:
    """Unit image direction (2,) in which ``camera`` sees the person's left, for a person at
    world point ``centre`` (3,) facing the horizontal world direction ``facing`` (3,)."""
    f = np.asarray(facing, float) * [1.0, 1.0, 0.0]
    if np.linalg.norm(f) == 0:
        raise ValueError(f"facing: expected a horizontal direction, got {facing!r}")
    left = np.cross([0.0, 0.0, 1.0], f / np.linalg.norm(f))
    c = np.asarray(centre, float)
    uv = camera.project(np.stack([c, c + 0.3 * left]))
    d = uv[1] - uv[0]
    if not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
        raise ValueError(f"camera {camera.name}: cannot see the person's left at {c.tolist()}")
    return d / np.linalg.norm(d)


def front_facing(rig, front_cameras, centre) -> np.ndarray:
    """The horizontal direction from ``centre`` toward the front pair's midpoint (3,)."""
    mid = np.mean([rig[name].center for name in front_cameras], axis=0)
    f = (mid - np.asarray(centre, float)) * [1.0, 1.0, 0.0]
    return f / np.linalg.norm(f)


def decompose(mask: np.ndarray, left_dir, name: str = "silhouette") -> Decomposition:
    """Head, hands and feet regions of an init-pose silhouette ``mask`` (H, W) bool.

    ``left_dir``: unit image direction (2,) of the person's left. Raises :class:`NotInitPose`.
    """
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.dtype != bool:
        raise ValueError(f"{name}: expected an (H, W) bool mask, got {mask.dtype} {mask.shape}")
    left_dir = np.asarray(left_dir, float)
    body = _largest_component(mask)
    rows = np.flatnonzero(body.any(axis=1))
    if len(rows) < 20:
        raise NotInitPose(f"no person in {name} (silhouette {len(rows)} px tall)")
    top, bottom = rows[0], rows[-1]
    H = bottom - top + 1
    try:
        skel, dist = medial_axis(_smooth(body), return_distance=True, rng=0)   # ties broken reproducibly
        branches = _terminal_branches(skel, dist, max(3.0, MIN_PROTRUSION * H))
        if len(branches) != 5:
            raise NotInitPose(f"{len(branches)} extremities in {name}, expected 5 (head, hands, feet)")
        tips = np.array([b[0][::-1] for b in branches], float)      # (u, v)
        order = np.argsort(tips[:, 1])
        head, feet, hands = order[0], order[3:], order[1:3]
        cols = np.flatnonzero(body.any(axis=0))
        width = cols[-1] - cols[0] + 1
        centre_u = np.mean(tips[[head, *feet], 0])
        _plausible(tips, head, hands, feet, top, bottom, H, width, centre_u, branches, name)
    except NotInitPose as e:
        if H < SMALL_PERSON_PX:
            raise NotInitPose(f"{e.reason} (the person is only {H} px tall there: arms a few pixels "
                              "thick break in the silhouette's clean-up; set [silhouette] open_radius = 0, "
                              "or capture at a higher resolution; docs/howto-own-cameras.md)") from None
        raise
    labelled = {"head": head}
    for pair, kind in ((hands, "hand"), (feet, "foot")):
        proj = tips[pair] @ left_dir
        l_idx, r_idx = (pair[0], pair[1]) if proj[0] > proj[1] else (pair[1], pair[0])
        labelled[f"l_{kind}"], labelled[f"r_{kind}"] = l_idx, r_idx
    regions = {}
    for feature in FEATURE_NAMES:
        kind = "head" if feature == "head" else feature[2:]
        regions[feature] = _cut_region(body, branches[labelled[feature]], dist, H, kind, feature, name)
    return Decomposition(regions, skel, dist, H)


def check_init_pose(mask: np.ndarray, left_dir) -> tuple[bool, str]:
    """Whether ``mask`` shows the initialization pose, and why not (for the live mode)."""
    try:
        decompose(mask, left_dir)
    except NotInitPose as exc:
        return False, exc.reason
    return True, "initialization pose"


# -- helpers -----------------------------------------------------------------------------------

_NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def _largest_component(mask: np.ndarray) -> np.ndarray:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        return np.zeros_like(mask)
    return labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))


def _smooth(mask: np.ndarray, sigma: float = 1.2) -> np.ndarray:
    """The silhouette with its pixel-level ragged edge smoothed (fewer medial-axis spurs)."""
    soft = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), sigma)
    return _largest_component(soft >= 0.5)


def _terminal_branches(skel: np.ndarray, dist: np.ndarray, min_protrusion: float):
    """Terminal branches of the medial axis: lists of (row, col) from a tip to where the branch
    joins the rest, found as geodesic extremes over the axis seen as a graph.

    The axis is a graph of its pixels (8-neighbours); shortest paths run from its widest point
    (the torso). Tips are visited farthest first; a tip's branch is its path up to where it
    meets the path of a tip already taken. A branch whose tip's disk reaches less than
    ``min_protrusion`` pixels beyond the disk where it joins is a spur of the ragged boundary,
    not an extremity. Working on shortest paths, not on traced pixel chains, makes this immune
    to the small loops and junction clusters a pixel medial axis has.
    """
    pts = np.argwhere(skel)
    if len(pts) < 3:
        return []
    index = -np.ones(skel.shape, np.int64)
    index[pts[:, 0], pts[:, 1]] = np.arange(len(pts))
    rows, cols, weights = [], [], []
    for dr, dc in _NEIGHBOURS:
        q = pts + (dr, dc)
        ok = (q[:, 0] >= 0) & (q[:, 0] < skel.shape[0]) & (q[:, 1] >= 0) & (q[:, 1] < skel.shape[1])
        j = np.full(len(pts), -1)
        j[ok] = index[q[ok, 0], q[ok, 1]]
        sel = j >= 0
        rows.append(np.flatnonzero(sel))
        cols.append(j[sel])
        weights.append(np.full(sel.sum(), np.hypot(dr, dc)))
    graph = csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(len(pts), len(pts)))
    clear = dist[pts[:, 0], pts[:, 1]]
    centre = int(np.argmax(clear))
    geo, pred = dijkstra(graph, indices=centre, return_predecessors=True)
    reachable = np.isfinite(geo)
    degree = np.asarray((graph > 0).sum(axis=1)).ravel()
    tips = [i for i in np.argsort(-np.where(reachable, geo, -1)) if reachable[i] and degree[i] <= 1]
    on_taken = np.zeros(len(pts), bool)
    on_taken[centre] = True
    branches = []
    for tip in tips:
        path = [tip]
        while not on_taken[path[-1]] and pred[path[-1]] >= 0:
            path.append(pred[path[-1]])
        join = path[-1]
        reach = np.hypot(*(pts[tip] - pts[join])) + clear[tip] - clear[join]
        if reach < min_protrusion:
            continue
        on_taken[path] = True
        branches.append([tuple(pts[i]) for i in path])
    return branches


def _plausible(tips, head, hands, feet, top, bottom, H, width, centre_u, branches, name):
    if tips[head, 1] - top > 0.12 * H:
        raise NotInitPose(f"no head at the top of {name}")
    if np.any(bottom - tips[feet, 1] > 0.12 * H):
        raise NotInitPose(f"no two feet at the bottom of {name}")
    lateral = tips[hands, 0] - centre_u
    if lateral[0] * lateral[1] >= 0 or np.any(np.abs(lateral) < 0.25 * H):
        raise NotInitPose(f"arms not spread to the sides in {name}")
    if np.any(tips[hands, 1] > top + 0.5 * H):
        raise NotInitPose(f"hands below the waist in {name} (arms not raised to the side)")
    crotch = min(len(branches[f]) for f in feet)
    if crotch < 0.25 * H:
        raise NotInitPose(f"legs touching in {name} (they separate only {crotch} px above the "
                          f"feet; the silhouette is {H} px tall)")
    if width < 0.6 * H:
        raise NotInitPose(f"{name} is {width} px wide for {H} px tall: arms not spread")


def _cut_region(body, path, dist, H, kind, feature, name) -> FeatureRegion:
    path = np.array(path)
    steps = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    lo, hi = CUT_WINDOWS[kind]
    window = np.flatnonzero((steps >= lo * H) & (steps <= hi * H))
    if len(window) == 0:
        window = np.array([len(path) - 1])
    clear = dist[path[:, 0], path[:, 1]]
    i = window[np.argmin(clear[window])]
    a, b = path[max(i - 3, 0)], path[min(i + 3, len(path) - 1)]
    d = (b - a).astype(float)
    d = d / max(np.linalg.norm(d), 1e-9)
    n = np.array([-d[1], d[0]])
    half = 2.5 * clear[i] + 3
    p0 = path[i] + half * n
    p1 = path[i] - half * n
    cut = body.astype(np.uint8).copy()
    cv2.line(cut, (int(round(p0[1])), int(round(p0[0]))), (int(round(p1[1])), int(round(p1[0]))), 0, 2)
    _, labels = cv2.connectedComponents(cut, connectivity=4)
    tip = tuple(path[0])
    seed = next((labels[tuple(p)] for p in path[:max(i - 1, 1)] if labels[tuple(p)] > 0), 0)
    region = labels == seed
    if seed == 0 or region.sum() > 0.25 * body.sum():
        raise NotInitPose(f"cannot cut the {feature.replace('_', ' ')} off in {name}")
    ys, xs = np.nonzero(region)
    x, y = xs.min(), ys.min()
    return FeatureRegion(feature, region, (int(x), int(y), int(xs.max() - x + 1), int(ys.max() - y + 1)),
                         np.array([xs.mean(), ys.mean()]), np.array([tip[1], tip[0]], float))
