"""The tracker's straightforward per-frame code (:class:`ReferenceTracker`, the ``"reference"``
backend): the oracle the tests hold the fast :class:`hullmocap.tracking.tracker.FeatureTracker`
to, and the benchmark's baseline.

Plain and obvious: the whole image converted to HSV per camera, the silhouettes dilated whole,
every consistency check through :class:`hullmocap.camera.model.Rig`'s ``project`` and
``triangulate``. Initialization is shared with the fast tracker (``ReferenceTracker.start``);
the hot per-frame methods are overridden here (the trackers' steps, merges, the silhouette
test, triangulation, dropping trackers, and the check of re-detection candidates, which the
re-detection component calls back through the tracker as its
:class:`~hullmocap.tracking.services.TrackerServices`), so none of the fast path runs there.
The decisions that are not hot are shared, one piece of semantics in one place: the
components (``tracker.identity``, the swap and reach checks; ``tracker.redetection``;
``tracker.audit``) and the bookkeeping after the last triangulation (``_finish``). Same
results as the fast tracker up to floating-point rounding (``tests/test_tracking.py``).
"""

from __future__ import annotations

import cv2
import numpy as np

from hullmocap.skeleton.joints import FEATURE_NAMES

from .common import CAMSHIFT_TERM, PAIRS
from .state import Track
from .tracker import FeatureTracker, FrameFeatures

_DILATE = np.ones((5, 5), np.uint8)


