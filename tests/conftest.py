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
