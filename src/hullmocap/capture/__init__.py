"""Capture folders (docs/formats.md): the calibrated cameras, their videos or image folders
and the empty scene; checking one before a run; synchronizing unsynchronized cameras.

- ``folder``: :class:`Capture`, a capture folder opened and validated
- ``sources``: frame sources, a video file or a numbered image folder
- ``check``: ``hullmocap check``, every check of a capture folder
- ``sync``: frame offsets from the silhouettes' motion (docs/sync.md)
"""

from .check import Finding, check_capture, format_findings
from .folder import Capture, CaptureConfig
from .sources import open_source
from .sync import SyncConfig, SyncResult, estimate_offsets

__all__ = ["Capture", "CaptureConfig", "open_source", "check_capture", "format_findings",
           "Finding", "estimate_offsets", "SyncConfig", "SyncResult"]
