"""A results folder (``hullmocap run CAPTURE OUT``) opened for pictures: joints, features,
run summary and the saved volumes, each read on demand and validated with the file named.

The pictures never need the whole folder: a run with ``--no-volumes`` has no silhouettes or
hulls (``has_volumes`` is False), an older run may lack ``features.npz`` or ``run.json`` (those
attributes are None). ``joints.npz`` is required.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hullmocap.export.npz import JointsFile, read_joints
from hullmocap.fileio import read_toml
from hullmocap.hull import rle
from hullmocap.hull.grid import VoxelGrid
from hullmocap.skeleton.joints import FEATURE_NAMES


@dataclass(frozen=True, eq=False)
class Features:
    """``features.npz`` of a results folder.

    ``xyz`` (F, 5, 3) metres, NaN where not triangulated; ``uv`` (C, F, 5, 2) pixels, NaN where
    a camera did not track the feature; ``cameras`` (C,) names; ``frames`` (F,) capture frame
    indices; ``names`` the 5 feature names (``hullmocap.skeleton.joints.FEATURE_NAMES``)."""

    xyz: np.ndarray
    uv: np.ndarray
    cameras: tuple[str, ...]
    frames: np.ndarray
    names: tuple[str, ...] = FEATURE_NAMES


class Results:
    """An opened results folder; get one from :meth:`Results.open`.

    Attributes: ``path``; ``joints`` (:class:`~hullmocap.export.npz.JointsFile`); ``frames``
    (F,) int capture frame index of each row of ``joints`` (``joints.extra["frames"]``, else
    0..F-1); ``fps``; ``features`` (:class:`Features` or None); ``run`` (the ``run.json`` dict
    or None); ``grid`` (:class:`~hullmocap.hull.grid.VoxelGrid` of ``volumes/`` or None).
    """

    def __init__(self, path: Path, joints: JointsFile, frames: np.ndarray,
                 features: Features | None, run: dict | None, grid: VoxelGrid | None):
        self.path, self.joints, self.frames = path, joints, frames
        self.features, self.run, self.grid = features, run, grid
        self.fps = float(joints.fps)
        self._row = {int(k): i for i, k in enumerate(frames)}

    @classmethod
    def open(cls, path: str | os.PathLike) -> "Results":
        """Open the results folder ``path``; FileNotFoundError without it or its joints.npz,
        ValueError (naming the file and key) for a malformed file."""
        path = Path(path)
        if not path.is_dir():
            raise FileNotFoundError(f"{path}: no such results folder")
        joints = read_joints(path / "joints.npz")
        F = joints.n_frames
        frames = joints.extra.get("frames")
        if frames is None:
            frames = np.arange(F)
        elif frames.shape != (F,) or frames.dtype.kind not in "iu":
            raise ValueError(f"{path / 'joints.npz'}: frames: expected ({F},) integers, got "
                             f"shape {frames.shape} dtype {frames.dtype}")
        frames = np.asarray(frames, dtype=np.int64)
        features = _read_features(path / "features.npz", F) if (path / "features.npz").is_file() else None
        run = None
        if (path / "run.json").is_file():
            try:
                run = json.loads((path / "run.json").read_text("utf-8"))
            except (ValueError, UnicodeDecodeError) as exc:
                raise ValueError(f"{path / 'run.json'}: not valid JSON: {exc}") from None
            if not isinstance(run, dict):
                raise ValueError(f"{path / 'run.json'}: expected a JSON object, got {type(run).__name__}")
        grid = _read_grid(path / "volumes" / "grid.toml") if (path / "volumes" / "grid.toml").is_file() else None
        return cls(path, joints, frames, features, run, grid)

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    @property
    def has_volumes(self) -> bool:
        return self.grid is not None

    def row(self, k: int) -> int:
        """The row of capture frame ``k`` in ``joints`` / ``features``; ValueError if not fitted."""
        try:
            return self._row[int(k)]
        except KeyError:
            raise ValueError(f"{self.path}: frame {k} was not fitted (frames "
                             f"{int(self.frames[0])}..{int(self.frames[-1])})") from None

    def hull(self, k: int) -> np.ndarray:
        """The visual hull of capture frame ``k``: (X, Y, Z) bool on :attr:`grid`."""
        if self.grid is None:
            raise FileNotFoundError(f"{self.path}: no volumes/ (run without --no-volumes)")
        occ = _read_rle(self.path / "volumes" / "hull" / f"{int(k):06d}.rle")
        return self.grid.check(occ, f"{self.path}/volumes/hull/{int(k):06d}.rle")

    def mask(self, camera: str, k: int, size: tuple[int, int] | None = None) -> np.ndarray:
        """Camera ``camera``'s silhouette of capture frame ``k``: (H, W) bool; ``size``
        (width, height) checks it against the camera's."""
        if self.grid is None:
            raise FileNotFoundError(f"{self.path}: no volumes/ (run without --no-volumes)")
        file = self.path / "volumes" / "masks" / camera / f"{int(k):06d}.rle"
        m = _read_rle(file)
        if m.ndim != 2 or (size is not None and m.shape != (size[1], size[0])):
            want = "2 dimensions" if size is None else f"shape {(size[1], size[0])} (H, W)"
            raise ValueError(f"{file}: expected a mask of {want}, got shape {m.shape}")
        return m


def _read_rle(file: Path) -> np.ndarray:
    if not file.is_file():
        raise FileNotFoundError(f"{file}: no such file")
    try:
        return rle.decode(file.read_bytes())
    except ValueError as exc:
        raise ValueError(f"{file}: {exc}") from None


def _read_grid(file: Path) -> VoxelGrid:
    data = read_toml(file)
    try:
        return VoxelGrid(tuple(data["origin"]), data["voxel_size"], tuple(data["shape"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{file}: expected origin, voxel_size and shape of a voxel grid: {exc}") from None


def _read_features(file: Path, F: int) -> Features:
    try:
        with np.load(file, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{file}: not a readable NPZ file: {exc}") from None
    missing = [k for k in ("xyz", "uv", "cameras") if k not in data]
    if missing:
        raise ValueError(f"{file}: missing keys {', '.join(missing)}")
    xyz, uv, cams = data["xyz"], data["uv"], data["cameras"]
    n = len(FEATURE_NAMES)
    if xyz.shape != (F, n, 3):
        raise ValueError(f"{file}: xyz: expected shape ({F}, {n}, 3) as joints.npz's {F} frames, "
                         f"got {xyz.shape}")
    if cams.ndim != 1 or uv.shape != (len(cams), F, n, 2):
        raise ValueError(f"{file}: uv: expected shape ({len(cams)}, {F}, {n}, 2), got {uv.shape}")
    frames = data.get("frames", np.arange(F))
    return Features(xyz.astype(float), uv.astype(float), tuple(str(c) for c in cams),
                    np.asarray(frames, dtype=np.int64))
