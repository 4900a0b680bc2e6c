"""Calibrated cameras: the camera model, ``calibration.toml`` and other tools' calibrations.

- ``model``: :class:`Camera` (OpenCV pinhole with distortion) and :class:`Rig` (project,
  undistort, triangulate, subset, load/dump calibration.toml)
- ``toml_io``: the calibration.toml v1 camera tables (anipose, aniposelib, Pose2Sim)
- ``importers``: OpenCV YAML/XML/JSON and Middlebury calibrations into a :class:`Rig`

Conventions: docs/conventions.md; the file: docs/formats.md, "calibration.toml v1".
"""

from .importers import import_calibration, read_middlebury, read_opencv
from .model import Camera, Rig

__all__ = ["Camera", "Rig", "import_calibration", "read_opencv", "read_middlebury"]
