"""Re-detection of lost feature trackers (:class:`Redetection`, a component of
:class:`hullmocap.tracking.tracker.FeatureTracker` and of the reference tracker): the
silhouette's skin blobs as candidates, scored by triangulating each with the other cameras'
observations (reprojection, silhouettes, plausibility, distance from the prediction); a foot
lost in both front views re-detected in both at once. Not a hot path. :func:`take_blob` puts a
track on a blob (the skin audit re-seeds trackers with it too).
"""

from __future__ import annotations

import cv2
import numpy as np

from hullmocap.skeleton.joints import FEATURE_NAMES

from .common import (
    FOOT_PARTNER,
    HIST_RANGES,
    MISSED_SILHOUETTE_PX,
    PAIRS,
    SKIN_BACKPROJECTION,
    prediction_trust,
    reacquire_limit,
    window_overlap,
)
from .config import TrackingConfig
from .services import TrackerServices
from .state import Track, TrackerState

__all__ = ["Redetection", "take_blob"]


def take_blob(t: Track, box, centre) -> None:
    """Track ``t`` onto a blob: its window ``box`` (x, y, w, h) pixels, its centre ``centre``
    (2,) pixels, at rest, not lost."""
    t.window = tuple(int(v) for v in box)
    t.centre = np.array(centre, float)
    t.velocity = np.zeros(2)
    t.lost = False
    t.lost_frames = 0


