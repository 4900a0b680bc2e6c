"""Helpers shared by several test modules (the tests import this module, never each other):
where the shared data lives, optional test dependencies, BVH axes and Blender's importer, and
the tracking and end-to-end runs on synthetic captures."""

from __future__ import annotations

import importlib.util
import os
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hullmocap.export.bvh import BVH_FROM_WORLD
from hullmocap.skeleton import standard as ss

# -- the shared data ---------------------------------------------------------------------------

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


def required(module: str) -> None:
    """Skip where the optional test dependency ``module`` is not installed, but fail when
    ``CI=true`` (CI installs it, so a broken install must not turn into a green run)."""
    if importlib.util.find_spec(module) is None:
        spec = '"bpy==4.2.*"' if module == "bpy" else module
        msg = f"{module} is not installed (a test dependency: pip install {spec})"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)


# -- motion.bvh read back ----------------------------------------------------------------------

#: the BVH skeleton's end sites (head, hands, feet), in its order
ENDS = [n for n, _ in ss.END_SITES]


def world_from_bvh(bvh_points) -> np.ndarray:
    """BVH axes (Y up) back to the world (Z up)."""
    return np.asarray(bvh_points) @ BVH_FROM_WORLD


#: imports a BVH file into Blender (``python -c BLENDER_SCRIPT path frames names tails``, the
#: last three as JSON) and prints ``RESULT`` and the bones' heads and tails in those frames
BLENDER_SCRIPT = textwrap.dedent("""
    import json, sys
    import bpy
    path, frames, names, tails = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3]), json.loads(sys.argv[4])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.import_anim.bvh(filepath=path) == {"FINISHED"}
    arm = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"][0]
    out = {"version": bpy.app.version_string, "heads": [], "tails": []}
    for f in frames:
        bpy.context.scene.frame_set(1 + f)        # the importer keys BVH frame f at 1 + f
        out["heads"].append([list(arm.matrix_world @ arm.pose.bones[n].head) for n in names])
        out["tails"].append([list(arm.matrix_world @ arm.pose.bones[n].tail) for n in tails])
    print("RESULT " + json.dumps(out))
""")


# -- synthetic captures through the stages -----------------------------------------------------

#: the captures of the tracking and end-to-end tests: 4 cameras, 320x240
SIZE = dict(size=(320, 240), cameras=4)


def centre_of(rec) -> np.ndarray:
    """The centre (3,) of a rendered capture's volume."""
    return (np.array(rec.config.volume_min) + np.array(rec.config.volume_max)) / 2


def silhouettes(rec) -> list:
    """Per frame, the masks of every camera from the background model."""
    from hullmocap.silhouette.model import fit_rig, segment_frame

    models = fit_rig(rec.rig, rec.backgrounds)
    return [segment_frame(models, images) for images in rec.images]


def track_capture(rec, mode="paper"):
    """(stacked tracking output, 2D errors (C, F, 5) px in the tracked cameras, 3D errors
    (F, 5) m) of the trackers started on frame 0 of ``rec`` and run over the rest, with the
    init-pose recovery, against the true features."""
    from hullmocap.skeleton.joints import FEATURE_JOINTS
    from hullmocap.tracking.start import InitPoseRecovery, stack, start_tracking, track_sequence
    from hullmocap.tracking.tracker import TrackingConfig

    masks = silhouettes(rec)
    tracker = start_tracking(rec.rig, ("cam0", "cam1"), centre_of(rec), rec.images[0], masks[0],
                             TrackingConfig(mode=mode))
    recovery = InitPoseRecovery(tracker, rec.rig, ("cam0", "cam1"), centre_of(rec), masks[0])
    out = stack(track_sequence(tracker, zip(rec.images[1:], masks[1:]), recovery))
    truth = rec.scene.joints[rec.frame_indices[1:]][:, list(FEATURE_JOINTS)]
    e3 = np.linalg.norm(out["xyz"] - truth, axis=2)
    tracked = [0, 1] if mode == "paper" else list(range(len(rec.rig)))
    uv_true = np.stack([rec.rig.project(t) for t in truth], axis=1)        # (C, F, 5, 2)
    e2 = np.linalg.norm(out["uv"][tracked] - uv_true[tracked], axis=-1)
    return out, e2, e3


def end_to_end(rec, mode, dims=None, **fit):
    """(result, stacked fits, per-frame per-joint errors (F, 15) m) of the whole pipeline on
    ``rec``; ``fit``: further FitConfig settings."""
    from hullmocap.fit.fitter import FitConfig, stack_fits
    from hullmocap.pipeline.frame import process_frames
    from hullmocap.synth.fitdata import capture_grid

    grid = capture_grid(rec.config)
    frames = (rec.images[i] for i in range(len(rec.images)))
    res = process_frames(rec.rig, rec.backgrounds, frames, grid, ("cam0", "cam1"),
                         dims=dims, fit=FitConfig(mode=mode, **fit))
    truth = rec.scene.joints[rec.frame_indices, :15]
    arrays = stack_fits(res.fits)
    err = np.linalg.norm(arrays["positions"] - truth, axis=-1)
    return res, arrays, err
