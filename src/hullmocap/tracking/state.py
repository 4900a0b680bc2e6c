"""The state of one camera's tracker of one feature (:class:`Track`), shared by the feature
tracker (:mod:`hullmocap.tracking.tracker`), its parts (:mod:`~hullmocap.tracking.identity`,
:mod:`~hullmocap.tracking.redetect`, :mod:`~hullmocap.tracking.audit`) and the reference
tracker (:mod:`~hullmocap.tracking.reference`). It imports none of them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Track"]


@dataclass
class Track:
    """One camera's CamShift tracker of one feature: ``hist`` (hue_bins, sat_bins) float32
    hue-saturation histogram 0..255; ``window`` (x, y, w, h) pixels; ``centre`` (u, v) and
    ``velocity`` (2,) pixels, pixels per frame; ``mass0`` the back-projection mass at
    initialization; ``lost``; ``size0`` the window's (w, h) at initialization; ``lost_frames``
    frames lost in a row. ``table``/``table_of``: a cache, ``hist``'s back-projection per
    (hue, saturation) byte pair and the histogram it was made from."""

    hist: np.ndarray
    window: tuple
    centre: np.ndarray
    velocity: np.ndarray
    mass0: float
    lost: bool = False
    size0: tuple = (0, 0)
    lost_frames: int = 0
    table: np.ndarray | None = None
    table_of: np.ndarray | None = None
