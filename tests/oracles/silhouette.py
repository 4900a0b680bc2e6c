"""Oracle of :meth:`hullmocap.silhouette.model.BackgroundModel.classify`: the per-pixel
classification written with numpy in float64, term by term as in the module's docstring."""

from __future__ import annotations

import numpy as np

from hullmocap.silhouette.model import BACKGROUND, FOREGROUND, HIGHLIGHT, SHADOW, BackgroundModel


def classify_slow(model: BackgroundModel, img: np.ndarray) -> np.ndarray:
    """The classes (H, W) uint8 of ``img`` (H, W, 3) uint8 under ``model``: what
    ``model.classify(img)`` computes (float32 and compiled), in float64 with numpy; the two
    may differ only where a pixel lies exactly at a threshold."""
    c = model.config
    I = img.astype(np.float64)
    mu = np.minimum(model.mean.astype(np.float64) * model.gain(img).astype(np.float64), 255.0)
    s = model.sigma.astype(np.float64)
    d2 = np.sum(((I - mu) / s) ** 2, axis=2)
    alpha = np.sum(I * mu / s**2, axis=2) / np.sum(mu**2 / s**2, axis=2)
    cd2 = np.sum(((I - alpha[..., None] * mu) / np.minimum(s, c.shadow_sigma_max)) ** 2, axis=2)
    out = np.full(d2.shape, FOREGROUND, np.uint8)
    small = cd2 <= c.shadow_cd**2
    out[small & (alpha >= c.shadow_alpha_min) & (alpha < 1)] = SHADOW
    out[small & (alpha >= 1) & (alpha <= c.highlight_alpha_max)] = HIGHLIGHT
    out[d2 <= c.background_d2] = BACKGROUND
    return out
