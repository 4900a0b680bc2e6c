"""The identity checks of the feature trackers (:class:`IdentityChecks`, a component of
:class:`hullmocap.tracking.tracker.FeatureTracker` and of the reference tracker): the failures
colour trackers are known for that one camera's step cannot see, and what is done about them
(docs/tracking.md, the failure table): a pair exchanged in one camera (:meth:`~IdentityChecks.fix_swaps`),
hands exchanged in every camera beyond arm's reach (:meth:`~IdentityChecks.fix_reach`) or after
they were close (:meth:`~IdentityChecks.fix_hands_window`), the feet's checks
(:meth:`~IdentityChecks.fix_feet`, :meth:`~IdentityChecks.order_feet`), a hand's tracker on the
face (:meth:`~IdentityChecks.fix_head`), a hand's window grown over both hands held close
(:meth:`~IdentityChecks.one_blob`), the hands' steps split by a bisector
(:meth:`~IdentityChecks.split_masks`, off by default). The checks read and update the tracker's
:class:`~hullmocap.tracking.state.TrackerState`; :func:`beyond_reach` is the arm's-reach test
the skin audit shares.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from hullmocap.skeleton.joints import FEATURE_NAMES, FOOT_FEATURES

from .common import HIST_RANGES, MISSED_SILHOUETTE_PX, PAIRS, SKIN_BACKPROJECTION
from .config import TrackingConfig
from .services import TrackerServices
from .state import TrackerState

__all__ = ["IdentityChecks", "beyond_reach"]


def beyond_reach(state: TrackerState, f: int, point: np.ndarray, head: np.ndarray) -> float:
    """How far (m) hand ``f`` at ``point`` (3,) m lies beyond arm's reach of its shoulder (the
    head at ``head`` (3,) m; the shoulders' offsets and reach of ``state``); 0 for the other
    features."""
    if f not in PAIRS[0]:
        return 0.0
    a = PAIRS[0].index(f)
    return max(0.0, float(np.linalg.norm(point - head - state.shoulders[a])) - state.reach[a])


class IdentityChecks:
    """The identity checks (module docstring) on ``state``, the tracker's carried state, with
    ``config``; ``services`` the tracker's geometry and per-frame calls. Holds nothing of its
    own: every check reads and updates ``state``. The checks take and return a frame's
    observations as the tracker has them: ``uv`` (C_tracked, 5, 2) pixels, ``xyz`` (5, 3) m,
    ``err`` (C_tracked, 5) pixels, ``misses`` (5,) int, ``predicted_xyz`` (5, 3) m."""

    def __init__(self, state: TrackerState, config: TrackingConfig, services: TrackerServices):
        self.state, self.config, self.services = state, config, services

    def fix_reach(self, uv, xyz, err, misses, predicted_xyz):
        """Relabel the hands (in every camera) when, as labelled, one lies clearly beyond arm's
        reach of its own shoulder and, exchanged, both are within reach: the swap that leaves
        every camera consistent (after hands crossed), which the geometry cannot see.
        Shoulders follow the head at their init-pose offsets. Returns uv, xyz, err, misses
        (exchanged where relabelled); ``predicted_xyz`` (5, 3) is exchanged in place."""
        i, j = PAIRS[0]
        head, hand_i, hand_j = xyz[[0, i, j]].tolist()            # scalar: three points
        if not all(map(math.isfinite, head + hand_i + hand_j)):
            return uv, xyz, err, misses
        (si, sj), (ri, rj) = self.state.shoulders.tolist(), self.state.reach.tolist()
        beyond = max(math.dist(hand_i, [h + o for h, o in zip(head, si)]) - ri,
                     math.dist(hand_j, [h + o for h, o in zip(head, sj)]) - rj)
        if beyond < self.config.reach_swap_m:
            return uv, xyz, err, misses
        if max(math.dist(hand_j, [h + o for h, o in zip(head, si)]) - ri,
               math.dist(hand_i, [h + o for h, o in zip(head, sj)]) - rj) > 0:
            return uv, xyz, err, misses
        return self.relabel(uv, xyz, err, misses, predicted_xyz, i, j)

    def fix_feet(self, uv, xyz, err, misses, predicted_xyz):
        """The feet's checks the geometry of one frame cannot make. A foot triangulated above
        knee height, or a hand far beyond arm's reach (after ``fix_reach``), is on a wrong blob
        (counted as a silhouette miss, so that the camera that strays from the prediction is
        re-detected). Feet labelled the wrong way round along the
        body's lateral axis (the init pose's hand-to-hand direction; the person keeps roughly
        facing the front pair) by more than ``feet_order_m`` are relabelled in every camera,
        unless one is raised more than ``feet_order_raised_m`` above the init pose's feet: a
        raised foot crosses the midline (a kick, a crossing step; docs/tracking.md, "Why these
        settings").
        Returns uv, xyz, err, misses."""
        i, j = PAIRS[1]
        for f in (i, j):
            if xyz[f, 2] > self.state.foot_top:               # (NaN compares False)
                misses[f] += 1
        for f in PAIRS[0]:                               # a hand far beyond arm's reach
            if (np.isfinite(xyz[f]).all() and np.isfinite(xyz[0]).all()
                    and beyond_reach(self.state, f, xyz[f], xyz[0]) > self.config.reach_swap_m):
                misses[f] += 1
        if (np.isfinite(xyz[[i, j]]).all()
                and math.dist(xyz[i].tolist(), xyz[j].tolist()) < self.config.feet_apart_m):
            near = [math.dist(xyz[f].tolist(), predicted_xyz[f].tolist()) for f in (i, j)]
            misses[(i, j)[int(near[1] > near[0])]] += 1     # one foot's trackers on the other
        return self.order_feet(uv, xyz, err, misses, predicted_xyz)

    def order_feet(self, uv, xyz, err, misses, predicted_xyz):
        """Relabel the feet (every camera) when they lie the wrong way round along the lateral
        axis by more than ``feet_order_m``, neither misses a silhouette and neither is raised
        more than ``feet_order_raised_m`` (:meth:`fix_feet`). Also applied once more after a
        foot's re-detection, whose pairing of blobs across the cameras can exchange them.
        Returns uv, xyz, err, misses."""
        i, j = PAIRS[1]
        if not np.isfinite(xyz[[i, j]]).all():
            return uv, xyz, err, misses
        lx, ly = self.state.lateral
        side = (xyz[j, 0] - xyz[i, 0]) * lx + (xyz[j, 1] - xyz[i, 1]) * ly
        if not side < -self.config.feet_order_m or misses[i] or misses[j]:
            return uv, xyz, err, misses
        raised = max(xyz[i, 2], xyz[j, 2]) - self.state.feet_z0
        if raised > self.config.feet_order_raised_m:    # a raised foot may cross: its order tells nothing
            return uv, xyz, err, misses
        return self.relabel(uv, xyz, err, misses, predicted_xyz, i, j)

    def fix_hands_window(self, uv, xyz, err, predicted_xyz):
        """Decide the hands' labelling over the frames they were close: when they came closer
        than ``hands_close_m``, their positions and velocities were kept; once they have been
        ``hands_apart_m`` apart for 3 triangulated frames, the two ways of joining those states
        to the present ones (as labelled, or exchanged) are compared by the integrated squared
        acceleration of the cubic joining each hand's two states; the exchange is made (every
        camera) when it is ``hands_window_gain`` times smoother. Returns uv, xyz, err."""
        cfg = self.config
        i, j = PAIRS[0]
        hands = xyz[[i, j]]
        self.state.frame_no += 1
        if not np.isfinite(hands).all():
            return uv, xyz, err
        now, hist = self.state.frame_no, self.state.hand_hist
        hist.append((now, hands.copy()))
        if len(hist) > 4:
            del hist[0]
        d = float(np.linalg.norm(hands[0] - hands[1]))
        if self.state.hands_entry is None:
            if d < cfg.hands_close_m and len(hist) >= 3 and now - hist[-3][0] <= 6:
                (f0, p0), (fb, pb) = hist[-2], hist[-3]
                self.state.hands_entry = (f0, p0, (p0 - pb) / (f0 - fb))
                self.state.hands_apart = 0
            return uv, xyz, err
        if d < cfg.hands_apart_m:
            self.state.hands_apart = 0
            return uv, xyz, err
        self.state.hands_apart += 1
        if self.state.hands_apart < 3:
            return uv, xyz, err
        f0, p0, v0 = self.state.hands_entry
        self.state.hands_entry = None
        (f1, p1), (fb, pb) = hist[-1], hist[-3]
        v1, T = (p1 - pb) / (f1 - fb), float(f1 - f0)

        def cost(a, b):                       # cubic from (p0[a], v0[a]) to (p1[b], v1[b]) over T
            dp = p1[b] - p0[a]
            return (4.0 / T * (v0[a] @ v0[a] + v0[a] @ v1[b] + v1[b] @ v1[b])
                    - 12.0 / T ** 2 * dp @ (v0[a] + v1[b]) + 12.0 / T ** 3 * dp @ dp)
        same, crossed = cost(0, 0) + cost(1, 1), cost(0, 1) + cost(1, 0)
        if crossed * cfg.hands_window_gain < same:
            hist.clear()
            misses = np.zeros(len(FEATURE_NAMES), int)
            uv, xyz, err, _ = self.relabel(uv, xyz, err, misses, predicted_xyz, i, j)
        return uv, xyz, err

    def relabel(self, uv, xyz, err, misses, predicted_xyz, i, j):
        """Exchange features ``i`` and ``j`` in every camera (their colours stay), and in the
        predictions and the skin audit's trusted positions (in place); returns uv, xyz, err,
        misses exchanged."""
        for tr in self.state.tracks:
            tr[i], tr[j] = tr[j], tr[i]
            tr[i].hist, tr[j].hist = tr[j].hist, tr[i].hist      # keep each feature's colours
        order = np.arange(len(FEATURE_NAMES))
        order[[i, j]] = j, i
        audit = ((self.state.trusted, self.state.trusted_v, self.state.trusted_at)
                 if self.state.trusted is not None else ())
        for a in (self.state.xyz, self.state.xyz_velocity, predicted_xyz) + audit:
            a[[i, j]] = a[[j, i]]                                 # the predictions follow
        self.services.forget_predicted_uv()
        return uv[:, order], xyz[order], err[:, order], misses[order]

    def fix_head(self, predicted_xyz) -> bool:
        """A hand's tracker on the face, the head's elsewhere (drawn onto a hand, or lost),
        in one camera: the two are exchanged there (colours kept). Where the face is: the head
        stands over the feet as in the init pose (its horizontal offset from the feet's midpoint
        and its height then), projected into each camera; a hand's tracker within
        ``head_fix_near`` of the head's initial size from there while the head's tracker is
        farther than ``head_fix_far`` of it (or lost) is on the face. Returns whether anything
        was exchanged."""
        cfg = self.config
        if not cfg.head_fix:
            return False
        feet = self.state.xyz[list(FOOT_FEATURES)]
        if not np.isfinite(feet).all():
            return False
        anchor = np.array([*(feet[:, :2].mean(axis=0) + self.state.head_offset), self.state.head_z])
        changed = False
        for k, c in enumerate(self.state.cameras):
            tr = self.state.tracks[k]
            a = self.services.geometry.project(c, anchor[None])[0]
            size = float(max(tr[0].size0))
            if not np.isfinite(a).all() or size <= 0:
                continue
            dh = np.inf if tr[0].lost else float(np.linalg.norm(tr[0].centre - a))
            if dh <= cfg.head_fix_far * size:
                continue
            near = [(float(np.linalg.norm(tr[i].centre - a)), i) for i in PAIRS[0] if not tr[i].lost]
            if not near:
                continue
            d, i = min(near)
            if d >= cfg.head_fix_near * size:
                continue
            tr[0], tr[i] = tr[i], tr[0]
            tr[0].hist, tr[i].hist = tr[i].hist, tr[0].hist
            tr[0].size0, tr[i].size0 = tr[i].size0, tr[0].size0
            tr[0].mass0, tr[i].mass0 = tr[i].mass0, tr[0].mass0
            changed = True
        return changed

    def split_masks(self, k: int, mask8) -> dict:
        """The hands' silhouettes for this frame's steps in tracked camera ``k`` while their
        search windows overlap (hands passing each other, held close): each hand's ``mask8``
        (H, W) uint8 cut to its side of the bisector of the two hands' predicted centres, so
        that neither CAMShift window grows over both hands. {feature: mask}; empty otherwise."""
        if not self.config.split_hands:
            return {}
        i, j = PAIRS[0]
        a, b = self.state.tracks[k][i], self.state.tracks[k][j]
        if a.lost or b.lost:
            return {}
        boxes = [_search_box(t, self.config, mask8.shape) for t in (a, b)]
        (ax0, ay0, ax1, ay1), (bx0, by0, bx1, by1) = boxes
        x0, y0, x1, y1 = max(ax0, bx0), max(ay0, by0), min(ax1, bx1), min(ay1, by1)
        if x1 <= x0 or y1 <= y0:
            return {}
        pa, pb = a.centre + a.velocity, b.centre + b.velocity
        n = pa - pb
        if not np.isfinite(n).all() or n @ n < 1e-6:
            return {}
        mid = 0.5 * (pa + pb)
        ux0, uy0 = min(ax0, bx0), min(ay0, by0)          # the two search windows' union
        ux1, uy1 = max(ax1, bx1), max(ay1, by1)
        vs, us = np.mgrid[uy0:uy1, ux0:ux1]
        side = (us - mid[0]) * n[0] + (vs - mid[1]) * n[1]
        out = {}
        for f, keep in ((i, side >= 0), (j, side < 0)):
            m = mask8.copy()
            m[uy0:uy1, ux0:ux1] *= keep
            out[f] = m
        return out

    def one_blob(self, k: int, image, mask8, predicted_xyz) -> None:
        """A hand's window that CAMShift grew over two separate skin blobs (the hands held
        close: the window takes both and the other hand's tracker finds no blob of its own) is
        shrunk to one: the blob nearer this hand's predicted position than the other hand's.
        Looked at only while both hands move less than ``split_speed_m`` per frame (hands
        crossing at speed are the window decision's, :meth:`fix_hands_window`), where the
        window is ``split_growth`` times its initial area and the other hand's prediction
        projects within a window's size of it (else the blobs are parts of one hand)."""
        cfg = self.config
        tracks = self.state.tracks[k]
        speed = np.linalg.norm(self.state.xyz_velocity[list(PAIRS[0])], axis=1)
        if not (speed < cfg.split_speed_m).all():
            return
        for a, i in enumerate(PAIRS[0]):
            t = tracks[i]
            x, y, w, h = t.window
            if t.lost or w * h < cfg.split_growth * t.size0[0] * t.size0[1]:
                continue
            proj = self.services.predicted_uv(k, predicted_xyz)
            own, other = proj[i], proj[PAIRS[0][1 - a]]
            if not (np.isfinite(own).all() and np.isfinite(other).all()
                    and abs(other[0] - x - w / 2) <= w and abs(other[1] - y - h / 2) <= h):
                continue                          # the other hand is not near: one hand's blobs
            hsv = cv2.cvtColor(np.ascontiguousarray(image[y:y + h, x:x + w]), cv2.COLOR_BGR2HSV)
            bp = cv2.calcBackProject([hsv], [0, 1], t.hist, HIST_RANGES, 1)
            bp[mask8[y:y + h, x:x + w] == 0] = 0
            n, labels, stats, _ = cv2.connectedComponentsWithStats((bp > SKIN_BACKPROJECTION).astype(np.uint8), connectivity=8)
            if n < 3:
                continue
            mass = np.bincount(labels.ravel(), weights=bp.ravel().astype(float), minlength=n)[1:]
            big = [c + 1 for c in np.flatnonzero(mass >= 0.25 * mass.sum())]
            if len(big) < 2:
                continue
            ys, xs = np.indices(labels.shape)

            def centre(c):
                wgt = np.where(labels == c, bp, 0).astype(float)
                return np.array([x + (xs * wgt).sum() / wgt.sum(), y + (ys * wgt).sum() / wgt.sum()])
            cents = [centre(c) for c in big]
            rel = [np.linalg.norm(c - own) - np.linalg.norm(c - other) for c in cents]
            b = int(np.argmin(rel))
            bx, by, bw, bh = (int(v) for v in stats[big[b], :4])
            t.window = (x + bx, y + by, bw, bh)
            t.centre = cents[b]

    def fix_swaps(self, uv, xyz, err, misses, predicted_xyz) -> bool:
        """Exchange a left/right pair's trackers in one camera when that makes the pair
        consistent again: as found, the pair reprojects badly, leaves a silhouette or jumps
        away from its 3D prediction, and exchanged it fits much better. (Reprojection alone
        cannot tell: with cameras at one height, both hands lie on nearly the same epipolar
        line.) Returns whether anything was exchanged."""
        if len(self.state.cameras) < 2:
            return False
        cfg = self.config
        changed = False
        jumps = np.linalg.norm(xyz - predicted_xyz, axis=1)      # NaN where not triangulated
        worst_err = np.where(np.isnan(err), -np.inf, err).max(axis=0)   # over the views
        views = np.isfinite(uv[..., 0]).sum(axis=0)
        for i, j in PAIRS:
            if np.isnan(jumps[i]) != np.isnan(jumps[j]) and min(views[i], views[j]) == 1:
                changed |= self._fix_mixed_swap(uv, i, j, predicted_xyz)
                continue
            if np.isnan(jumps[i]) or np.isnan(jumps[j]):
                continue
            base = (float(max(worst_err[i], worst_err[j])) + MISSED_SILHOUETTE_PX * int(misses[i] + misses[j])
                    + cfg.jump_px_per_m * float(max(jumps[i], jumps[j])))
            if base < cfg.swap_threshold:
                continue
            changed |= self._exchange_if_better(uv, i, j, predicted_xyz, base, self._pair_score)
        return changed

    def _exchange_if_better(self, uv, i, j, predicted_xyz, base: float, score) -> bool:
        """Exchange features i and j in the one camera where that makes ``score`` (a pair
        score, lower is better) ``swap_gain`` times better than ``base``; whether it did."""
        best, best_k = base, None
        for k in range(len(self.state.cameras)):
            alt = uv.copy()
            alt[k, [i, j]] = alt[k, [j, i]]
            e = score(alt, i, j, predicted_xyz)
            if e < best:
                best, best_k = e, k
        if best_k is None or best * self.config.swap_gain >= base:
            return False
        tr = self.state.tracks[best_k]
        tr[i], tr[j] = tr[j], tr[i]
        tr[i].hist, tr[j].hist = tr[j].hist, tr[i].hist   # keep each feature's colours
        return True

    def _fix_mixed_swap(self, uv, i, j, predicted_xyz) -> bool:
        """The swap check where one of the pair triangulates and the other is seen by one
        camera only (its tracker there lost, often because its blob is held by the swapped
        one): exchange in the camera where that makes the pair fit much better."""
        base = self._mixed_score(uv, i, j, predicted_xyz)
        if base < self.config.swap_threshold:
            return False
        return self._exchange_if_better(uv, i, j, predicted_xyz, base, self._mixed_score)

    def _mixed_score(self, uv, i, j, predicted_xyz) -> float:
        """How badly a pair fits, each feature on its own: triangulated, its reprojection
        error, 25 px per silhouette missing it, its jump from the prediction and how far it lies
        beyond arm's reach (hands; both in pixels at jump_px_per_m); seen once, the distance of
        its prediction from the ray; unseen, 1000."""
        cfg = self.config
        pts, err, misses = self.services.triangulate_and_check(np.ascontiguousarray(uv[:, [i, j]]))
        total = 0.0
        for a, f in enumerate((i, j)):
            seen = np.flatnonzero(np.isfinite(uv[:, f, 0]))
            if np.isfinite(pts[a]).all():
                total += (float(np.nanmax(err[:, a])) + MISSED_SILHOUETTE_PX * int(misses[a])
                          + cfg.jump_px_per_m * (float(np.linalg.norm(pts[a] - predicted_xyz[f]))
                                                 + beyond_reach(self.state, f, pts[a], predicted_xyz[0])))
            elif len(seen) == 1:
                cam = self.services.sub[int(seen[0])]
                ray = cam.rays(uv[seen[0], f][None])[0]
                off = predicted_xyz[f] - cam.center
                total += cfg.jump_px_per_m * float(np.linalg.norm(off - (off @ ray) * ray))
            else:
                total += 1000.0
        return total

    def _pair_score(self, uv, i, j, predicted_xyz) -> float:
        """How badly a left/right pair fits: worst reprojection error (pixels), 25 pixels per
        camera whose silhouette misses a point, and its worst 3D distance from the prediction,
        in pixels at ``jump_px_per_m``."""
        pts, err, misses = self.services.triangulate_and_check(np.ascontiguousarray(uv[:, [i, j]]))
        if not np.all(np.isfinite(pts)):
            return np.inf
        jump = float(np.max(np.linalg.norm(pts - predicted_xyz[[i, j]], axis=1)))
        return float(np.nanmax(err)) + MISSED_SILHOUETTE_PX * int(misses.sum()) + self.config.jump_px_per_m * jump


def _search_box(t, config, shape):
    """Track ``t``'s search window this frame (x0, y0, x1, y1), exclusive ends: its window
    moved by its 2D velocity, grown by ``search_margin`` per side (as its CAMShift step)."""
    h, w = shape
    _, _, ww, hh = t.window
    cx, cy = t.centre[0] + t.velocity[0], t.centre[1] + t.velocity[1]
    mx = max(config.search_min_px, config.search_margin * ww)
    my = max(config.search_min_px, config.search_margin * hh)
    return (int(max(0, cx - ww / 2 - mx)), int(max(0, cy - hh / 2 - my)),
            int(min(w, cx + ww / 2 + mx + 1)), int(min(h, cy + hh / 2 + my + 1)))
