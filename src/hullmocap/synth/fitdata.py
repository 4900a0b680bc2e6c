"""Inputs for testing the skeleton fit alone: a synthetic motion's true features, true body
masks and the visual hull of those masks, frame by frame, without rendering images."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hullmocap.hull.carve import HullCarver
from hullmocap.hull.grid import VoxelGrid
from hullmocap.skeleton.joints import FEATURE_JOINTS

from .config import SynthConfig
from .generate import SynthScene, build_scene
from .render import Renderer, cast_body


@dataclass
class FitInputs:
    """``scene``; ``grid``; ``joints`` (F, 15, 3) true standard joints; ``features`` (F, 5, 3)
    true feature positions; ``hulls`` (F, X, Y, Z) bool visual hulls of the true masks (or
    None when not built); ``init_frame`` the last frame of the held initialization pose."""

    scene: SynthScene
    grid: VoxelGrid
    joints: np.ndarray
    features: np.ndarray
    hulls: np.ndarray | None
    init_frame: int


def capture_grid(config: SynthConfig) -> VoxelGrid:
    """The capture volume of ``config`` with ``config.voxels`` voxels along its longest side."""
    return VoxelGrid.from_bounds(config.volume_min, config.volume_max, config.voxels)


def fit_inputs(config: SynthConfig, hulls: bool = True) -> FitInputs:
    """True features and the hulls of the true masks of every frame of ``config``'s motion."""
    scene = build_scene(config)
    grid = capture_grid(config)
    joints = scene.joints[:, :15]
    features = joints[:, list(FEATURE_JOINTS)]
    out = None
    if hulls:
        renderer = Renderer(scene.rig, scene.room, config.seed)
        carver = HullCarver(scene.rig, grid)
        out = np.zeros((len(joints),) + grid.shape, bool)
        for f in range(len(joints)):
            prims = scene.primitives(f)
            masks = [cast_body(cam, bg.rays, prims)[1] > 0
                     for cam, bg in zip(scene.rig, renderer.backgrounds)]
            out[f] = carver.carve(masks)
    init = int(scene.init_frames[-1]) if len(scene.init_frames) else 0
    return FitInputs(scene, grid, joints, features, out, init)
