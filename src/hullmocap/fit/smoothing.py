"""Online smoothing of tracked 3D points that adds little lag: the One Euro filter (Casiez,
Roussel and Vogel, "1 Euro Filter: A Simple Speed-based Low-pass Filter for Noisy Input in
Interactive Systems", CHI 2012), used by the fit improvement ``smooth_features``.

A first-order low-pass filter whose cutoff rises with the point's speed: at rest (a hand held
still, a planted foot) the cutoff is ``min_cutoff`` Hz and the tracker's pixel noise is
smoothed away; moving, the cutoff is ``min_cutoff + beta * speed`` (speed in m/s, itself
low-passed at ``d_cutoff`` Hz), so a fast hand is followed with little lag. It is causal (it
sees only past frames), so it works live.

Written by hand (30 lines): the filter is a recurrence on each point's last state, and the PyPI
implementations filter one scalar per call.
"""

from __future__ import annotations

import math

import numpy as np


def _alpha(cutoff, rate: float):
    """Smoothing factor of a first-order low-pass at ``cutoff`` Hz (scalar or array) sampled
    at ``rate`` Hz."""
    tau = 1.0 / (2.0 * math.pi * np.asarray(cutoff, float))
    return 1.0 / (1.0 + tau * rate)


class OneEuroFilter:
    """One Euro filter of N points (N, 3) in metres, frame by frame at ``rate`` Hz.

    ``filter(points)`` returns the filtered points; a point that is NaN passes through as NaN
    and restarts its filter when it comes back (no state is carried across a gap)."""

    def __init__(self, rate: float, min_cutoff: float, beta: float, d_cutoff: float = 1.0):
        for name, v in (("rate", rate), ("min_cutoff", min_cutoff), ("d_cutoff", d_cutoff)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"OneEuroFilter {name}: expected a positive number, got {v!r}")
        if not (math.isfinite(beta) and beta >= 0):
            raise ValueError(f"OneEuroFilter beta: expected a number >= 0, got {beta!r}")
        self.rate, self.min_cutoff, self.beta, self.d_cutoff = float(rate), float(min_cutoff), float(beta), float(d_cutoff)
        self.value: np.ndarray | None = None     # (N, 3) last filtered points
        self.speed: np.ndarray | None = None     # (N, 3) their low-passed velocity, m/s

    def checkpoint_state(self) -> dict:
        """What the filter carries: ``value``, ``speed`` (N, 3) (None before the first frame)."""
        return {"value": self.value, "speed": self.speed}

    def load_checkpoint_state(self, state: dict) -> None:
        self.value, self.speed = state["value"], state["speed"]

    def filter(self, points: np.ndarray) -> np.ndarray:
        x = np.asarray(points, float)
        if self.value is None or self.value.shape != x.shape:
            self.value, self.speed = x.copy(), np.zeros_like(x)
            return x.copy()
        known = np.isfinite(x).all(axis=-1) & np.isfinite(self.value).all(axis=-1)
        a_d = _alpha(self.d_cutoff, self.rate)
        speed = a_d * (x - self.value) * self.rate + (1.0 - a_d) * self.speed
        cutoff = self.min_cutoff + self.beta * np.linalg.norm(speed, axis=-1, keepdims=True)
        a = _alpha(cutoff, self.rate)
        smoothed = a * x + (1.0 - a) * self.value
        out = np.where(known[:, None], smoothed, x)
        self.speed = np.where(known[:, None], speed, 0.0)
        self.value = out.copy()
        return out
