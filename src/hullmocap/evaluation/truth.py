"""The ground truth of a capture, read from its ``truth/`` folder in the documented layout
(docs/formats.md section 7): what ``hullmocap eval`` scores against.

Only ``truth/joints.npz`` with ``positions`` is required; every other part adds metrics:
``names`` (the joints' order, any order of the standard joints), ``init_frames`` (the held
initialization pose, a count or an index array; left out of the scores), ``fps``;
``features.npz`` (``xyz``, ``uv``: the tracked features' errors), ``masks/`` (silhouette
precision and recall), ``body.toml`` (the model floor), and our generator's extras
``synth_positions`` and ``toe_dirs`` (knee flexion against the ankles, the hull's IoU with the
true body). Truth made by another renderer or by a marker system has the first and none or
some of the rest.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.joints import JOINT_NAMES

__all__ = ["CaptureTruth"]


@dataclass
class CaptureTruth:
    """``truth/`` of a capture. ``positions`` (F, 15, 3) world metres in ``JOINT_NAMES`` order
    (NaN where a joint is unknown); ``init_frames`` (n,) int the frames of the held
    initialization pose; ``fps`` or None; ``features`` the path of ``features.npz`` or None;
    ``masks`` the ``masks/`` folder or None; ``dims`` the true body or None; ``synth`` the
    generator's truth (:class:`hullmocap.synth.truth.SynthTruth`: body volumes, ankles) or
    None."""

    path: Path
    positions: np.ndarray
    init_frames: np.ndarray
    fps: float | None
    features: Path | None
    masks: Path | None
    dims: BodyDims | None
    synth: object | None

    @property
    def n_frames(self) -> int:
        return len(self.positions)

    @classmethod
    def load(cls, truth_dir: str | os.PathLike) -> CaptureTruth:
        """Read ``truth_dir``; FileNotFoundError without ``joints.npz``, ValueError naming the
        file and the array when one is not as documented."""
        path = Path(truth_dir)
        joints = path / "joints.npz"
        if not joints.is_file():
            raise FileNotFoundError(f"{joints}: no such file (a capture's truth/ needs "
                                    "joints.npz with 'positions'; docs/formats.md section 7.1)")
        with np.load(joints, allow_pickle=False) as z:
            if "positions" not in z.files:
                raise ValueError(f"{joints}: no 'positions' array (F, 15, 3) metres")
            positions = _positions(joints, z["positions"], z["names"] if "names" in z.files else None)
            init = _init_frames(joints, z["init_frames"] if "init_frames" in z.files else None,
                                len(positions))
            fps = float(z["fps"]) if "fps" in z.files else None
            extras = {"synth_positions", "toe_dirs"} <= set(z.files)
        if fps is not None and not fps > 0:
            raise ValueError(f"{joints}: 'fps' is {fps}, expected a positive number")
        dims = BodyDims.load(path / "body.toml") if (path / "body.toml").is_file() else None
        synth = None
        if extras and dims is not None:
            from hullmocap.synth.truth import SynthTruth
            synth = SynthTruth(path)
        features = path / "features.npz"
        masks = path / "masks"
        return cls(path, positions, init, fps, features if features.is_file() else None,
                   masks if masks.is_dir() else None, dims, synth)

    def scored_frames(self, frames: np.ndarray) -> np.ndarray:
        """The fitted capture ``frames`` (N,) that are scored: those outside the init hold."""
        return frames[~np.isin(frames, self.init_frames)]


def _positions(file: Path, positions, names) -> np.ndarray:
    """``positions`` (F, J, 3) in ``JOINT_NAMES`` order, by ``names`` when given."""
    positions = np.asarray(positions)
    if positions.dtype.kind not in "fiu" or positions.ndim != 3 or positions.shape[2] != 3:
        raise ValueError(f"{file}: 'positions' has shape {positions.shape} ({positions.dtype}), "
                         f"expected (frames, {len(JOINT_NAMES)}, 3) metres")
    if names is None:
        if positions.shape[1] != len(JOINT_NAMES):
            raise ValueError(f"{file}: 'positions' holds {positions.shape[1]} joints and no 'names' "
                             f"says which; expected {len(JOINT_NAMES)} in the order {list(JOINT_NAMES)}")
        return positions.astype(float)
    names = [str(n) for n in np.asarray(names).ravel()]
    if len(names) != positions.shape[1]:
        raise ValueError(f"{file}: {len(names)} 'names' for {positions.shape[1]} joints of 'positions'")
    missing = [n for n in JOINT_NAMES if n not in names]
    if missing:
        raise ValueError(f"{file}: 'names' lacks the standard joints {missing} "
                         f"(expected {list(JOINT_NAMES)}, in any order)")
    return positions[:, [names.index(n) for n in JOINT_NAMES]].astype(float)


def _init_frames(file: Path, value, n_frames: int) -> np.ndarray:
    """The init hold's frame indices from ``init_frames``: a count (frames ``0 .. n-1``) or an
    index array; none when absent."""
    if value is None:
        return np.arange(0)
    value = np.asarray(value)
    if value.dtype.kind not in "iu":
        raise ValueError(f"{file}: 'init_frames' is {value.dtype}, expected an integer count or "
                         "integer frame indices")
    frames = np.arange(int(value)) if value.ndim == 0 else value.ravel().astype(int)
    if len(frames) and (frames.min() < 0 or frames.max() >= n_frames):
        raise ValueError(f"{file}: 'init_frames' reaches frames {frames.min()}..{frames.max()}, "
                         f"but 'positions' has frames 0..{n_frames - 1}")
    return frames
