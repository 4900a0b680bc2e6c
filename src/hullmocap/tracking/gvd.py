"""Initialization: decompose the init-pose silhouette into head, hands and feet (paper
section 4) with a Generalized Voronoi Diagram.

The GVD of a silhouette is its medial axis (scikit-image), each axis point carrying its
clearance to the boundary. In the initialization pose (facing the front cameras, arms spread
horizontally, legs apart or next to each other) the axis is a tree with five terminal branches:
head, two hands, two feet. Along each terminal branch the region boundary is a constriction, a local minimum of the
clearance (neck, wrist, ankle), searched within a stretch of the branch whose length is
proportional to the silhouette's height; a line through it, across the branch, cuts the
terminal region off. Labels: the head is the topmost terminal, the feet the two lowest, the
hands the other two; left and right follow the person's left as the camera sees it
(:func:`person_left_in_image`).

With the legs next to each other (the paper's pose) the legs' branches fork just above the
feet, or not at all (one branch for both legs): the feet are then the two blobs of the
silhouette's lowest rows (``foot_band``), which stand apart while the feet do.

Frames that are not in the initialization pose are refused with the reason
(:class:`NotInitPose`): a wrong number of terminals, feet together, arms not spread. The
thresholds are :class:`hullmocap.tracking.config.InitPoseConfig` (``[tracking.init]``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
from scipy.ndimage import binary_fill_holes
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from skimage.morphology import medial_axis

from hullmocap.skeleton.joints import FEATURE_NAMES

from .config import InitPoseConfig

#: where the constriction of each feature is searched, as (from, to) arclength along its
#: branch from the tip, in units of the silhouette's height
CUT_WINDOWS = {"head": (0.06, 0.20), "hand": (0.03, 0.10), "foot": (0.03, 0.07)}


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


def decompose(mask: np.ndarray, left_dir, name: str = "silhouette",
              config: InitPoseConfig | None = None) -> Decomposition:
    """Head, hands and feet regions of an init-pose silhouette ``mask`` (H, W) bool.

    ``left_dir``: unit image direction (2,) of the person's left; ``config``: what counts as
    the pose (defaults: :class:`InitPoseConfig`). Raises :class:`NotInitPose`.
    """
    cfg = config or InitPoseConfig()
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.dtype != bool:
        raise ValueError(f"{name}: expected an (H, W) bool mask, got {mask.dtype} {mask.shape}")
    left_dir = np.asarray(left_dir, float)
    body = _bridged_body(mask)
    rows = np.flatnonzero(body.any(axis=1))
    if len(rows) < 20:
        raise NotInitPose(f"no person in {name} (silhouette {len(rows)} px tall)")
    top, bottom = rows[0], rows[-1]
    H = bottom - top + 1
    try:
        skel, dist = medial_axis(_smooth(body), return_distance=True, rng=0)   # ties broken reproducibly
        branches = _terminal_branches(skel, dist, max(3.0, cfg.min_protrusion * H))
        if len(branches) not in (4, 5):
            raise NotInitPose(f"{len(branches)} extremities in {name}, expected 5 (head, hands, feet; "
                              "4 with the legs next to each other)")
        tips = np.array([b[0][::-1] for b in branches], float)      # (u, v)
        low = bottom - tips[:, 1] <= cfg.feet_bottom * H             # tips at the bottom
        if low.sum() != len(branches) - 3:      # 5: two feet; 4: one branch for both legs
            raise NotInitPose(f"no head at the top of {name}" if low.sum() == 2 else
                              f"no two feet at the bottom of {name}")
        order = np.argsort(tips[:, 1])
        upper = order[~low[order]]
        head, hands, legs = upper[0], upper[1:3], np.flatnonzero(low)
        # legs next to each other: one branch for both, or two that fork just above the feet
        together = len(legs) == 1 or min(len(branches[f]) for f in legs) < cfg.legs_apart * H
        feet = _feet_from_bottom(body, bottom, H, cfg, name) if together else None
        foot_tips = np.array([r.tip for r in feet]) if together else tips[legs]
        cols = np.flatnonzero(body.any(axis=0))
        width = cols[-1] - cols[0] + 1
        centre_u = np.mean(np.r_[tips[[head], 0], foot_tips[:, 0]])
        _plausible(tips, head, hands, top, H, width, centre_u, cfg, name)
    except NotInitPose as e:
        if H < SMALL_PERSON_PX:
            raise NotInitPose(f"{e.reason} (the person is only {H} px tall there: arms a few pixels "
                              "thick break in the silhouette's clean-up; set [silhouette] open_radius = 0, "
                              "or capture at a higher resolution; docs/howto-own-cameras.md)") from None
        raise
    labelled = {"head": head}
    for pair, kind in ((hands, "hand"), (range(2) if together else legs, "foot")):
        pts = foot_tips if kind == "foot" else tips[pair]
        a, b = (0, 1) if pts[0] @ left_dir > pts[1] @ left_dir else (1, 0)
        labelled[f"l_{kind}"], labelled[f"r_{kind}"] = pair[a], pair[b]
    regions = {}
    for feature in FEATURE_NAMES:
        kind = "head" if feature == "head" else feature[2:]
        if kind == "foot" and together:
            regions[feature] = replace(feet[labelled[feature]], name=feature)
        else:
            regions[feature] = _cut_region(body, branches[labelled[feature]], dist, H, kind, feature, name)
        regions[feature] = _within(regions[feature], mask)
    return Decomposition(regions, skel, dist, H)


def check_init_pose(mask: np.ndarray, left_dir, config: InitPoseConfig | None = None) -> tuple[bool, str]:
    """Whether ``mask`` shows the initialization pose, and why not (for the live mode)."""
    try:
        decompose(mask, left_dir, config=config)
    except NotInitPose as exc:
        return False, exc.reason
    return True, "initialization pose"


# -- helpers -----------------------------------------------------------------------------------

_NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]
_BRIDGE = np.ones((3, 3), np.uint8)


def _largest_component(mask: np.ndarray) -> np.ndarray:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        return np.zeros_like(mask)
    return labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))


def _bridged_body(mask: np.ndarray) -> np.ndarray:
    """The person in ``mask``: its largest component, joined to the parts a gap of a pixel or
    two cuts off (a collar row taken for background separates the head) by a 3x3 closing; the
    component as it is where the closing joins nothing."""
    body = _largest_component(mask)
    closed = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, _BRIDGE)
    _, labels = cv2.connectedComponents(closed, connectivity=8)
    ys, xs = np.nonzero(body)
    if len(ys) == 0:
        return body
    joined = labels == labels[ys[0], xs[0]]
    return body if (joined & mask).sum() == body.sum() else joined


def _smooth(mask: np.ndarray, sigma: float = 1.2) -> np.ndarray:
    """The silhouette with its pixel-level ragged edge smoothed and its holes filled (fewer
    medial-axis spurs; a hole, a pixel of skin taken for background, would make a loop of the
    axis and leave its branch without a tip)."""
    soft = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), sigma)
    return binary_fill_holes(_largest_component(soft >= 0.5))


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


def _plausible(tips, head, hands, top, H, width, centre_u, cfg: InitPoseConfig, name):
    if tips[head, 1] - top > cfg.head_top * H:
        raise NotInitPose(f"no head at the top of {name}")
    lateral = tips[hands, 0] - centre_u
    if lateral[0] * lateral[1] >= 0 or np.any(np.abs(lateral) < cfg.arms_out * H):
        raise NotInitPose(f"arms not spread to the sides in {name}")
    if np.any(tips[hands, 1] > top + cfg.hands_above * H):
        raise NotInitPose(f"hands below the waist in {name} (arms not raised to the side)")
    if width < cfg.min_width * H:
        raise NotInitPose(f"{name} is {width} px wide for {H} px tall: arms not spread")


def _feet_from_bottom(body, bottom, H, cfg: InitPoseConfig, name) -> list[FeatureRegion]:
    """The feet of legs next to each other: the two blobs the silhouette's lowest rows fall
    into (the most rows, up to ``feet_bottom``, in which they are two of comparable size; the
    legs may touch above), each foot its blob's lowest ``foot_band`` rows. Two regions named
    ``foot``, tips at their lowest rows."""
    h_max = max(2, int(round(cfg.feet_bottom * H)))
    for h in range(h_max, 1, -1):
        lo = max(0, bottom + 1 - h)
        n, labels, stats, _ = cv2.connectedComponentsWithStats(body[lo:bottom + 1].astype(np.uint8),
                                                               connectivity=8)
        big = sorted(range(1, n), key=lambda i: -stats[i, cv2.CC_STAT_AREA])[:2]
        if len(big) == 2 and stats[big[1], cv2.CC_STAT_AREA] >= 0.25 * stats[big[0], cv2.CC_STAT_AREA]:
            break
    else:
        raise NotInitPose(f"feet together in {name}: the lowest {h_max} px of the silhouette are "
                          "one blob (stand with the feet a little apart)")
    band = max(2, int(round(cfg.foot_band * H)))
    feet = []
    for b in big:
        ys, xs = np.nonzero(labels == b)
        keep = ys > ys.max() - band
        ys, xs = ys[keep] + lo, xs[keep]
        region = np.zeros(body.shape, bool)
        region[ys, xs] = True
        low = ys == ys.max()
        feet.append(_region("foot", region, np.array([xs[low].mean(), float(ys.max())])))
    return feet


def _region(name: str, mask: np.ndarray, tip: np.ndarray) -> FeatureRegion:
    """The feature region of the (H, W) bool ``mask`` (non-empty), its bounding box and
    centroid measured, ``tip`` (u, v) given."""
    ys, xs = np.nonzero(mask)
    x, y = int(xs.min()), int(ys.min())
    return FeatureRegion(name, mask, (x, y, int(xs.max()) - x + 1, int(ys.max()) - y + 1),
                         np.array([xs.mean(), ys.mean()]), np.asarray(tip, float))


def _within(region: FeatureRegion, mask: np.ndarray) -> FeatureRegion:
    """``region`` without the pixels the gap bridging added (those not in the silhouette
    ``mask``): the colour histograms learn from the person's pixels only."""
    inside = region.mask & mask
    if not inside.any() or inside.sum() == region.mask.sum():
        return region
    return _region(region.name, inside, region.tip)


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
    return _region(feature, region, np.array([tip[1], tip[0]], float))
