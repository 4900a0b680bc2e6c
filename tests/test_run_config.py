"""config.toml's settings reach the stages they set: the feet's check against the hull
(``[fit.feet]``), and one default per setting shared by the runner, the per-frame pipeline and
``hullmocap check``."""

from __future__ import annotations

import inspect
from dataclasses import replace

import pytest
import tomllib

from hullmocap.capture.check import check_capture
from hullmocap.fileio import toml_text
from hullmocap.fit.fitter import FitConfig, SkeletonFitter
from hullmocap.fit.hull_feet import HullFeetSettings
from hullmocap.hull.grid import VoxelGrid
from hullmocap.pipeline.config import RunConfig
from hullmocap.pipeline.frame import FramePipeline, process_frames
from hullmocap.skeleton.body import BodyDims


def test_fit_feet_table_round_trips_and_reaches_the_fitter():
    config = RunConfig(fit=replace(FitConfig(), feet={"slab": 0.3, "coast": 5}))
    text = toml_text(config.to_toml_dict())
    assert "[fit.feet]" in text and "slab = 0.3" in text
    again = RunConfig.from_toml_dict(tomllib.loads(text))
    assert again.fit.feet == HullFeetSettings(slab=0.3, coast=5)
    dims = BodyDims()
    grid = VoxelGrid.from_bounds((-1, -1, 0), (1, 1, 2), 32)
    fitter = SkeletonFitter(dims, grid, again.fit)
    assert fitter._feet.settings.coast == 5
    assert fitter._feet.slab_m == pytest.approx(0.3 * dims.height)
    # paper mode has no feet check: the table is kept but nothing uses it
    assert SkeletonFitter(dims, grid, replace(again.fit, mode="paper", feet_from_hull=None))._feet is None


@pytest.mark.parametrize("table, message", [
    ({"slabb": 0.2}, "[fit.feet] has unknown keys ['slabb']"),
    ({"slab": -1}, "fit feet slab: expected a number in [0.01, 1.0], got -1"),
    ({"coast": 1.5}, "fit feet coast: expected an integer in [0, 1000], got 1.5"),
    ({"turn_on": True}, "fit feet turn_on"),
])
def test_bad_fit_feet_settings_are_refused_naming_the_key(table, message):
    with pytest.raises(ValueError) as err:
        RunConfig.from_toml_dict({"fit": {"feet": table}}, source="my.toml")
    assert "my.toml" in str(err.value) and message in str(err.value)


def test_tracking_init_table_round_trips_and_is_validated():
    from hullmocap.tracking.config import InitPoseConfig, TrackingConfig

    config = RunConfig(tracking=TrackingConfig(init={"hold_frames": 5, "legs_apart": 0.3}))
    text = toml_text(config.to_toml_dict())
    assert "[tracking.init]" in text and "hold_frames = 5" in text
    again = RunConfig.from_toml_dict(tomllib.loads(text))
    assert again.tracking.init == InitPoseConfig(hold_frames=5, legs_apart=0.3)
    for table, message in [({"hold_frame": 2}, "[tracking.init] has unknown keys ['hold_frame']"),
                           ({"hold_frames": 0}, "init hold_frames: expected an integer >= 1"),
                           ({"legs_apart": 1.5}, "init legs_apart: expected a share of the height")]:
        with pytest.raises(ValueError) as err:
            RunConfig.from_toml_dict({"tracking": {"init": table}}, source="my.toml")
        assert "my.toml" in str(err.value) and message in str(err.value), str(err.value)


def test_one_default_per_setting():
    """The per-frame pipeline, process_frames, hullmocap check and RunConfig agree on every
    default they share."""
    run = RunConfig()
    pipe = inspect.signature(FramePipeline.__init__).parameters
    frames = inspect.signature(process_frames).parameters
    for name in ("hull_groups", "body_frames"):
        assert pipe[name].default == frames[name].default == getattr(run, name), name
    check = inspect.signature(check_capture).parameters
    assert check["init_search"].default is None and check["background_frames"].default is None
