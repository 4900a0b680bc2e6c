"""The tracked feet checked against the visual hull (fit improvement ``feet_from_hull``).

Below the knees the hull carves the two feet apart as soon as they are a voxel or two apart
(the side cameras see the gap the front pair cannot), while the front pair's colour trackers
(:mod:`hullmocap.tracking.tracker`) may sit both on one foot or exchanged. Per frame
(:meth:`HullFeet.correct`):

1. **Foot components**: the occupied voxels below ``slab`` metres (a share of the body height),
   split into 26-connected components of at least ``min_volume``. A component's **foot point**
   is the centroid of its lowest ``sole`` metres, at a foot centre's height (measured on the
   initialization frame) above its lowest voxel. A component a tracked hand lies on, within
   ``hand_sole`` of its foot point, is a hand's and is left out.
2. **Which foot is which**: each foot is given a different component, minimizing the distance
   on the floor plane to this module's predictions, plus a penalty for feet the wrong way
   round along the pelvis's averaged right axis (:meth:`HullFeet._lateral_axis`), plus
   ``leg_weight`` for a component the hull connects to the other hip (:func:`legs_of`, the
   hull below the hips flooded geodesically from both hips, :mod:`hullmocap.fit.geodesic`). A
   component ``merged`` times the size of one foot holds both: its sole is split in two.
3. **What is output**: a tracked foot within ``near`` metres of its foot point is kept; off it,
   a flat foot takes the foot point (on a merged component, its half's point), a raised foot
   keeps its tracked position unless the trackers are exchanged.

The state (positions, velocities) moves on only from frames in which a foot had a component of
its own, so the planted and the swinging foot keep their identities through a merge.

Positions are world metres (Z up, docs/conventions.md); the hull is the fit's ``(X, Y, Z)``
bool occupancy on its :class:`~hullmocap.hull.grid.VoxelGrid`. The slab's occupied box and each
component's voxels, sole and foot point are gathered in compiled passes (:func:`low_box`,
:func:`_gather`; their numpy oracles are the tests', ``tests/oracles/hull_feet.py``).
Why each setting, with the figures: docs/fitting.md, "Why these settings" (``feet_from_hull``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import ndimage

from hullmocap.fileio import check_state_fields
from hullmocap.hull.grid import VoxelGrid

from .geodesic import seed_votes

_NEIGHBOURS = np.ones((3, 3, 3), bool)


@dataclass(frozen=True)
class HullFeetSettings:
    """``slab``: share of the body height below which the feet's components are looked for;
    ``min_volume`` m^3: smaller components are dropped; ``sole`` m: height of the lowest layer
    whose centroid is a component's foot point; ``near`` m: a tracked foot this close to its foot
    point is kept; ``merged``: a component this many times one foot's initial size holds both;
    ``horizon`` frames: the prediction's distance counts half after this many frames;
    ``coast`` frames: the prediction moves on with the last velocity for at most this many;
    ``feet_height`` m: a merged component's voxels this far above its bottom are split in two;
    ``lateral``: weight of a left foot's distance to the right of the right foot;
    ``hand_sole`` m: a component with a tracked hand this close to its foot point is a hand's;
    ``leg_share``: a component this share of whose voxels the hull connects to one hip
    (:func:`legs_of`) hangs from that leg; ``leg_weight`` m: what giving a foot the other leg's
    component costs in the assignment (more than any distance: decisive); ``heading_frames``:
    the lateral cue follows the pelvis's right axis averaged over about this many frames,
    ``turn_on`` degrees: or at once where it has turned this far from that average. Why these
    values: docs/fitting.md, "Why these settings"."""

    slab: float = 0.14
    min_volume: float = 0.0006
    sole: float = 0.05
    near: float = 0.03
    merged: float = 1.6
    horizon: float = 4.0
    coast: int = 3
    feet_height: float = 0.15
    lateral: float = 3.0
    hand_sole: float = 0.10
    leg_share: float = 0.75
    leg_weight: float = 1.0
    turn_on: float = 40.0
    heading_frames: float = 20.0

    def __post_init__(self):
        ranges = {"slab": (0.01, 1.0), "min_volume": (0.0, 0.1), "sole": (0.0, 0.5),
                  "near": (0.0, 1.0), "merged": (1.0, 10.0), "horizon": (0.0, 1e4),
                  "coast": (0, 1000), "feet_height": (0.0, 1.0), "lateral": (0.0, 1e3),
                  "hand_sole": (0.0, 1.0), "leg_share": (0.0, 1.0), "leg_weight": (0.0, 1e3),
                  "turn_on": (0.0, 180.0), "heading_frames": (1.0, 1e4)}
        for name, (lo, hi) in ranges.items():
            v = getattr(self, name)
            kind = int if name == "coast" else (int, float)
            if isinstance(v, bool) or not isinstance(v, kind) or not lo <= v <= hi:
                raise ValueError(f"fit feet {name}: expected {'an integer' if kind is int else 'a number'} "
                                 f"in [{lo}, {hi}], got {v!r}")


@dataclass
class FootComponent:
    """One component of the low hull: ``points`` (N, 3) voxel centres, ``sole`` (M, 3) its
    lowest voxels, ``foot`` (3,) its foot point (metres), ``bottom`` (metres) the lowest voxel's
    lower face; ``voxels`` (N, 3) int the grid indices of ``points``."""

    points: np.ndarray
    sole: np.ndarray
    foot: np.ndarray
    bottom: float
    leg: int | None = None      # 0 left, 1 right: the hip the hull connects it to (None: unknown)
    voxels: np.ndarray | None = None    # (N, 3) int grid indices of ``points``

    @property
    def size(self) -> int:
        return len(self.points)


def foot_components(occupancy: np.ndarray, grid: VoxelGrid, slab_m: float, settings: HullFeetSettings,
                    centre_height: float) -> list[FootComponent]:
    """The components of ``occupancy`` (X, Y, Z) bool below ``slab_m`` metres (world z up, the
    floor at 0), largest first, each with its foot point ``centre_height`` above its bottom.
    The voxels are gathered in one compiled pass (:func:`_gather`); equal to the bit to the
    numpy oracle in ``tests/oracles/hull_feet.py`` (tested)."""
    low = _low_labels(occupancy, grid, slab_m)
    if low is None:
        return []
    labels, n, origin, x0, y0 = low
    size = grid.voxel_size
    counts, start, pts, vox, sole, sole_count, zmin, foot_xy = _gather(
        labels, n, origin[0], origin[1], origin[2], size, settings.sole, x0, y0)
    out = []
    for c in sorted((c for c in range(1, n + 1) if counts[c] * size ** 3 >= settings.min_volume),
                    key=lambda c: -counts[c]):
        bottom = zmin[c] - size / 2
        foot = np.array([foot_xy[c, 0], foot_xy[c, 1], bottom + centre_height])
        out.append(FootComponent(pts[start[c]:start[c + 1]], sole[start[c]:start[c] + sole_count[c]], foot,
                                 bottom, voxels=vox[start[c]:start[c + 1]]))
    return out


def _low_labels(occupancy: np.ndarray, grid: VoxelGrid, slab_m: float):
    """The 26-connected labels (scipy) of ``occupancy`` below ``slab_m`` in the box of its
    occupied voxels there: (labels, n, the box's origin (3,) metres, x0, y0), or None where
    nothing is occupied."""
    size = grid.voxel_size
    nz = min(max(math.ceil((slab_m - grid.origin[2]) / size), 0), grid.shape[2])
    if nz == 0:
        return None
    box_range = low_box(occupancy, nz)
    if box_range is None:
        return None
    x0, x1, y0, y1 = box_range                     # label the occupied box only (docs/fitting.md)
    labels, n = ndimage.label(np.ascontiguousarray(occupancy[x0:x1, y0:y1, :nz]), structure=_NEIGHBOURS)
    if n == 0:
        return None
    origin = np.array([grid.origin[0] + x0 * size, grid.origin[1] + y0 * size, grid.origin[2]])
    return labels, n, origin, x0, y0


@njit(cache=True)
def _gather(labels, n, ox, oy, oz, size, sole_m, x0, y0):
    """Per label 1..n of ``labels`` (X, Y, Z): voxel count (n + 1,); the voxel centres (N, 3)
    metres and grid indices (N, 3) (the box offset by ``x0``, ``y0``), grouped by label
    (label c at ``start[c]:start[c + 1]``, raster order within); its sole, the centres within
    ``sole_m`` of its lowest, at ``sole[start[c]:start[c] + sole_count[c]]``; the lowest
    centre's height (n + 1,); the sole's mean x, y (n + 1, 2). The arithmetic is numpy's, in
    its order."""
    X, Y, Z = labels.shape
    counts = np.zeros(n + 1, np.int64)
    kmin = np.full(n + 1, Z, np.int64)
    for x in range(X):
        for y in range(Y):
            for z in range(Z):
                c = labels[x, y, z]
                if c:
                    counts[c] += 1
                    kmin[c] = min(kmin[c], z)
    start = np.zeros(n + 2, np.int64)
    for c in range(1, n + 1):
        start[c + 1] = start[c] + counts[c]
    pts = np.empty((start[n + 1], 3))
    vox = np.empty((start[n + 1], 3), np.int64)
    fill = start.copy()
    for x in range(X):
        for y in range(Y):
            for z in range(Z):
                c = labels[x, y, z]
                if c:
                    i = fill[c]
                    fill[c] += 1
                    pts[i, 0], pts[i, 1], pts[i, 2] = ox + (x + 0.5) * size, oy + (y + 0.5) * size, oz + (z + 0.5) * size
                    vox[i, 0], vox[i, 1], vox[i, 2] = x + x0, y + y0, z
    zmin = np.empty(n + 1)
    sole = np.empty_like(pts)
    sole_count = np.zeros(n + 1, np.int64)
    foot_xy = np.zeros((n + 1, 2))
    for c in range(1, n + 1):
        zmin[c] = oz + (kmin[c] + 0.5) * size
        j, sx, sy = start[c], 0.0, 0.0
        for i in range(start[c], start[c + 1]):
            if pts[i, 2] <= zmin[c] + sole_m:
                sole[j] = pts[i]
                sx += pts[i, 0]
                sy += pts[i, 1]
                j += 1
        sole_count[c] = j - start[c]
        if sole_count[c]:
            foot_xy[c, 0], foot_xy[c, 1] = sx / sole_count[c], sy / sole_count[c]
    return counts, start, pts, vox, sole, sole_count, zmin, foot_xy


def low_box(occupancy: np.ndarray, nz: int) -> tuple[int, int, int, int] | None:
    """The box ``(x0, x1, y0, y1)`` (end exclusive, voxel indices) of the occupied voxels of
    ``occupancy`` (X, Y, Z) bool in its lowest ``nz`` layers; None where there are none.
    Compiled (:func:`_low_box`); the numpy oracle is in ``tests/oracles/hull_feet.py``."""
    x0, x1, y0, y1 = _low_box(occupancy, nz)
    return None if x1 < 0 else (x0, x1, y0, y1)


@njit(cache=True)
def _low_box(occupancy, nz):
    X, Y = occupancy.shape[0], occupancy.shape[1]
    x0, x1, y0, y1 = X, -1, Y, -1
    for x in range(X):
        for y in range(Y):
            for z in range(nz):
                if occupancy[x, y, z]:
                    x0, x1 = min(x0, x), max(x1, x + 1)
                    y0, y1 = min(y0, y), max(y1, y + 1)
                    break
    return x0, x1, y0, y1


class HullFeet:
    """The feet's positions checked against the hull, frame by frame (module docstring).

    ``start(feet, occupancy)`` on the initialization frame (legs apart: two components), then
    ``correct(feet, occupancy, right)`` per frame; ``feet`` (2, 3) metres, left then right."""

    def __init__(self, grid: VoxelGrid, height: float, settings: HullFeetSettings = HullFeetSettings()):
        self.grid, self.settings = grid, settings
        self.slab_m = settings.slab * height
        self.pos = self.vel = None
        self.since = 0                  # frames since the state was measured, per foot
        self.one_foot = None            # voxels of one foot's component in the init frame
        self.heading = None             # the lateral cue's axis (_lateral_axis)
        self.centre_height = 0.03       # the foot centre above a component's bottom (measured at start)

    #: attributes carried from frame to frame (:meth:`checkpoint_state`)
    CARRIED = ("pos", "vel", "since", "one_foot", "heading", "centre_height")

    def checkpoint_state(self) -> dict:
        """The attributes of :attr:`CARRIED`: ``pos``, ``vel`` (2, 3) m and m per frame (None
        before :meth:`start`), ``since`` (2,) frames, ``one_foot`` voxels (or None),
        ``heading`` (3,) (or None), ``centre_height`` m."""
        check_state_fields(self, self.CARRIED, ("grid", "settings", "slab_m"))
        return {name: getattr(self, name) for name in self.CARRIED}

    def load_checkpoint_state(self, state: dict) -> None:
        """Take up :meth:`checkpoint_state`'s ``state``."""
        for name in self.CARRIED:
            setattr(self, name, state[name])

    def start(self, feet: np.ndarray, occupancy: np.ndarray) -> None:
        feet = np.asarray(feet, float)
        comps = foot_components(occupancy, self.grid, self.slab_m, self.settings, self.centre_height)
        self.pos, self.vel = feet.copy(), np.zeros((2, 3))
        self.heading = None
        self.since = np.zeros(2, int)
        if len(comps) >= 2:
            pair = _assign(feet, comps, np.zeros(2), None, self.settings)
            if pair is not None:
                a, b = (comps[k] for k in pair)
                self.one_foot = 0.5 * (a.size + b.size)
                self.centre_height = float(np.clip(np.mean([feet[0, 2] - a.bottom, feet[1, 2] - b.bottom]),
                                                   0.0, 0.15))

    def correct(self, feet: np.ndarray, occupancy: np.ndarray, right: np.ndarray, hands=None, hips=None):
        """``feet`` (2, 3) the tracked feet; ``right`` (3,) the pelvis's right axis; ``hands``
        (2, 3) the tracked hands, or None: a component a hand lies on is a hand's (a crouch's
        hands below the knees), not a foot's; ``hips`` (2, 3) left and right hip joints
        (where the fit expects them), or None: each component's leg is the hip the hull
        connects it to (:func:`legs_of`), and a foot is given a component of its own leg.
        Returns the feet (2, 3) to fit and which (2,) bool were replaced by the hull's."""
        if self.pos is None:
            raise RuntimeError("HullFeet.correct: call start() on the initialization frame first")
        s = self.settings
        feet = np.asarray(feet, float)
        out, replaced = feet.copy(), np.zeros(2, bool)
        right = self._lateral_axis(right)
        comps = foot_components(occupancy, self.grid, self.slab_m, s, self.centre_height)
        if hands is not None and comps:
            comps = self._without_hands(comps, np.asarray(hands, float))
        self.since += 1
        pred = self.pos + self.vel * np.minimum(self.since, s.coast)[:, None]
        measured = [None, None]
        own = [c for c in comps if self.one_foot is None or c.size < s.merged * self.one_foot]
        if len(comps) >= 2:
            if hips is not None and np.isfinite(hips).all():
                for c, leg in zip(comps, legs_of(occupancy, self.grid, hips, [c.voxels for c in comps], s.leg_share)):
                    c.leg = leg
            pair = _assign(pred, comps, self.since, right, s)
            for k, c in enumerate(pair):
                measured[k] = comps[c]
        elif len(comps) == 1 and not own:                       # both feet on one component
            halves = _split(comps[0], pred, s, self.centre_height)
            for k in range(2):
                gap = _plane_dist(feet[k], halves[k])
                flat_off = feet[k, 2] <= halves[k, 2] + s.near and gap > s.near     # tracked flat, off its half
                if flat_off or not (_on(feet[k], comps[0], s, self.grid.voxel_size, own=False)
                                    and gap < _plane_dist(feet[k], halves[1 - k])):
                    out[k], replaced[k] = halves[k], True
        elif len(comps) == 1:                                   # one foot down, one raised
            k = int(np.argmin([_plane_dist(pred[j], comps[0].foot) for j in range(2)]))
            measured[k] = comps[0]
            if not _on(feet[k], comps[0], s, self.grid.voxel_size) and _on(feet[1 - k], comps[0], s,
                                                                            self.grid.voxel_size):
                out[1 - k], replaced[1 - k] = feet[k], True     # the trackers exchanged: the raised
                #                                                 foot is the one off the component
        for k, comp in enumerate(measured):
            if comp is None:
                continue
            if not _on(feet[k], comp, s, self.grid.voxel_size):
                out[k], replaced[k] = comp.foot.copy(), True
            self._measure(k, comp.foot)
        return out, replaced

    def _lateral_axis(self, right):
        """The axis (3,) along which a left foot should lie left of the right one: the pelvis's
        right axis (horizontal), slowly followed (an exponential average over ``heading_frames``
        frames), and taken at once where it has turned ``turn_on`` degrees away from that
        average (a quick turn). The fitted pelvis yaws with the torso, which in a walk
        counter-rotates against the hips at every stride; the average keeps the walk's heading,
        whatever it is (why: docs/fitting.md, "Why these settings")."""
        if right is None:
            return None
        flat = np.array([right[0], right[1], 0.0])
        n = float(np.linalg.norm(flat))
        if n < 1e-9:
            return right
        flat /= n
        heading = self.heading
        s = self.settings
        if heading is None or math.degrees(math.acos(float(np.clip(flat @ heading, -1.0, 1.0)))) > s.turn_on:
            self.heading = flat
        else:
            mixed = heading + (flat - heading) / s.heading_frames
            self.heading = mixed / float(np.linalg.norm(mixed))
        return self.heading

    def _without_hands(self, comps: list[FootComponent], hands: np.ndarray) -> list[FootComponent]:
        """``comps`` less those that are a hand's: a tracked hand of ``hands`` (2, 3) (NaN rows
        unknown) lies on it (next to one of its voxels) within ``hand_sole`` of its foot point
        (a hand on a knee, at the slab's top, is not)."""
        hands = hands[np.isfinite(hands).all(axis=1)]
        if not len(hands):
            return comps
        feet = np.array([c.foot for c in comps])                                   # (C, 3)
        gap = feet[:, None] - hands[None]
        near = np.einsum("chi,chi->ch", gap, gap) <= self.settings.hand_sole ** 2   # (C, H)
        voxel = self.grid.voxel_size
        return [c for c, n in zip(comps, near) if not any(
            np.min(np.abs(c.points - h).max(axis=1)) <= voxel for h in hands[n])]

    def _measure(self, k: int, point: np.ndarray) -> None:
        """Move foot ``k``'s state on to a measured ``point``: velocity over the frames since
        the last measurement (an average over two steps where the last was a frame ago)."""
        step = self.since[k]
        v = (point - self.pos[k]) / step
        self.vel[k] = 0.5 * (self.vel[k] + v) if step == 1 else v
        self.pos[k], self.since[k] = point, 0


def _plane_dist(a: np.ndarray, b: np.ndarray) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _on(foot: np.ndarray, comp: FootComponent, s: HullFeetSettings, voxel: float, own: bool = True) -> bool:
    """Whether a tracked ``foot`` (3,) lies on ``comp``: near its foot point; or, on a
    component that is not one flat foot (``own`` False: two feet merged; raised off the floor;
    or tracked higher than a flat foot's centre: a tilted foot, heel up, whose centre is not
    above its sole's centroid), next to one of its voxels.
    A flat foot's tracked centre farther from its sole's centroid is a tracker on a merged blob
    or lagging: the hull's point is the better one."""
    if not np.isfinite(foot).all():
        return False
    if _plane_dist(foot, comp.foot) <= s.near:
        return True
    if own and comp.bottom <= voxel and foot[2] <= comp.foot[2] + s.near:
        return False                                    # flat on the floor (z = 0), as tracked
    return bool(np.min(np.abs(comp.points - foot).max(axis=1)) <= voxel)


def _assign(pred: np.ndarray, comps: list[FootComponent], since: np.ndarray, right, s: HullFeetSettings):
    """(left, right) component indices minimizing the predictions' plane distances (each
    weighted down as its prediction ages) plus the lateral-order penalty and, for components
    whose leg is known, the other leg's penalty."""
    best, pair = math.inf, None
    weights = 1.0 / (1.0 + np.asarray(since, float) / s.horizon)
    for a in range(len(comps)):
        for b in range(len(comps)):
            if a == b:
                continue
            pa, pb = comps[a].foot, comps[b].foot
            cost = weights[0] * _plane_dist(pred[0], pa) + weights[1] * _plane_dist(pred[1], pb)
            if right is not None:
                cost += s.lateral * max(0.0, -float((pb - pa)[:2] @ np.asarray(right, float)[:2]))
            cost += s.leg_weight * ((comps[a].leg == 1) + (comps[b].leg == 0))
            if cost < best:
                best, pair = cost, (a, b)
    return pair


def _split(comp: FootComponent, pred: np.ndarray, s: HullFeetSettings, centre_height: float) -> np.ndarray:
    """Both feet's points (2, 3) on one merged component: its voxels up to ``feet_height``
    above its bottom (both feet, one of them perhaps raised) split in two by 2-means on the
    floor plane started from the predictions; each half's foot point as a component's (why not
    by the legs, :func:`legs_of`: docs/fitting.md, "Why these settings")."""
    pts = comp.points[comp.points[:, 2] <= comp.bottom + s.feet_height]
    centres = pred[:, :2].copy()
    near = np.zeros(len(pts), int)
    for _ in range(5):
        near = np.argmin(((pts[:, None, :2] - centres[None]) ** 2).sum(-1), axis=1)
        for k in range(2):
            if (near == k).any():
                centres[k] = pts[near == k, :2].mean(axis=0)
    out = np.column_stack([centres, np.full(2, comp.foot[2])])
    for k in range(2):
        half = pts[near == k]
        if len(half):
            zmin = float(half[:, 2].min())
            sole = half[half[:, 2] <= zmin + s.sole]
            bottom = comp.bottom + (zmin - float(comp.points[:, 2].min()))      # the half's own
            out[k] = [*sole[:, :2].mean(axis=0), bottom + centre_height]
    return out


def legs_of(occupancy: np.ndarray, grid: VoxelGrid, hips: np.ndarray, voxels: list, share: float) -> list:
    """Per component (its grid indices (N, 3) int in ``voxels``): 0 (left) or 1 (right), the
    leg that ``share`` of its voxels are connected to, or None where neither is. The hull below
    the hips, in the box that holds the hips of ``hips`` (2, 3) metres and the components with
    4 voxels to spare (the legs run between them), is flooded from both hips at once
    (:func:`hullmocap.fit.geodesic.seed_votes`: a hip outside the hull seeds from the nearest
    occupied voxel within 2 voxels of it), each voxel taking the hip it is geodesically
    nearer."""
    if not voxels:
        return []
    hip_ijk = np.floor((np.asarray(hips, float) - np.asarray(grid.origin, float)) / grid.voxel_size).astype(np.int64)
    ijk = np.concatenate(voxels)
    lo = np.maximum(np.minimum(hip_ijk.min(axis=0), ijk.min(axis=0)) - 4, 0)
    hi = np.minimum(np.maximum(hip_ijk.max(axis=0), ijk.max(axis=0)) + 5, grid.shape)
    lo[2], hi[2] = 0, int(np.clip(hip_ijk[:, 2].max() + 2, 1, grid.shape[2]))
    sizes = [len(v) for v in voxels]
    counts = seed_votes(occupancy, lo, hi, hip_ijk, ijk, np.repeat(np.arange(len(voxels)), sizes), len(voxels))
    return [0 if n and left >= share * n else 1 if n and right >= share * n else None
            for n, (_, left, right) in zip(sizes, counts)]
