"""Measuring a run: scores against a synthetic capture's truth, and timings.

- ``evaluate``: ``hullmocap eval``, a results folder against ``truth/`` (docs/run.md)
- ``truth``: :class:`CaptureTruth`, a capture's ``truth/`` folder read (docs/formats.md section 7)
- ``bench``: ``hullmocap bench``, every stage timed against baselines
"""

from .evaluate import evaluate_results
from .truth import CaptureTruth

__all__ = ["evaluate_results", "CaptureTruth"]
