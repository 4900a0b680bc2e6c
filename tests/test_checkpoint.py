"""The checkpoint files' value layout (hullmocap.fileio, hullmocap.pipeline.checkpoint; docs/formats.md
section 15): a round trip through TOML and npz keeps every value and its type, with no
pickle; a stage with an attribute its checkpoint does not place is refused."""

from __future__ import annotations

import numpy as np
import pytest

from hullmocap.fileio import check_state_fields as check_fields
from hullmocap.fileio import decode_state_value as decode
from hullmocap.fileio import encode_state_value as encode
from hullmocap.fileio import load_npz, npz_bytes, read_toml, write_toml


def _same(a, b):
    assert type(a) is type(b), (a, b)
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert a.tobytes() == b.tobytes()
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    elif isinstance(a, dict):
        assert list(a) == list(b)
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, float) and np.isnan(a):
        assert np.array(a).tobytes() == np.array(b).tobytes()
    else:
        assert a == b


def test_values_round_trip_with_their_types(tmp_path):
    value = {"ints": [1, -2 ** 63, np.int64(7), np.int32(-3)], "floats": (0.1, -0.0, float("inf"),
             float("nan"), np.float64(1 / 3), np.float32(2.5)), "flags": [True, np.bool_(False)],
             "none": None, "text": "left hand", "arrays": [np.arange(6.0).reshape(2, 3),
             np.zeros((0, 3), np.float32), np.array([True, False]), np.full(2, np.nan)],
             "by_camera": {0: (np.ones(2), 3), 2: []}, "nested": {"a": {"b": [(1, None)]}}}
    arrays: dict = {}
    layout = {"state": {"value": encode(value, arrays, "state.value")}}
    write_toml(tmp_path / "c.toml", layout)
    (tmp_path / "c.npz").write_bytes(npz_bytes(arrays))
    back = decode(read_toml(tmp_path / "c.toml")["state"]["value"], load_npz(tmp_path / "c.npz"))
    _same(value, back)


def test_objects_are_refused_naming_the_place():
    class Thing:
        pass

    with pytest.raises(TypeError, match="tracker.x.1"):
        encode({"x": [1, Thing()]}, {}, "tracker")
    with pytest.raises(TypeError, match="objects"):
        encode(np.array([Thing()]), {}, "a")


def test_an_attribute_without_a_place_in_the_checkpoint_is_refused():
    class Stage:
        pass

    s = Stage()
    s.kept, s.cache = 1, 2
    check_fields(s, ("kept",), ("cache",))
    s.new = 3
    with pytest.raises(RuntimeError, match=r"\['new'\]"):
        check_fields(s, ("kept",), ("cache",))


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    from hullmocap.capture.folder import Capture
    from hullmocap.pipeline.offline import capture_grid
    from hullmocap.synth.config import SynthConfig
    from hullmocap.synth.generate import generate_capture

    path = tmp_path_factory.mktemp("captures") / "wave"
    generate_capture(path, SynthConfig(motion="wave", frames=30, camera_layout="axes"))
    with Capture.open(path) as cap:
        images = [im for _, im in cap.frames()]
        backgrounds = [cap.background_frames(c, 10) for c in cap.camera_names]
        return cap.rig, backgrounds, capture_grid(cap), cap.front_cameras, cap.fps, images


@pytest.mark.parametrize("tracking_mode, fit_mode, backend, at", [
    ("all", "paper", "reference", 12),      # every camera tracked, no hull feet or filter
    ("paper", "improved", "camshift", 3),   # while the body frames are held: no fitter yet
])
def test_a_pipeline_continues_from_its_checkpoint_state_to_the_same_results(
        frames, tmp_path, tracking_mode, fit_mode, backend, at):
    """A FramePipeline written through the checkpoint's files (TOML and npz) after ``at``
    frames and built again continues to the same fits and features, bit for bit, as one that
    was not interrupted."""
    from dataclasses import fields

    from hullmocap.fit.fitter import FitConfig
    from hullmocap.pipeline.frame import FramePipeline
    from hullmocap.tracking.config import TrackingConfig

    rig, backgrounds, grid, front, fps, images = frames
    kw = dict(fit=FitConfig(mode=fit_mode), tracking=TrackingConfig(mode=tracking_mode),
              hull_groups="pairs", fps=fps)
    whole = FramePipeline(rig, backgrounds, grid, front, tracker_backend=backend, **kw)
    part = FramePipeline(rig, backgrounds, grid, front, tracker_backend=backend, **kw)
    for im in images:
        whole.push(im)
    for im in images[:at]:
        part.push(im)
    arrays: dict = {}
    layout = {k: {a: encode(v, arrays, f"{k}.{a}") for a, v in s.items()}
              for k, s in part.checkpoint_state().items()}
    write_toml(tmp_path / "c.toml", layout)
    (tmp_path / "c.npz").write_bytes(npz_bytes(arrays))
    loaded = load_npz(tmp_path / "c.npz")
    state = {k: {a: decode(v, loaded) for a, v in s.items()} for k, s in read_toml(tmp_path / "c.toml").items()}
    resumed = FramePipeline.from_checkpoint_state(state, rig, grid, front, **kw)
    assert type(resumed.tracker) is type(part.tracker) and (resumed.fitter is None) == (at <= 5)
    resumed.fits, resumed.features, resumed.hull_voxels = part.fits, part.features, part.hull_voxels
    for im in images[at:]:
        resumed.push(im)
    a, b = whole.finish(), resumed.finish()
    assert a.hull_voxels == b.hull_voxels and a.dims == b.dims
    for x, y in zip(a.features + a.fits, b.features + b.fits):
        for f in fields(x):
            _same(getattr(x, f.name), getattr(y, f.name))
