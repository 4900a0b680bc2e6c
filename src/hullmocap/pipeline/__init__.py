"""The stages composed (docs/run.md).

- ``frame``: :class:`FramePipeline`, every stage fed one frame at a time; :func:`process_frames`
- ``offline``: ``hullmocap run``: a capture folder into a results folder, checkpoints, refit
- ``config``: :class:`RunConfig`, the typed settings of a run (docs/config.md)
- ``checkpoint``: the checkpoints of ``hullmocap run --resume``, every stage's state as TOML
  and npz (docs/formats.md section 15); :class:`CheckpointError`, one that cannot be resumed
"""

from .checkpoint import CheckpointError
from .config import RunConfig
from .frame import FramePipeline, process_frames
from .offline import refit, run_capture

__all__ = ["RunConfig", "FramePipeline", "process_frames", "run_capture", "refit",
           "CheckpointError"]
