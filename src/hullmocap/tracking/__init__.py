"""Feature tracking: the head, hands and feet found in the initialization pose and followed
from frame to frame by colour (CamShift) in the tracked cameras, triangulated to 3D.

Modules, in the order a frame meets them:

- :mod:`~hullmocap.tracking.config`: :class:`TrackingConfig`, every setting of the stage, and
  :class:`InitPoseConfig`, what counts as the initialization pose.
- :mod:`~hullmocap.tracking.gvd`: the init pose's silhouette decomposed into the five
  feature regions (Generalized Voronoi Diagram), and the init-pose checks.
- :mod:`~hullmocap.tracking.start`: :func:`start_tracking` (the trackers from the init frame,
  of a chosen backend), :class:`InitPoseRecovery` (restart where the pose recurs),
  :func:`track_sequence`, :func:`stack`.
- :mod:`~hullmocap.tracking.tracker`: :class:`FeatureTracker`, the per-frame tracking, and
  :class:`FrameFeatures`, one frame's result; its components, each made with the tracker's
  state, its configuration and the tracker's services and held by the tracker:
  :mod:`~hullmocap.tracking.identity` (identity checks), :mod:`~hullmocap.tracking.redetect`
  (re-detection of lost features), :mod:`~hullmocap.tracking.audit` (the skin audit).
- :mod:`~hullmocap.tracking.state`: :class:`Track`, one camera's tracker of one feature, and
  :class:`~hullmocap.tracking.state.TrackerState`, all the tracker carries from frame to frame.
- :mod:`~hullmocap.tracking.services`: what the components ask of the tracker
  (:class:`~hullmocap.tracking.services.TrackerServices`).
- :mod:`~hullmocap.tracking.camshift`, :mod:`~hullmocap.tracking.geometry`: the numba
  kernels (HSV, back-projection, CamShift; projection, triangulation, silhouette test).
- :mod:`~hullmocap.tracking.common`: constants and helpers the tracker's modules share.
- :mod:`~hullmocap.tracking.reference`: :class:`ReferenceTracker`, the straightforward
  per-frame code (the tests' oracle, the benchmark's baseline).
- :mod:`~hullmocap.tracking.backends`: the tracker implementations by name
  (:data:`BACKENDS`: ``"camshift"``, ``"reference"``).
- :mod:`~hullmocap.tracking.summary`: a run's tracking troubles as warnings
  (:func:`~hullmocap.tracking.summary.tracking_warnings`).
"""

from .backends import BACKENDS, backend_name, tracker_backend
from .config import InitPoseConfig, TrackingConfig
from .gvd import (
    Decomposition,
    FeatureRegion,
    NotInitPose,
    check_init_pose,
    decompose,
    front_facing,
    person_left_in_image,
)
from .reference import ReferenceTracker
from .start import InitPoseRecovery, stack, start_tracking, track_sequence
from .state import Track
from .tracker import PAIRS, FeatureTracker, FrameFeatures, skin_histogram

__all__ = ["BACKENDS", "PAIRS", "Decomposition", "FeatureRegion", "FeatureTracker", "FrameFeatures",
           "InitPoseConfig", "InitPoseRecovery", "NotInitPose", "ReferenceTracker", "Track",
           "TrackingConfig",
           "backend_name", "check_init_pose", "decompose", "front_facing", "person_left_in_image",
           "skin_histogram", "stack", "start_tracking", "track_sequence", "tracker_backend"]