class ReferenceTracker(FeatureTracker):
    """:class:`~hullmocap.tracking.tracker.FeatureTracker` with the straightforward per-frame code."""

    #: besides the feature tracker's: the dilated silhouettes of the frame (per-frame scratch)
    REBUILT = (*FeatureTracker.REBUILT, "_inside")

    def __init__(self, rig, state, config):
        super().__init__(rig, state, config)
        self._inside: list[np.ndarray] = []

    # -- per frame (reference) ----------------------------------------------------------------
    def update(self, images, masks) -> FrameFeatures:
        """Track one frame (``images``, ``masks``: one per camera of the rig)."""
        reinit = np.zeros(len(FEATURE_NAMES), bool)
        predicted_xyz = self.state.xyz + self.state.xyz_velocity
        self._inside = [cv2.dilate(m.view(np.uint8), _DILATE) for m in masks]
        self._masks, self._pred_uv = masks, {}     # for the shared components' calls
        hsvs = []
        for k, c in enumerate(self.state.cameras):
            hsv = cv2.cvtColor(images[c], cv2.COLOR_BGR2HSV)
            hsvs.append(hsv)
            mask8 = masks[c].view(np.uint8)
            split = self.identity.split_masks(k, mask8)                      # shared
            for i, t in enumerate(self.state.tracks[k]):
                if not t.lost:
                    self._step(t, hsv, split.get(i, mask8))
            self.identity.one_blob(k, images[c], mask8, predicted_xyz)      # shared
            self._resolve_merges(k, predicted_xyz)
        uv = self.state.centres()
        xyz = self.sub.triangulate(uv, refine=False)
        misses = self._misses_where_finite(xyz)
        err = self.sub.reprojection_error(np.nan_to_num(xyz), uv)
        if self.identity.fix_swaps(uv, xyz, err, misses, predicted_xyz):              # shared
            uv = self.state.centres()
            xyz = self.sub.triangulate(uv, refine=False)
            misses = self._misses_where_finite(xyz)
            err = self.sub.reprojection_error(np.nan_to_num(xyz), uv)
        uv, xyz, err, misses = self.identity.fix_reach(uv, xyz, err, misses, predicted_xyz)   # shared
        uv, xyz, err, misses = self.identity.fix_feet(uv, xyz, err, misses, predicted_xyz)    # shared
        if self.identity.fix_head(predicted_xyz):                                              # shared
            uv = self.state.centres()
            xyz = self.sub.triangulate(uv, refine=False)
            misses = self._misses_where_finite(xyz)
            err = self.sub.reprojection_error(np.nan_to_num(xyz), uv)
        dropped = self._drop_inconsistent(uv, misses, predicted_xyz)
        lost_any = self.redetection.redetect(lambda k: hsvs[k], masks, predicted_xyz, reinit)   # shared
        if lost_any or dropped:
            uv = self.state.centres()
            xyz = self.sub.triangulate(uv, refine=False)
            err = self.sub.reprojection_error(np.nan_to_num(xyz), uv)
            if reinit[list(PAIRS[1])].any():                                       # shared
                uv, xyz, err, _ = self.identity.order_feet(uv, xyz, err, np.zeros(len(FEATURE_NAMES), int),
                                                           predicted_xyz)
        if self.config.audit:
            uv, xyz, err = self.audit.run(images, masks, uv, xyz, err, reinit)             # shared
        return self._finish(uv, xyz, err, reinit, predicted_xyz)   # shared with the fast one

    def _misses(self, points: np.ndarray) -> np.ndarray:
        """For each point (N, 3): how many of the rig's cameras see it outside their
        (slightly dilated) silhouette; a point of the body lies inside every one."""
        out = np.zeros(len(points), int)
        for cam, inside in zip(self.rig, self._inside):
            h, w = inside.shape
            uv = np.floor(cam.project(points) + 0.5)
            with np.errstate(invalid="ignore"):
                ok = (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
            if ok.any():
                px = uv[ok].astype(int)
                out[ok] += inside[px[:, 1], px[:, 0]] == 0
        return out

    def _misses_where_finite(self, xyz) -> np.ndarray:
        ok = np.isfinite(xyz).all(axis=1)
        misses = np.zeros(len(xyz), int)
        if ok.any():
            misses[ok] = self._misses(xyz[ok])
        return misses

    def _drop_inconsistent(self, uv, misses, predicted_xyz) -> bool:
        """A feature triangulated outside a silhouette has a tracker on the wrong blob: drop
        the camera whose observation lies farther from where the prediction projects.
        Returns whether any tracker was dropped."""
        for i in np.flatnonzero(misses > 0):
            dev = [np.linalg.norm(uv[k, i] - self.sub[k].project(predicted_xyz[i][None])[0])
                   if np.isfinite(uv[k, i]).all() else -1 for k in range(len(self.state.cameras))]
            self.state.tracks[int(np.argmax(dev))][i].lost = True
        return bool((misses > 0).any())

    def _step(self, t: Track, hsv, mask8) -> None:
        cfg = self.config
        h, w = mask8.shape
        x, y, ww, hh = t.window
        cx, cy = t.centre + t.velocity
        mx = max(cfg.search_min_px, cfg.search_margin * ww)
        my = max(cfg.search_min_px, cfg.search_margin * hh)
        x0, y0 = int(max(0, cx - ww / 2 - mx)), int(max(0, cy - hh / 2 - my))
        x1, y1 = int(min(w, cx + ww / 2 + mx + 1)), int(min(h, cy + hh / 2 + my + 1))
        if x1 - x0 < 2 or y1 - y0 < 2:
            t.lost = True
            return
        bp = cv2.calcBackProject([np.ascontiguousarray(hsv[y0:y1, x0:x1])], [0, 1], t.hist, [0, 180, 0, 256], 1)
        np.multiply(bp, mask8[y0:y1, x0:x1], out=bp)      # the silhouette only (mask is 0/1)
        inner = (int(max(0, cx - ww / 2 - x0)), int(max(0, cy - hh / 2 - y0)), max(int(ww), 1), max(int(hh), 1))
        inner = (min(inner[0], x1 - x0 - 1), min(inner[1], y1 - y0 - 1),
                 min(inner[2], x1 - x0 - inner[0]), min(inner[3], y1 - y0 - inner[1]))
        _, win = cv2.CamShift(bp, inner, CAMSHIFT_TERM)
        wx, wy, wwid, whei = _clamp_window(win, t.size0, cfg.max_growth, bp.shape)
        sub = bp[wy:wy + whei, wx:wx + wwid]
        m = cv2.moments(sub)
        if wwid < 1 or whei < 1 or m["m00"] < cfg.lost_fraction * t.mass0:
            t.lost = True
            return
        centre = np.array([x0 + wx + m["m10"] / m["m00"], y0 + wy + m["m01"] / m["m00"]])
        t.velocity = 0.5 * t.velocity + 0.5 * (centre - t.centre)
        t.centre = centre
        t.window = (x0 + wx, y0 + wy, wwid, whei)

    def _resolve_merges(self, k: int, predicted_xyz) -> None:
        tracks = self.state.tracks[k]
        proj = None
        for i in range(len(tracks)):
            for j in range(i + 1, len(tracks)):
                a, b = tracks[i], tracks[j]
                if a.lost or b.lost or _overlap(a.window, b.window) < self.config.merge_overlap:
                    continue
                if proj is None:
                    proj = self.rig[self.state.cameras[k]].project(predicted_xyz)
                da = np.linalg.norm(proj[i] - a.centre)
                db = np.linalg.norm(proj[j] - b.centre)
                (a if da > db else b).lost = True

    def check_candidates(self, uv):
        """Candidate observations ``uv`` (C_tracked, N, 2) one by one through the rig:
        triangulated (N, 3), worst reprojection error (N,), silhouette misses (N,)."""
        n = uv.shape[1]
        X, err, miss = np.full((n, 3), np.nan), np.full(n, -np.inf), np.zeros(n, int)
        for b in range(n):
            x = self.sub.triangulate(uv[:, b:b + 1], refine=False)
            if not np.isfinite(x).all():
                continue
            X[b] = x[0]
            err[b] = float(np.nanmax(self.sub.reprojection_error(x, uv[:, b:b + 1])))
            miss[b] = self._misses(x)[0]
        return X, err, miss


def _clamp_window(win, size0, growth, shape):
    """CAMShift's window, no larger than ``growth`` times the initial size (it would otherwise
    swallow a neighbouring skin blob), around its own centre, inside the image."""
    x, y, w, h = win
    mw = max(8, int(growth * size0[0]))
    mh = max(8, int(growth * size0[1]))
    if w > mw:
        x, w = x + (w - mw) // 2, mw
    if h > mh:
        y, h = y + (h - mh) // 2, mh
    x, y = max(0, min(x, shape[1] - 1)), max(0, min(y, shape[0] - 1))
    return x, y, max(1, min(w, shape[1] - x)), max(1, min(h, shape[0] - y))


def _overlap(a, b) -> float:
    """Intersection area over the smaller window's area."""
    ix = max(0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    small = max(1, min(a[2] * a[3], b[2] * b[3]))
    return ix * iy / small
