"""Constants and small helpers shared by the feature tracker's modules
(:mod:`hullmocap.tracking.tracker` and its parts :mod:`~hullmocap.tracking.identity`,
:mod:`~hullmocap.tracking.redetect`, :mod:`~hullmocap.tracking.audit`;
:mod:`~hullmocap.tracking.reference`): the feature pairs, CamShift's termination criteria, the
histograms' ranges, the skin threshold, the missed-silhouette cost, a re-detection's trust
in the prediction and score limit, a silhouette's bounding box, two windows' overlap."""

from __future__ import annotations

import cv2
import numpy as np

from hullmocap.skeleton.joints import FOOT_FEATURES, HAND_FEATURES

PAIRS = (HAND_FEATURES, FOOT_FEATURES)   # (l_hand, r_hand), (l_foot, r_foot) in FEATURE_NAMES order
FOOT_PARTNER = {FOOT_FEATURES[0]: FOOT_FEATURES[1],     # a foot may hide the other foot
                FOOT_FEATURES[1]: FOOT_FEATURES[0]}     # in a front view
CAMSHIFT_TERM = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 10, 0.5)   # CamShift's criteria
HIST_RANGES = [0, 180, 0, 256]     # hue, saturation ranges of the histograms
SKIN_BACKPROJECTION = 32           # a pixel whose back-projection (0-255) exceeds this is the
#                                    feature's colour: skin blobs, re-detection candidates
MISSED_SILHOUETTE_PX = 25.0        # in the identity scores (pixels), a 3D point outside one
#                                    camera's silhouette costs this much, as an implausible place
#                                    (a foot above knee height) does


def prediction_trust(lost_frames: int) -> float:
    """The weight (0..1] of a feature's 3D prediction when re-detecting it after
    ``lost_frames`` frames lost: an old prediction counts less."""
    return 1.0 / (1.0 + lost_frames / 5.0)


def reacquire_limit(reacquire_px: float, lost_frames: int) -> float:
    """The worst score (pixels) a re-detected blob may have after ``lost_frames`` frames lost:
    ``reacquire_px``, widened by 10 % per frame lost up to 20 frames (3 times)."""
    return reacquire_px * (1 + 0.1 * min(lost_frames, 20))


def mask_box(mask: np.ndarray):
    """(x0, y0, x1, y1) bounding box of a silhouette (exclusive ends), None when empty."""
    cols, rows = np.flatnonzero(mask.any(axis=0)), np.flatnonzero(mask.any(axis=1))
    if len(cols) == 0:
        return None
    return int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1


def window_overlap(a, b) -> float:
    """Intersection area over the smaller window's area."""
    ix = max(0, min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1]))
    small = max(1, min(a[2] * a[3], b[2] * b[3]))
    return ix * iy / small
