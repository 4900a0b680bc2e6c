"""What the feature tracker's components (:class:`~hullmocap.tracking.identity.IdentityChecks`,
:class:`~hullmocap.tracking.redetect.Redetection`, :class:`~hullmocap.tracking.audit.SkinAudit`)
ask of the tracker they serve, besides its :class:`~hullmocap.tracking.state.TrackerState` and
:class:`~hullmocap.tracking.config.TrackingConfig`: the tracked cameras and their geometry,
and the per-frame calls a tracker backend implements in its own way
(:class:`hullmocap.tracking.tracker.FeatureTracker` the fast one,
:class:`hullmocap.tracking.reference.ReferenceTracker` the straightforward one). The tracker
itself is the components' :class:`TrackerServices`, so a backend's versions of these calls
are the ones the components make."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from hullmocap.camera.model import Rig

from .geometry import RigGeometry

__all__ = ["TrackerServices"]


class TrackerServices(Protocol):
    """The tracker as its components see it. ``sub``: the tracked cameras (tracked order:
    index ``k`` is tracked camera ``k``); ``geometry``: their fast projection, triangulation
    and silhouette tests (projection into any camera of the rig, by rig index). The methods
    work on the frame being tracked (its silhouettes, every camera's, as the tracker's
    ``update`` was given them)."""

    sub: Rig
    geometry: RigGeometry

    def predicted_uv(self, k: int, predicted_xyz: np.ndarray) -> np.ndarray:
        """The frame's 3D prediction ``predicted_xyz`` (5, 3) m projected into tracked camera
        ``k``: (5, 2) pixels, computed once a frame (until :meth:`forget_predicted_uv`)."""
        ...

    def forget_predicted_uv(self) -> None:
        """The prediction changed (features relabelled): :meth:`predicted_uv` projects it again."""
        ...

    def silhouette_box(self, mask: np.ndarray):
        """(x0, y0, x1, y1) bounding box (exclusive ends) of ``mask``, one of this frame's
        silhouettes (H, W) bool, or None when it is empty; computed once a frame per mask."""
        ...

    def triangulate_and_check(self, uv: np.ndarray, silhouettes: bool = True):
        """Triangulate observations ``uv`` (C_tracked, N, 2) pixels (NaN where not seen):
        positions (N, 3) m (NaN with fewer than two views), reprojection errors (C_tracked, N)
        pixels (NaN where not triangulated or not seen) and, with ``silhouettes``, in how many
        of the rig's cameras each position falls outside this frame's silhouette (N,) int
        (else None)."""
        ...

    def check_candidates(self, uv: np.ndarray):
        """Re-detection candidates ``uv`` (C_tracked, N, 2) pixels: triangulated (N, 3) m, the
        worst reprojection error over the views (N,) pixels (-inf where not triangulated),
        silhouette misses (N,) int."""
        ...
