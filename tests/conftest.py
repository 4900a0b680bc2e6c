"""Fixtures shared by the whole suite: where the real data lives."""

from __future__ import annotations

from pathlib import Path

import pytest

from helpers import shared_path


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


@pytest.fixture(scope="session")
def rendered():
    """``rendered(motion, **config)``: a :class:`~hullmocap.synth.inmemory.RenderedCapture`
    of 10 frames spread over 90, built once per session."""
    cache = {}

    def get(motion: str, frames: int = 90, sample: int = 10, **config):
        from hullmocap.synth.config import SynthConfig
        from hullmocap.synth.inmemory import RenderedCapture

        key = (motion, frames, sample, tuple(sorted(config.items())))
        if key not in cache:
            cache[key] = RenderedCapture(SynthConfig(motion=motion, frames=frames, **config), sample)
        return cache[key]

    return get


@pytest.fixture(scope="session")
def inputs():
    """``inputs(motion, **config)``: :class:`~hullmocap.synth.fitdata.FitInputs` (true features
    and the hulls of the true masks) of 90 frames, 4 cameras with spread viewing axes, built
    once per session."""
    cache = {}

    def get(motion: str, **config):
        from hullmocap.synth.config import SynthConfig
        from hullmocap.synth.fitdata import fit_inputs

        key = (motion, repr(sorted(config.items())))
        if key not in cache:
            cache[key] = fit_inputs(SynthConfig(motion=motion, frames=90, camera_layout="axes", **config))
        return cache[key]
    return get
