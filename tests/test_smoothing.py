"""The One Euro filter (hullmocap.fit.smoothing): smooths a still point, follows a moving one with
little lag, restarts after a gap."""

from __future__ import annotations

import numpy as np
import pytest

from hullmocap.fit.smoothing import OneEuroFilter


def run(points, **kw):
    f = OneEuroFilter(30.0, kw.pop("min_cutoff", 8.0), kw.pop("beta", 20.0))
    return np.array([f.filter(p) for p in points])


def test_noise_on_a_still_point_is_smoothed():
    rng = np.random.default_rng(0)
    noisy = 0.005 * rng.standard_normal((300, 2, 3)) + np.array([0.1, 0.2, 1.0])
    out = run(noisy)

    def shake(x):                                               # mean acceleration
        return np.linalg.norm(x[2:] - 2 * x[1:-1] + x[:-2], axis=-1)[50:].mean()
    assert shake(out) < 0.6 * shake(noisy)                      # measured 0.53
    assert out[50:].std(axis=0).max() < 0.85 * noisy[50:].std(axis=0).min()
    assert np.allclose(out[50:].mean(axis=0), noisy[50:].mean(axis=0), atol=0.002)


def test_a_fast_point_lags_little():
    t = np.arange(60) / 30.0
    moving = np.zeros((60, 1, 3))
    moving[:, 0, 0] = 1.5 * t                                   # 1.5 m/s
    out = run(moving)
    lag = moving[20:, 0, 0] - out[20:, 0, 0]
    assert lag.max() < 0.01                                     # under 1 cm behind
    slow = run(moving, beta=0.0)                                # the same cutoff without the speed term
    assert (moving[20:, 0, 0] - slow[20:, 0, 0]).max() > 3 * lag.max()


def test_a_gap_restarts_the_point():
    pts = np.zeros((5, 2, 3))
    pts[2, 1] = np.nan
    pts[3:, 1] = 1.0                                            # back somewhere else
    out = run(pts)
    assert np.isnan(out[2, 1]).all() and np.allclose(out[3, 1], 1.0)
    assert np.allclose(out[:, 0], 0.0)


@pytest.mark.parametrize("kw", [dict(rate=0), dict(min_cutoff=-1.0), dict(beta=float("nan"))])
def test_bad_settings(kw):
    args = dict(rate=30.0, min_cutoff=1.0, beta=0.0) | kw
    with pytest.raises(ValueError, match="OneEuroFilter"):
        OneEuroFilter(**args)
