"""Silhouettes: background subtraction with shadow removal (paper section 5; docs/hull.md).

- ``model``: the per-pixel background model, :func:`fit_rig` one per camera,
  :func:`segment_frame` a frame's masks
"""

from .model import BackgroundModel, SilhouetteConfig, fit_rig, segment_frame

__all__ = ["BackgroundModel", "SilhouetteConfig", "fit_rig", "segment_frame"]
