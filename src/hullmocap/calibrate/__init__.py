"""Camera calibration from boards (docs/calibration.md).

- ``boards``: board strings, object points, detection (chessboard, ChArUco)
- ``intrinsics``: one camera's intrinsics from board images or a video
- ``rig``: the whole rig's extrinsics from a board seen by several cameras
- ``bundle``: bundle adjustment of the rig and the board poses
- ``floor_align``: the rig moved onto the floor (Z up, metres)
"""

from .boards import Board, Detection, detect, parse_board
from .floor_align import align_floor_from_board, align_floor_from_cameras
from .intrinsics import IntrinsicsResult, calibrate_intrinsics
from .rig import RigCalibrationError, RigResult, calibrate_rig

__all__ = ["Board", "Detection", "parse_board", "detect", "calibrate_intrinsics",
           "IntrinsicsResult", "calibrate_rig", "RigResult", "RigCalibrationError",
           "align_floor_from_board", "align_floor_from_cameras"]
