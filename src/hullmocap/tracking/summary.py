"""What the trackers' troubles over a run were, in words a user can act on: which feature was
re-found or only predicted, how often, in which stretch of the capture, and how many frames
that flags (``FLAG_REINITIALIZED``, ``FLAG_FEATURE_MISSING`` in joints.npz; docs/formats.md
section 14). The run prints and records these as warnings (run.json, the report)."""

from __future__ import annotations

import numpy as np

from hullmocap.skeleton.joints import FEATURE_NAMES

__all__ = ["tracking_warnings"]

_SPOKEN = {"head": "head", "l_hand": "left hand", "r_hand": "right hand", "l_foot": "left foot",
           "r_foot": "right foot"}


def tracking_warnings(reinitialized: np.ndarray, predicted: np.ndarray, frames: np.ndarray) -> list[str]:
    """Warnings from the per-frame flags of a run's features: ``reinitialized`` and
    ``predicted`` (F, 5) bool (features.npz; FEATURE_NAMES order), ``frames`` (F,) capture
    frame indices. One line per feature that was re-found or predicted, then one that counts
    the frames affected; none when tracking went without trouble."""
    reinitialized = np.asarray(reinitialized, bool)
    predicted = np.asarray(predicted, bool)
    frames = np.asarray(frames, int)
    if reinitialized.shape != predicted.shape or reinitialized.shape != (len(frames), len(FEATURE_NAMES)):
        raise ValueError(f"tracking_warnings: reinitialized {reinitialized.shape} and predicted "
                         f"{predicted.shape}, expected ({len(frames)}, {len(FEATURE_NAMES)})")
    out = []
    for i, name in enumerate(FEATURE_NAMES):
        parts = []
        n = int(reinitialized[:, i].sum())
        if n:
            a, b = _busiest(reinitialized[:, i], frames)
            parts.append(f"re-found {n} times (most in {_span(a, b)})")
        p = int(predicted[:, i].sum())
        if p:
            a, b = _longest_run(predicted[:, i], frames)
            parts.append(f"only predicted (seen by fewer than two cameras) in {p} frames "
                         f"(the longest stretch {_span(a, b)})")
        if parts:
            out.append(f"tracking: the {_SPOKEN[name]} " + " and ".join(parts))
    affected = int((reinitialized | predicted).any(axis=1).sum())
    if affected:
        out.append(f"tracking: {affected} of {len(frames)} frames have a feature re-found or only "
                   "predicted (flagged in joints.npz; their joints may be off)")
    return out


def _span(a: int, b: int) -> str:
    return f"frame {a}" if a == b else f"frames {a}-{b}"


def _longest_run(flags: np.ndarray, frames: np.ndarray) -> tuple[int, int]:
    """The first and last capture frame of the longest run of ``flags``."""
    edges = np.diff(np.r_[0, flags.astype(int), 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    k = int(np.argmax(ends - starts))
    return int(frames[starts[k]]), int(frames[ends[k] - 1])


def _busiest(flags: np.ndarray, frames: np.ndarray, window: int = 30) -> tuple[int, int]:
    """The capture frames (first, last flagged) of the ``window``-frame stretch holding the
    most ``flags``."""
    counts = np.convolve(flags.astype(int), np.ones(window, int), "full")[window - 1:]
    start = int(np.argmax(counts))
    hit = np.flatnonzero(flags[start:start + window]) + start
    return int(frames[hit[0]]), int(frames[hit[-1]])
