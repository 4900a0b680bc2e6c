"""The skin audit of the feature trackers (:class:`SkinAudit`, a component of
:class:`hullmocap.tracking.tracker.FeatureTracker` and of the reference tracker): a check, in
3D and over every camera of the rig, that each hand and foot tracker sits on a skin blob of its
own, and the fix where one does not.

Head, hands and bare feet are one colour, so which blob is whose is geometry alone. Per
audited frame: every camera's skin blobs (any feature's colours, inside the silhouette) are
triangulated pair by pair into 3D *skin points* (kept where they reproject within
``audit_px`` and lie in every silhouette); a hand or foot pair is in trouble when a member
sits on no point (``audit_on_m``), both sit on one, or one is implausible, while a *clean*
point is free; the pair is then re-placed on the points nearest its members' trusted
positions (with a cost for the wrong side of the body) when that is ``audit_gain_m`` better,
and re-seeded on those blobs in the tracked cameras. A hand or foot re-detected in one
tracked camera only, on another feature's skin point ``audit_near_m`` from where it was last
trusted, has that view dropped again. With fewer than three cameras there is no audit; it
runs where a cheap sign calls for it (:meth:`SkinAudit._audit_due`), otherwise every
``audit_every`` frames.

Positions are world metres, pixels in the tracked cameras' images (docs/conventions.md). What
the audit carries from frame to frame (the trusted positions, its frame count) is in the
tracker's :class:`~hullmocap.tracking.state.TrackerState`. The steps in full and why each
setting: docs/tracking.md, "Long captures: the skin audit" and "Why these settings".
"""

from __future__ import annotations

import itertools
import math

import cv2
import numpy as np

from hullmocap.camera.model import Rig

from .camshift import backproject, backprojection_table
from .common import HIST_RANGES, PAIRS, SKIN_BACKPROJECTION, mask_box
from .config import TrackingConfig
from .geometry import RigGeometry
from .identity import beyond_reach
from .redetect import take_blob
from .services import TrackerServices
from .state import TrackerState

__all__ = ["SkinAudit"]

#: the cost of a pair member that sits on no skin point (metres of distance)
_MISSING_M = 0.30
#: a trusted position is carried on with its velocity for at most this many frames
_AHEAD_FRAMES = 8


