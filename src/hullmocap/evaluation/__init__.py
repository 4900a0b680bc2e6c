"""Measuring a run: scores against a synthetic capture's truth, and timings.

- ``evaluate``: ``hullmocap eval``, a results folder against ``truth/`` (docs/run.md)
- ``bench``: ``hullmocap bench``, every stage timed against baselines
"""

from .evaluate import evaluate_results

__all__ = ["evaluate_results"]