class Redetection:
    """The re-detection (module docstring) of the lost trackers of ``state``, the tracker's
    carried state, with ``config``; ``services`` the tracker's geometry and per-frame calls
    (a candidate's check is the backend's :meth:`~hullmocap.tracking.services.TrackerServices.check_candidates`).
    Holds nothing of its own."""

    def __init__(self, state: TrackerState, config: TrackingConfig, services: TrackerServices):
        self.state, self.config, self.services = state, config, services

    def redetect(self, hsv_of, masks, predicted_xyz, reinit) -> bool:
        """Re-detect every lost tracker (``hsv_of(k)``: tracked camera k's image in HSV;
        ``masks``: the frame's silhouettes, every camera's; ``predicted_xyz`` (5, 3) m): where
        some camera still tracks the feature, in each lost camera against those observations
        (:meth:`_reacquire`); where none does, in two cameras at once (:meth:`_reacquire_joint`),
        so that no camera's guess from the prediction alone decides. Flags ``reinit`` (5,) in
        place; returns whether any tracker was lost. (Joint re-detection is for the feet only:
        for the hands, crossing near the head in ``reach``, it made identity swaps longer.)"""
        lost_any = False
        n = len(self.state.cameras)
        for i in range(len(FEATURE_NAMES)):
            lost = [k for k in range(n) if self.state.tracks[k][i].lost]
            if not lost:
                continue
            lost_any = True
            if len(lost) == n and n >= 2 and i in PAIRS[1]:
                if self._reacquire_joint(lost[:2], i, hsv_of, masks, predicted_xyz):
                    reinit[i] = True
                lost = lost[2:]
            for k in lost:
                if self._reacquire(k, i, hsv_of(k), masks[self.state.cameras[k]], predicted_xyz):
                    reinit[i] = True
        return lost_any

    def _candidates(self, k, i, hsv, mask):
        """Candidate blobs for feature ``i`` in tracked camera ``k``: boxes (N, 4) int, centres
        (N, 2). The silhouette's skin blobs (the feature's back-projection), minus what other
        trackers hold (so a hand touching the head is a blob of its own); and, a foot tracked
        in the front pair only, the blob the other foot holds (in walks one foot often hides
        the other in one front view; with more views the foot is seen elsewhere)."""
        t = self.state.tracks[k][i]
        taken = [o.window for o in self.state.tracks[k] if o is not t and not o.lost]
        boxes, centres = [], []
        box = self.services.silhouette_box(mask)   # blobs lie in the silhouette: its box only
        if box is not None:       # (the back-projection and labelling of a 320x240 image, 8x less)
            x0, y0, x1, y1 = box
            bp = cv2.calcBackProject([np.ascontiguousarray(hsv[y0:y1, x0:x1])], [0, 1], t.hist, HIST_RANGES, 1)
            blobs = ((bp > SKIN_BACKPROJECTION) & mask[y0:y1, x0:x1]).astype(np.uint8)
            for x, y, w, h in taken:
                blobs[max(0, y - y0):max(0, y + h - y0), max(0, x - x0):max(0, x + w - x0)] = 0
            n, _, stats, cents = cv2.connectedComponentsWithStats(blobs, connectivity=8)
            for b in range(1, n):
                bb = (int(stats[b, 0]) + x0, int(stats[b, 1]) + y0, int(stats[b, 2]), int(stats[b, 3]))
                if stats[b, cv2.CC_STAT_AREA] >= 3 and not any(window_overlap(bb, o) >= self.config.merge_overlap
                                                                for o in taken):
                    boxes.append(bb)
                    centres.append(cents[b] + (x0, y0))
        partner = FOOT_PARTNER.get(i)
        if partner is not None and len(self.state.cameras) == 2 and not self.state.tracks[k][partner].lost:
            boxes.append(tuple(self.state.tracks[k][partner].window))
            centres.append(self.state.tracks[k][partner].centre)
        return boxes, np.array(centres, float).reshape(-1, 2)

    def _implausible(self, i, X, head) -> np.ndarray:
        """A penalty (pixels) per candidate position ``X`` (N, 3) of feature ``i``: a foot above
        knee height counts as a silhouette missed (MISSED_SILHOUETTE_PX); a hand beyond arm's reach of its
        shoulder (the head at ``head``), its distance beyond at ``jump_px_per_m``."""
        if i in PAIRS[1]:
            return np.where(X[:, 2] > self.state.foot_top, MISSED_SILHOUETTE_PX, 0.0)
        if i in PAIRS[0] and np.isfinite(head).all():
            a = PAIRS[0].index(i)
            d = np.linalg.norm(X - head - self.state.shoulders[a], axis=1) - self.state.reach[a]
            return self.config.jump_px_per_m * np.maximum(0.0, d)
        return np.zeros(len(X))

    def _score(self, i, X, err, miss, predicted_xyz, trust):
        """Candidates' scores (N,) (lower is better; inf where not triangulated)."""
        with np.errstate(invalid="ignore"):
            score = (err + MISSED_SILHOUETTE_PX * miss + self._implausible(i, X, predicted_xyz[0])
                     + trust * self.config.jump_px_per_m * np.linalg.norm(X - predicted_xyz[i], axis=1))
        return np.where(np.isfinite(score), score, np.inf)

    def _reacquire(self, k, i, hsv, mask, predicted_xyz) -> bool:
        """Re-detect feature ``i`` in tracked camera ``k``: the candidate blob that, with the
        other cameras' observations of the feature, triangulates inside every silhouette, where
        the feature can be, and nearest its prediction; or, seen nowhere else, the blob nearest
        where the prediction projects. ``hsv``: the whole image in HSV."""
        t = self.state.tracks[k][i]
        cfg = self.config
        boxes, cents = self._candidates(k, i, hsv, mask)
        others = [kk for kk in range(len(self.state.cameras)) if kk != k and not self.state.tracks[kk][i].lost]
        trust = prediction_trust(t.lost_frames)
        limit = reacquire_limit(cfg.reacquire_px, t.lost_frames)
        best = None
        if len(cents) and others:     # every candidate triangulated with the other views at once
            uv = np.full((len(self.state.cameras), len(cents), 2), np.nan)
            uv[k] = cents
            for kk in others:
                uv[kk] = self.state.tracks[kk][i].centre
            score = self._score(i, *self.services.check_candidates(uv), predicted_xyz, trust)
            b = int(np.argmin(score))
            if score[b] < limit:
                best = b
        elif len(cents):
            target = self.services.sub[k].project(predicted_xyz[i][None])[0]
            if np.all(np.isfinite(target)):
                d = np.linalg.norm(cents - target, axis=1)
                b = int(np.argmin(d))
                if d[b] < limit:
                    best = b
        if best is None:
            t.lost_frames += 1
            return False
        take_blob(t, boxes[best], cents[best])
        return True

    def _reacquire_joint(self, ks, i, hsv_of, masks, predicted_xyz) -> bool:
        """Re-detect feature ``i``, lost in every camera, in tracked cameras ``ks`` (two) at
        once: the pair of candidate blobs whose triangulation scores best (as in
        :meth:`_reacquire`)."""
        k0, k1 = ks
        t0, t1 = self.state.tracks[k0][i], self.state.tracks[k1][i]
        b0, c0 = self._candidates(k0, i, hsv_of(k0), masks[self.state.cameras[k0]])
        b1, c1 = self._candidates(k1, i, hsv_of(k1), masks[self.state.cameras[k1]])
        lost_frames = min(t0.lost_frames, t1.lost_frames)
        if len(c0) and len(c1):
            uv = np.full((len(self.state.cameras), len(c0) * len(c1), 2), np.nan)
            uv[k0] = np.repeat(c0, len(c1), axis=0)
            uv[k1] = np.tile(c1, (len(c0), 1))
            score = self._score(i, *self.services.check_candidates(uv), predicted_xyz,
                                prediction_trust(lost_frames))
            if i in FOOT_PARTNER and not (self.state.tracks[k0][FOOT_PARTNER[i]].lost or self.state.tracks[k1][FOOT_PARTNER[i]].lost):
                score[-1] = np.inf           # the partner's blob in both: the partner itself
            b = int(np.argmin(score))
            if score[b] < reacquire_limit(self.config.reacquire_px, lost_frames):
                take_blob(t0, b0[b // len(c1)], c0[b // len(c1)])
                take_blob(t1, b1[b % len(c1)], c1[b % len(c1)])
                return True
        t0.lost_frames += 1
        t1.lost_frames += 1
        return False
