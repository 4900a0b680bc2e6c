"""A synthetic capture rendered into memory (no files): for tests and benchmarks of the
per-frame stages, which need images and their truth but no capture folder."""

from __future__ import annotations

import numpy as np

from .config import SynthConfig
from .generate import build_scene, illumination_gain
from .render import VISIBLE_FRACTION, Renderer


class RenderedCapture:
    """``sample`` frames spread over the motion of ``config``, every camera, with their truth.

    Attributes: ``config``, ``scene``, ``rig``, ``backgrounds`` (per camera (N, H, W, 3) uint8),
    ``frame_indices`` (S,), and per sampled frame lists over cameras: ``images`` (H, W, 3)
    uint8, ``masks`` and ``shadows`` (H, W) bool; ``visible`` (S, C, 5) bool: each feature is
    at least half in view (as truth/features.npz's ``visible``).
    """

    def __init__(self, config: SynthConfig, sample: int = 10):
        self.config = config
        self.scene = build_scene(config)
        self.rig = self.scene.rig
        renderer = Renderer(self.rig, self.scene.room, config.seed, config.noise_sigma,
                            config.blur_sigma_px)
        per_frame = [renderer.render_background(i) for i in range(config.background_frames)]
        self.backgrounds = [np.stack(b) for b in zip(*per_frame)]
        F = len(self.scene.motion)
        self.frame_indices = np.unique(np.linspace(0, F - 1, sample).astype(int))
        self.images, self.masks, self.shadows, visible = [], [], [], []
        for f in self.frame_indices:
            cams = renderer.render(self.scene.primitives(int(f)), int(f), gain=illumination_gain(config, int(f)))
            self.images.append([c.image for c in cams])
            self.masks.append([c.mask for c in cams])
            self.shadows.append([c.shadow for c in cams])
            visible.append([c.visible_fraction >= VISIBLE_FRACTION for c in cams])
        self.visible = np.array(visible, bool)
