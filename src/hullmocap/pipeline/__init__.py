"""The stages composed (docs/run.md).

- ``frame``: :class:`FramePipeline`, every stage fed one frame at a time; :func:`process_frames`
- ``offline``: ``hullmocap run``: a capture folder into a results folder, checkpoints, refit
- ``config``: :class:`RunConfig`, the typed settings of a run (docs/config.md)
"""

from .config import RunConfig
from .frame import FramePipeline, process_frames
from .offline import refit, run_capture

__all__ = ["RunConfig", "FramePipeline", "process_frames", "run_capture", "refit"]