class SkinAudit:
    """The skin audit (module docstring) of the trackers of ``state``, the tracker's carried
    state, with ``config``, over every camera of ``rig`` (the tracker's whole rig; the tracked
    cameras are ``state.cameras``); ``services`` the tracker's geometry and per-frame calls.
    Holds caches only: the whole rig's geometry and per camera the skin colours' lookup table."""

    def __init__(self, state: TrackerState, config: TrackingConfig, rig: Rig, services: TrackerServices):
        self.state, self.config, self.rig, self.services = state, config, rig, services
        self._geometry_all: RigGeometry | None = None     # every camera's, built when first needed
        self._skin_tables: dict = {}                      # camera -> (histograms' ids, table)

    def run(self, images, masks, uv, xyz, err, reinit):
        """Audit the hands and feet (module docstring) after the frame's tracking: ``images``,
        ``masks`` the frame, every camera of the rig; ``uv`` (C_tracked, 5, 2), ``xyz`` (5, 3),
        ``err`` (C_tracked, 5) as tracked. Re-seeds the trackers moved (flagged in ``reinit``
        in place); returns uv, xyz, err, updated."""
        cfg = self.config
        if len(self.rig) < 3:             # two views: the skin points are the trackers' own pairs
            return uv, xyz, err
        if self.state.trusted is None:
            self.state.trusted = self.state.xyz.copy()                  # position (5, 3), m
            self.state.trusted_v = np.zeros_like(self.state.xyz)        # velocity (5, 3), m per frame
            self.state.trusted_at = np.zeros(len(self.state.xyz), int)  # the frame it was trusted in
            self.state.audit_frame = self.state.audited_at = 0
        self.state.audit_frame += 1
        if not self._audit_due(xyz, err, reinit):
            return uv, xyz, err
        self.state.audited_at = self.state.audit_frame
        blobs = [self.skin_blobs(c, images[c], masks[c]) for c in range(len(self.rig))]
        points, seen, support = self.skin_points(blobs, masks)
        if not len(points):
            return uv, xyz, err
        with np.errstate(invalid="ignore"):
            dist = np.linalg.norm(xyz[:, None] - points[None], axis=-1)          # (5, P)
        dist = np.where(np.isfinite(dist), dist, np.inf)
        near = dist.argmin(axis=1)                                               # (5,)
        holds = (dist[np.arange(len(xyz)), near] < cfg.audit_on_m) & np.array(
            [self._plausible(i, xyz[i]) for i in range(len(xyz))])
        dropped = self._drop_borrowed_views(uv, points, seen, near, holds, reinit)
        supported = self.supported(support)                                     # (P,)
        self.update_trust(xyz, points, near, holds, supported)
        head = xyz[0] if np.isfinite(xyz[0]).all() else self.state.xyz[0]
        clean = (~(dist < cfg.audit_on_m).any(axis=0) & supported
                 & (np.linalg.norm(points - head, axis=1) > cfg.audit_head_m))         # (P,)
        moved = False
        for pair in PAIRS:
            moved |= self._fix_pair(pair, points, seen, near, holds, clean, reinit)
        if moved or dropped:
            uv = self.state.centres()
            xyz, err, _ = self.services.triangulate_and_check(uv, silhouettes=False)
        return uv, xyz, err

    def _drop_borrowed_views(self, uv, points, seen, near, holds, reinit) -> bool:
        """A hand or foot re-detected this frame in one tracked camera only, on a blob that is
        a skin point another feature sits on, ``audit_near_m`` or more from where this feature
        was last trusted (a hand hidden from every camera at the hip, whose re-detection took
        the edge of the head's blob; not a hand held to the face): that tracker is dropped
        again, so that the feature stays where it was instead of going to that camera's ray
        through the other's blob. Returns whether any was dropped."""
        dropped = False
        for f in (*PAIRS[0], *PAIRS[1]):
            views = np.flatnonzero(np.isfinite(uv[:, f, 0]))
            if len(views) != 1 or not reinit[f]:
                continue
            k = int(views[0])
            c, (u, v) = self.state.cameras[k], uv[k, f]
            for o in range(len(holds)):
                if o == f or not holds[o] or seen[near[o]][c] is None:
                    continue
                x, y, w, h = seen[near[o]][c][0]
                far = np.linalg.norm(points[near[o]] - self.state.trusted[f]) >= self.config.audit_near_m
                if far and x <= u < x + w and y <= v < y + h:
                    self.state.tracks[k][f].lost = dropped = True
                    break
        return dropped

    def supported(self, support) -> np.ndarray:
        """Which skin points (``support`` (P,): cameras that see each on a blob) are seen by
        ``audit_support`` cameras (all of them on a smaller rig): (P,) bool."""
        return np.asarray(support) >= min(self.config.audit_support, len(self.rig))

    def update_trust(self, xyz, points, near, holds, supported) -> None:
        """A hand or foot sitting alone on a skin point (nobody else on it), plausibly, and
        apart from its partner (hands ``audit_apart_m``, feet ``feet_apart_m``: closer, which
        is which is a guess) is trusted there, if the point is seen on a blob by
        ``audit_support`` cameras (``supported`` (P,) bool; the standard of a clean point: a point
        one camera's blob supports is where a tracker that jumped onto a merged blob sits:
        docs/tracking.md, "Why these settings"); the velocity from consecutive trusted frames."""
        cfg, now = self.config, self.state.audit_frame
        for pair, close in zip(PAIRS, (cfg.audit_apart_m, cfg.feet_apart_m)):
            for i, j in (pair, pair[::-1]):
                apart = not np.linalg.norm(xyz[i] - xyz[j]) <= close      # (NaN: apart)
                alone = not any(holds[o] and near[o] == near[i] for o in range(len(xyz)) if o != i)
                if holds[i] and apart and alone and supported[near[i]]:
                    step = points[near[i]] - self.state.trusted[i]
                    self.state.trusted_v[i] = (0.5 * self.state.trusted_v[i] + 0.5 * step
                                          if self.state.trusted_at[i] == now - 1 else 0.0)
                    self.state.trusted[i], self.state.trusted_at[i] = points[near[i]], now

    def _fix_pair(self, pair, points, seen, near, holds, clean, reinit) -> bool:
        """Re-place ``pair`` (module docstring, steps 3-5) when it is in trouble and a clean
        skin point (``clean`` (P,): nobody on it, seen by ``audit_support`` cameras, away from
        the head) lies ``audit_apart_m`` from what its members hold. Returns whether a tracker
        moved."""
        cfg = self.config
        i, j = pair
        shared = holds[i] and holds[j] and near[i] == near[j]
        if holds[i] and holds[j] and not shared:
            return False
        here = [points[near[f]] for f in pair if holds[f]]
        free = [int(p) for p in np.flatnonzero(clean)
                if all(np.linalg.norm(points[p] - h) > cfg.audit_apart_m for h in here)]
        if not free:
            return False
        best = self._assign(pair, points, free + sorted({int(near[f]) for f in pair if holds[f]}))
        if best is None:
            return False
        if holds[i] and holds[j]:
            current = self._pair_cost(pair, points[near[i]], points[near[j]])
        else:
            current = sum(self._cost(f, points[near[f]]) if holds[f] else _MISSING_M for f in pair)
        if best[0] + cfg.audit_gain_m >= current:
            return False
        moved = False
        for f, p in zip(pair, best[1]):
            if holds[f] and near[f] == p and not shared:
                continue
            self._reseed(f, seen[p])
            self.state.trusted[f], self.state.trusted_v[f], self.state.trusted_at[f] = points[p], 0.0, self.state.audit_frame
            self.state.xyz[f], self.state.xyz_velocity[f] = points[p], 0.0      # where it is predicted next
            clean[p] = False                                        # (for the other pair)
            reinit[f] = moved = True
        if moved and pair == PAIRS[0]:       # the crossing check's states were the wrong hands'
            self.state.hand_hist, self.state.hands_entry, self.state.hands_apart = [], None, 0
        return moved

    def _audit_due(self, xyz, err, reinit) -> bool:
        """Whether this frame is audited: a hand or foot not triangulated or re-detected, its
        views disagreeing by more than ``audit_px``, implausible, the hands closer than
        ``audit_near_m`` or the feet than ``audit_apart_m`` (two trackers on one blob look like
        that; feet stand that far apart), a hand ``audit_near_m`` from the head, or
        ``audit_every`` frames since the last audit."""
        cfg = self.config
        if self.state.audit_frame - self.state.audited_at >= cfg.audit_every:
            return True
        for (i, j), near in zip(PAIRS, (cfg.audit_near_m, cfg.audit_apart_m)):
            if reinit[i] or reinit[j] or not (np.isfinite(xyz[i]).all() and np.isfinite(xyz[j]).all()):
                return True
            if np.linalg.norm(xyz[i] - xyz[j]) < near:
                return True
            with np.errstate(invalid="ignore"):
                if np.nanmax(err[:, [i, j]]) > cfg.audit_px:      # the views disagree
                    return True
            if not (self._plausible(i, xyz[i]) and self._plausible(j, xyz[j])):
                return True
        with np.errstate(invalid="ignore"):           # a hand near the face
            return bool((np.linalg.norm(xyz[list(PAIRS[0])] - xyz[0], axis=1) < cfg.audit_near_m).any())

    def _plausible(self, i, X) -> bool:
        """Whether feature ``i`` may be at ``X`` (3,): a foot not above knee height, a hand
        within arm's reach (plus ``reach_swap_m``) of its shoulder."""
        if not np.isfinite(X).all():
            return False
        if i in PAIRS[1]:
            return bool(X[2] <= self.state.foot_top)
        if i in PAIRS[0]:
            return beyond_reach(self.state, i, X, self.state.xyz[0]) <= self.config.reach_swap_m
        return True

    def _cost(self, f, X) -> float:
        """What putting feature ``f`` at skin point ``X`` costs (metres): the distance from its
        last trusted position, plus 1 m per metre beyond arm's reach; inf for a foot above knee
        height."""
        if f in PAIRS[1] and X[2] > self.state.foot_top:
            return math.inf
        ahead = min(self.state.audit_frame - self.state.trusted_at[f], _AHEAD_FRAMES)
        ref = self.state.trusted[f] + ahead * self.state.trusted_v[f]
        cost = float(np.linalg.norm(X - ref)) + beyond_reach(self.state, f, X, self.state.xyz[0])
        if f in PAIRS[0]:                 # nearer its own shoulder than the other's
            own, other = (self.state.xyz[0] + self.state.shoulders[a] for a in (PAIRS[0].index(f), 1 - PAIRS[0].index(f)))
            cost += self.config.audit_side_w * float(np.linalg.norm(X - own) - np.linalg.norm(X - other))
        return cost

    def _pair_cost(self, pair, Xa, Xb) -> float:
        """:meth:`_cost` of a pair's two features at ``Xa`` and ``Xb``; feet the wrong way round
        along the body's lateral axis cost ``audit_side_w`` per metre more."""
        cost = self._cost(pair[0], Xa) + self._cost(pair[1], Xb)
        if pair == PAIRS[1]:
            order = float((Xb[:2] - Xa[:2]) @ self.state.lateral)         # the right foot to the right
            cost += self.config.audit_side_w * max(0.0, -order)
        return cost

    def _assign(self, pair, points, options):
        """The cheapest placement of ``pair``'s two features on distinct skin points among
        ``options``: (total cost, (point of the first, point of the second)), or None."""
        best = None
        for a, b in itertools.permutations(options, 2):
            c = self._pair_cost(pair, points[a], points[b])
            if best is None or c < best[0]:
                best = (c, (a, b))
        return None if best is None or not math.isfinite(best[0]) else best

    def _reseed(self, f, seen) -> None:
        """Feature ``f``'s trackers onto a skin point: in each tracked camera the blob it was
        seen on (``seen``: per rig camera, (box, centre) or None), lost where it was not."""
        for k, c in enumerate(self.state.cameras):
            t = self.state.tracks[k][f]
            if seen[c] is None:
                t.lost = True
            else:
                take_blob(t, *seen[c])

    def _skin_table(self, c) -> np.ndarray:
        """(256, 256) uint8 0/1: which (hue, saturation) byte pairs any feature's histogram
        (camera ``c``'s if it is tracked, else the first tracked camera's) back-projects above
        ``SKIN_BACKPROJECTION``; cached while the histograms are the same (they only change places)."""
        k = self.state.cameras.index(c) if c in self.state.cameras else 0
        key = frozenset(id(t.hist) for t in self.state.tracks[k])
        cache = self._skin_tables
        if c not in cache or cache[c][0] != key:
            table = np.zeros((256, 256), bool)
            for t in self.state.tracks[k]:
                table |= backprojection_table(t.hist, HIST_RANGES) > SKIN_BACKPROJECTION
            cache[c] = (key, table.astype(np.uint8))
        return cache[c][1]

    def skin_blobs(self, c, image, mask):
        """Camera ``c``'s skin blobs: (labels, x0, y0), the label image of the silhouette's box
        (int32, 0: none, blob n is n + 1) and its corner, or None where the silhouette is
        empty; boxes (N, 4), centres (N, 2)."""
        box = mask_box(mask)
        if box is None:
            return None, [], np.zeros((0, 2))
        x0, y0, x1, y1 = box
        skin = backproject(image[y0:y1, x0:x1], mask[y0:y1, x0:x1], self._skin_table(c))
        n, lab, stats, cents = cv2.connectedComponentsWithStats(skin, connectivity=8)
        big = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= 3) + 1
        keep = np.zeros(n, np.int32)
        keep[big] = np.arange(1, len(big) + 1)
        boxes = [(int(stats[b, 0]) + x0, int(stats[b, 1]) + y0, int(stats[b, 2]), int(stats[b, 3])) for b in big]
        return (keep[lab], x0, y0), boxes, cents[big] + (x0, y0)

    def skin_points(self, blobs, masks):
        """3D skin points from every camera pair's blobs (module docstring): points (P, 3);
        per point, per rig camera, (box, centre) of the blob it was seen on or None; and per
        point how many cameras saw it on a blob (P,)."""
        cfg = self.config
        if self._geometry_all is None:
            self._geometry_all = RigGeometry(self.rig, list(range(len(self.rig))))
        geo = self._geometry_all
        n = len(self.rig)
        rays = [self.rig[c].rays(blobs[c][2]) if len(blobs[c][2]) else None for c in range(n)]
        parts = []
        for c0, c1 in itertools.combinations(range(n), 2):   # every pair's blob pairs, one check
            if rays[c0] is None or rays[c1] is None:
                continue
            # first the pairs whose rays pass within audit_join_m of each other (cheap)
            normal = np.cross(rays[c0][:, None], rays[c1][None])               # (A, B, 3)
            base = self.rig[c1].center - self.rig[c0].center
            with np.errstate(invalid="ignore", divide="ignore"):
                gap = np.abs(normal @ base) / np.linalg.norm(normal, axis=-1)
            ia, ib = np.nonzero(gap < cfg.audit_join_m)
            if len(ia):
                uv = np.full((n, len(ia), 2), np.nan)
                uv[c0], uv[c1] = blobs[c0][2][ia], blobs[c1][2][ib]
                parts.append(uv)
        if not parts:
            return np.zeros((0, 3)), [], np.zeros(0, int)
        # a camera with an empty silhouette (a dropout) is left out of the silhouette test
        empty = [b[0] is None for b in blobs]
        masks = [np.ones_like(m) if e else m for m, e in zip(masks, empty)]
        X, err, miss = geo.check(np.concatenate(parts, axis=1), masks)
        with np.errstate(invalid="ignore"):
            ok = (np.where(np.isnan(err), -np.inf, err).max(axis=0) < cfg.audit_px) & (miss == 0)
        X = X[ok & np.isfinite(X).all(axis=1)]
        uv_all = geo.project_all(X)                                               # (C, N, 2)
        with np.errstate(invalid="ignore"):             # in every image that sees the person
            in_view = np.all([(uv[:, 0] >= 0) & (uv[:, 0] < cam.size[0]) & (uv[:, 1] >= 0)
                              & (uv[:, 1] < cam.size[1]) for uv, cam, e in zip(uv_all, self.rig, empty)
                              if not e], axis=0)      # (a silhouette test passes a point
        X, uv_all = X[in_view], uv_all[:, in_view]    # outside the image)
        if not len(X):
            return np.zeros((0, 3)), [], np.zeros(0, int)
        seen_lab = np.zeros((n, len(X)), np.int32)      # the blob each point projects onto
        for c, uv in enumerate(uv_all):
            if empty[c]:
                continue
            labels, x0, y0 = blobs[c][0]
            h, w = labels.shape
            with np.errstate(invalid="ignore"):
                px = np.floor(uv + 0.5) - (x0, y0)
                inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
            px = px[inside].astype(np.int64)
            seen_lab[c, inside] = labels[px[:, 1], px[:, 0]]
        support = (seen_lab > 0).sum(axis=0)
        order = np.argsort(-support, kind="stable")
        close = np.linalg.norm(X[:, None] - X[None], axis=-1) < cfg.audit_join_m
        taken = np.zeros(len(X), bool)
        points, seen, kept = [], [], []
        for m in order:                  # most supported first; those within join distance merge
            if taken[m]:
                continue
            taken |= close[m]
            points.append(X[m])
            kept.append(int(support[m]))
            seen.append([None if seen_lab[c, m] == 0 else
                         (blobs[c][1][seen_lab[c, m] - 1], blobs[c][2][seen_lab[c, m] - 1]) for c in range(n)])
        return np.array(points), seen, np.array(kept, int)
