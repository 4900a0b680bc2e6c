"""The feature tracker's state: one camera's tracker of one feature (:class:`Track`) and all
the tracker carries from frame to frame (:class:`TrackerState`), shared by the feature
tracker (:mod:`hullmocap.tracking.tracker`), its components (:mod:`~hullmocap.tracking.identity`,
:mod:`~hullmocap.tracking.redetect`, :mod:`~hullmocap.tracking.audit`, each holding the one
state object) and the reference tracker (:mod:`~hullmocap.tracking.reference`). It imports
none of them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hullmocap.skeleton.joints import FEATURE_NAMES

__all__ = ["Track", "TrackerState"]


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


@dataclass
class TrackerState:
    """What the feature tracker carries from frame to frame, every part of it (the rest of
    the tracker is its rig, configuration, caches and per-frame scratch), as
    :class:`hullmocap.fit.fitter.FitState` is for the fit; the checkpoint of a run writes it.

    Cameras and tracks: ``cameras`` the tracked cameras' rig indices (the front pair, or every
    camera), ``front`` the front pair's, ``tracks`` per tracked camera the five features'
    :class:`Track` (FEATURE_NAMES order).

    3D: ``xyz`` (5, 3) m and ``xyz_velocity`` (5, 3) m per frame, the features' last positions
    and their change; ``frame_no`` frames tracked.

    The body as the identity checks see it: ``shoulders`` (2, 3) m from the head and ``reach``
    (2,) m the arms' reach (from the init pose, then the fit's shoulders); ``lateral`` the
    body's horizontal left-to-right unit axis (2,) now, ``lateral0`` in the init pose,
    ``turned`` whether the fitted hips' axis is used; ``foot_top`` m the highest a foot is
    taken to be, ``feet_z0`` m the feet's height in the init pose; ``head_offset`` (2,) m the
    head's horizontal offset from the feet's centre, ``head_z`` m its height, in the init pose.

    Hands held close: ``hand_hist`` list of (frame, hands (2, 3) m) of the last triangulated
    frames; ``hands_entry`` None or (frame, positions (2, 3) m, velocities (2, 3) m per frame)
    when they came close; ``hands_apart`` triangulated frames apart since.

    The skin audit: ``trusted`` (5, 3) m, ``trusted_v`` (5, 3) m per frame, ``trusted_at``
    (5,) the frame each was trusted in (None until the first audit and after a restart);
    ``audit_frame`` frames since the first audit, ``audited_at`` the last audit's."""

    cameras: list[int]
    front: list[int]
    tracks: list[list[Track]]
    xyz: np.ndarray
    xyz_velocity: np.ndarray
    shoulders: np.ndarray
    reach: np.ndarray
    lateral: np.ndarray
    lateral0: np.ndarray
    foot_top: float
    feet_z0: float
    head_offset: np.ndarray
    head_z: float
    turned: bool = False
    hand_hist: list = field(default_factory=list)
    hands_entry: tuple | None = None
    hands_apart: int = 0
    frame_no: int = 0
    trusted: np.ndarray | None = None
    trusted_v: np.ndarray | None = None
    trusted_at: np.ndarray | None = None
    audit_frame: int = 0
    audited_at: int = 0

    def centres(self) -> np.ndarray:
        """The tracked centres (C_tracked, 5, 2) pixels, NaN where lost."""
        uv = np.full((len(self.tracks), len(FEATURE_NAMES), 2), np.nan)
        for k, tracks in enumerate(self.tracks):
            for i, t in enumerate(tracks):
                if not t.lost:
                    uv[k, i] = t.centre
        return uv
