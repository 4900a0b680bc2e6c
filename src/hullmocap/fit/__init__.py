"""Fitting the two-layer skeleton to each frame's hull and features (paper section 7;
docs/fitting.md).

- ``fitter``: :class:`SkeletonFitter` (torso, layer 1, the layer-2 rho search), its settings
  :class:`FitConfig` and state :class:`FitState`, one frame's :class:`FrameFit`
- ``hull_feet``, ``geodesic``: the tracked feet checked against the hull
- ``smoothing``: the One Euro filter of the features
- ``flags``: the per-frame flags of joints.npz
- ``model_floor``: what the model's own constraints cost, apart from any estimation
"""

from .fitter import FitConfig, FitState, FrameFit, SkeletonFitter, fit_sequence, stack_fits

__all__ = ["SkeletonFitter", "FitConfig", "FitState", "FrameFit", "fit_sequence", "stack_fits"]
