"""Head, hands and feet through a whole capture: initialization (GVD) in the init frame, then
the trackers frame by frame. The composition the offline runner, the live runner and the tests
share; per-frame work stays in :mod:`hullmocap.gvd` and :mod:`hullmocap.tracking`."""

from __future__ import annotations

import numpy as np

from .camera import Rig
from .gvd import decompose, front_facing, person_left_in_image
from .tracking import FeatureTracker, FrameFeatures, TrackingConfig


def start_tracking(rig: Rig, front: tuple[str, str], volume_centre, images, masks,
                   config: TrackingConfig | None = None) -> FeatureTracker:
    """Decompose the front pair's init-frame silhouettes and start the trackers.

    ``images``/``masks``: the init frame, one per camera of ``rig``; ``front``: the front pair's
    names; ``volume_centre`` (3,): where the person stands, facing the front pair.
    Raises :class:`hullmocap.gvd.NotInitPose` naming the camera when the frame is not the pose.
    """
    front_idx = [rig.index(n) for n in front]
    facing = front_facing(rig, front, volume_centre)
    decs = []
    for c in front_idx:
        left = person_left_in_image(rig[c], volume_centre, facing)
        decs.append(decompose(masks[c], left, name=f"the silhouette of {rig[c].name}"))
    return FeatureTracker.start(rig, front_idx, images, masks, decs, config)


def track_sequence(tracker: FeatureTracker, frames) -> list[FrameFeatures]:
    """Run ``tracker`` over ``frames``, an iterable of (images, masks) per frame."""
    return [tracker.update(images, masks) for images, masks in frames]


def stack(results: list[FrameFeatures]) -> dict[str, np.ndarray]:
    """Per-frame results as arrays: ``xyz`` (F, 5, 3), ``uv`` (C, F, 5, 2), ``confidence``
    (F, 5), ``reinitialized`` (F, 5), ``predicted`` (F, 5) (the features.npz layout)."""
    return {"xyz": np.stack([r.xyz for r in results]),
            "uv": np.stack([r.uv for r in results], axis=1),
            "confidence": np.stack([r.confidence for r in results]),
            "reinitialized": np.stack([r.reinitialized for r in results]),
            "predicted": np.stack([r.predicted for r in results])}
