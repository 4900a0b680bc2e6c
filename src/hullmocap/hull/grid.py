"""The voxel grid of the capture volume: cubic voxels, index <-> world point.

Voxels are cubes of side ``voxel_size`` metres; voxel (i, j, k) spans
``origin + [i, i+1) * voxel_size`` along x (and likewise y, z), its centre at
``origin + (i + 0.5) * voxel_size``. Occupancy arrays are ``(X, Y, Z)`` bool, C order, so the
flat index of (i, j, k) is ``(i * Y + j) * Z + k``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hullmocap.validate import as_array


@dataclass(frozen=True)
class VoxelGrid:
    """``origin`` (3,) metres (the min corner), ``voxel_size`` metres, ``shape`` (X, Y, Z)."""

    origin: tuple[float, float, float]
    voxel_size: float
    shape: tuple[int, int, int]

    def __post_init__(self):
        origin = as_array(self.origin, "grid origin", (3,))
        if not (np.isfinite(self.voxel_size) and self.voxel_size > 0):
            raise ValueError(f"grid voxel_size: expected a positive number of metres, got {self.voxel_size!r}")
        shape = tuple(int(s) for s in self.shape)
        if len(shape) != 3 or min(shape) < 1 or any(int(s) != s for s in self.shape):
            raise ValueError(f"grid shape: expected three integers >= 1, got {self.shape!r}")
        object.__setattr__(self, "origin", tuple(float(v) for v in origin))
        object.__setattr__(self, "voxel_size", float(self.voxel_size))
        object.__setattr__(self, "shape", shape)

    @classmethod
    def from_bounds(cls, bounds_min, bounds_max, voxels: int) -> "VoxelGrid":
        """Cubic voxels, ``voxels`` along the longest side of the box; the grid starts at the
        box's min corner (the floor stays at a voxel face) and shorter sides round up to whole
        voxels, so the grid covers the box."""
        lo = as_array(bounds_min, "volume min", (3,))
        hi = as_array(bounds_max, "volume max", (3,))
        extent = hi - lo
        if np.any(extent <= 0):
            axes = ", ".join("xyz"[a] for a in np.flatnonzero(extent <= 0))
            raise ValueError(f"volume: max must exceed min on every axis; not on {axes} "
                             f"(min {lo.tolist()}, max {hi.tolist()})")
        if isinstance(voxels, bool) or int(voxels) != voxels or voxels < 1:
            raise ValueError(f"voxels: expected an integer >= 1, got {voxels!r}")
        size = float(extent.max()) / int(voxels)
        shape = np.maximum(1, np.ceil(extent / size - 1e-9)).astype(int)
        return cls(tuple(lo), size, tuple(int(s) for s in shape))

    @property
    def n_voxels(self) -> int:
        return int(np.prod(self.shape))

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(min corner, max corner), metres."""
        lo = np.array(self.origin)
        return lo, lo + np.array(self.shape) * self.voxel_size

    def axis_centres(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Voxel-centre coordinates along x (X,), y (Y,), z (Z,), metres."""
        return tuple(self.origin[a] + (np.arange(self.shape[a]) + 0.5) * self.voxel_size
                     for a in range(3))

    def centres(self) -> np.ndarray:
        """All voxel centres (X*Y*Z, 3) metres, in flat (C) order."""
        x, y, z = self.axis_centres()
        g = np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1)
        return g.reshape(-1, 3)

    def index_to_point(self, ijk) -> np.ndarray:
        """Centres (N, 3) metres of voxel indices ``ijk`` (N, 3)."""
        ijk = as_array(ijk, "ijk", (None, 3))
        return np.array(self.origin) + (ijk + 0.5) * self.voxel_size

    def point_to_index(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Voxel indices (N, 3) int of world ``points`` (N, 3) and whether each lies inside (N,)."""
        pts = as_array(points, "points", (None, 3), finite=False)
        with np.errstate(invalid="ignore"):
            ijk = np.floor((pts - np.array(self.origin)) / self.voxel_size)
        inside = np.all((ijk >= 0) & (ijk < np.array(self.shape)), axis=1) & np.all(np.isfinite(pts), axis=1)
        return np.where(inside[:, None], ijk, -1).astype(np.int64), inside

    def points(self, occupancy: np.ndarray) -> np.ndarray:
        """Centres (N, 3) metres of the occupied voxels of ``occupancy`` (X, Y, Z) bool."""
        occ = self.check(occupancy)
        return self.index_to_point(np.argwhere(occ))

    def check(self, occupancy, name: str = "occupancy") -> np.ndarray:
        """``occupancy`` as a (X, Y, Z) bool array of this grid, or ValueError."""
        occ = np.asarray(occupancy)
        if occ.shape != self.shape:
            raise ValueError(f"{name}: expected shape {self.shape} of the grid, got {occ.shape}")
        if occ.dtype != bool:
            raise ValueError(f"{name}: expected a bool array, got dtype {occ.dtype}")
        return occ
