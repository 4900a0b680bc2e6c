"""Ground truth of a synthetic capture read back from its ``truth/`` folder: the true body
volume (primitives and voxelized occupancy) of any frame, for evaluating hulls."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hullmocap.hull.grid import VoxelGrid
from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.joints import JOINT_INDEX

from .bodyshape import BodyShape, body_primitives
from .bones import J


class SynthTruth:
    """``truth/`` of a synthetic capture: joints, body and the body's primitives per frame."""

    def __init__(self, truth_dir: str | os.PathLike):
        self.path = Path(truth_dir)
        joints = self.path / "joints.npz"
        if not joints.is_file():
            raise FileNotFoundError(f"{joints}: no such file (is {self.path} a synthetic capture's truth/?)")
        with np.load(joints) as z:
            missing = {"positions", "synth_positions", "toe_dirs"} - set(z.files)
            if missing:
                raise ValueError(f"{joints}: missing arrays {sorted(missing)}")
            self.positions = z["positions"]
            self.synth_positions = z["synth_positions"]
            if self.synth_positions.shape[1] == J["chest"]:    # written before the chest joint
                mid = self.positions[:, [JOINT_INDEX["pelvis"], JOINT_INDEX["neck"]]].mean(axis=1)
                self.synth_positions = np.concatenate([self.synth_positions, mid[:, None]], axis=1)
            self.toe_dirs = z["toe_dirs"]
            self.init_frames = z["init_frames"] if "init_frames" in z.files else np.arange(0)
        self.dims = BodyDims.load(self.path / "body.toml")
        self.shape = BodyShape.for_body(self.dims)

    @property
    def n_frames(self) -> int:
        return len(self.positions)

    def primitives(self, frame: int):
        if not 0 <= frame < self.n_frames:
            raise ValueError(f"frame: expected 0 <= frame < {self.n_frames}, got {frame}")
        return body_primitives(self.synth_positions[frame], self.toe_dirs[frame], self.dims, self.shape)

    def occupancy(self, grid: VoxelGrid, frame: int) -> np.ndarray:
        """The voxelized true body (X, Y, Z) bool: voxels whose centre lies inside the body."""
        return body_occupancy(grid, self.primitives(frame))


def body_occupancy(grid: VoxelGrid, prims) -> np.ndarray:
    """Voxels (X, Y, Z) bool whose centre lies inside any of ``prims`` [(primitive, material)]."""
    x, y, z = grid.axis_centres()
    occ = np.zeros(grid.shape, bool)
    for prim, _ in prims:
        centre, radius = prim.bounds
        lo = np.searchsorted(x, centre[0] - radius), np.searchsorted(y, centre[1] - radius), np.searchsorted(z, centre[2] - radius)
        hi = np.searchsorted(x, centre[0] + radius, "right"), np.searchsorted(y, centre[1] + radius, "right"), np.searchsorted(z, centre[2] + radius, "right")
        if any(h <= l for l, h in zip(lo, hi)):
            continue
        sub = np.stack(np.meshgrid(x[lo[0]:hi[0]], y[lo[1]:hi[1]], z[lo[2]:hi[2]], indexing="ij"), -1)
        inside = prim.inside(sub.reshape(-1, 3)).reshape(sub.shape[:3])
        occ[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] |= inside
    return occ
