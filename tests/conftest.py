"""Fixtures shared by the whole suite: where the real data lives."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

#: ../shared/data beside the repository (HULLMOCAP_SHARED_DATA overrides it)
SHARED_DATA = Path(os.environ.get("HULLMOCAP_SHARED_DATA",
                                  Path(__file__).resolve().parents[2] / "shared" / "data"))


def shared_path(*parts: str) -> Path:
    """A path under the shared data; skip where absent (a user's fresh clone), but fail when
    ``CI=true`` (CI has the data, so a wrong path must not turn into a green run)."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        msg = (f"shared data not found at {path} (set HULLMOCAP_SHARED_DATA to the folder "
               "holding bvh/, middlebury_dino/, opencv_chessboards/)")
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return path


@pytest.fixture(scope="session")
def bvh_dir() -> Path:
    """The shared folder of real BVH files."""
    return shared_path("bvh")


@pytest.fixture(scope="session")
def bvh_files(bvh_dir) -> list[Path]:
    files = sorted(bvh_dir.glob("*.bvh"))
    if len(files) != 4:
        pytest.fail(f"expected the 4 shared BVH files in {bvh_dir}, found {len(files)}")
    return files


class RenderedMotion:
    """Frames of a synthetic capture rendered in memory (no files): what the per-frame stages
    see and what they should find."""

    def __init__(self, motion: str, frames: int = 90, sample: int = 10, **config):
        import numpy as np

        from hullmocap.synth.config import SynthConfig
        from hullmocap.synth.generate import build_scene
        from hullmocap.synth.render import Renderer

        self.config = SynthConfig(motion=motion, frames=frames, **config)
        self.scene = build_scene(self.config)
        self.rig = self.scene.rig
        renderer = Renderer(self.rig, self.scene.room, self.config.seed, self.config.noise_sigma,
                            self.config.blur_sigma_px)
        self.backgrounds = [np.stack(b) for b in zip(*(renderer.render_background(i)
                                                        for i in range(self.config.background_frames)))]
        F = len(self.scene.motion)
        self.frame_indices = np.unique(np.linspace(0, F - 1, sample).astype(int))
        self.images, self.masks, self.shadows = [], [], []
        for f in self.frame_indices:
            cams = renderer.render(self.scene.primitives(int(f)), int(f))
            self.images.append([c.image for c in cams])
            self.masks.append([c.mask for c in cams])
            self.shadows.append([c.shadow for c in cams])


@pytest.fixture(scope="session")
def rendered():
    """``rendered(motion, **config)``: a :class:`RenderedMotion`, built once per session."""
    cache = {}

    def get(motion: str, **config):
        key = (motion, tuple(sorted(config.items())))
        if key not in cache:
            cache[key] = RenderedMotion(motion, **config)
        return cache[key]

    return get
