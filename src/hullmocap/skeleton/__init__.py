"""The skeleton model and the body it stands for (paper section 7; docs/fitting.md).

- ``joints``: names and orders shared by every stage (15 joints, 5 features, limbs)
- ``model``: the two-layer skeleton's geometry (limbs, elbow circle, cylinder samples)
- ``sample_counts``: the compiled count of a limb's samples in occupied voxels
- ``two_layer``: the paper's layer 1 as joint frames, and back to the joints
- ``standard``: the animation skeleton of ``motion.bvh``
- ``body``: :class:`BodyDims` and ``body.toml``
- ``body_estimate``, ``body_measure``: the body from the initialization frames
- ``anthropometry``: plausible bodies (segment shares of the height, usual and physical)
"""

from .body import BodyDims
from .body_estimate import estimate_body
from .joints import FEATURE_NAMES, JOINT_NAMES, LIMB_NAMES
from .two_layer import TwoLayerPose

__all__ = ["BodyDims", "estimate_body", "JOINT_NAMES", "FEATURE_NAMES", "LIMB_NAMES",
           "TwoLayerPose"]
