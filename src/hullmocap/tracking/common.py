"""Constants and small helpers shared by the feature tracker's modules
(:mod:`hullmocap.tracking.tracker` and its parts :mod:`~hullmocap.tracking.identity`,
:mod:`~hullmocap.tracking.redetect`, :mod:`~hullmocap.tracking.audit`;
:mod:`~hullmocap.tracking.reference`): the feature pairs, CamShift's termination criteria, the
histograms' ranges, a silhouette's bounding box, two windows' overlap."""

from __future__ import annotations

import cv2
import numpy as np

PAIRS = ((1, 2), (3, 4))           # (l_hand, r_hand), (l_foot, r_foot) in FEATURE_NAMES order
FOOT_PARTNER = {3: 4, 4: 3}        # a foot may hide the other foot in a front view
CAMSHIFT_TERM = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 10, 0.5)   # CamShift's criteria
HIST_RANGES = [0, 180, 0, 256]     # hue, saturation ranges of the histograms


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
