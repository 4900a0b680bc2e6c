"""Per-frame figures against a synthetic capture's truth for the report's plots: per-joint
position errors and their summary, and the true flexion. The report's accuracy tables come from
:func:`hullmocap.evaluation.evaluate.evaluate_results` (the numbers of ``hullmocap eval``).

MPJPE (mean per-joint position error) is the mean Euclidean distance between fitted and true
joints over every joint and frame where both are finite, in millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hullmocap.skeleton.joints import JOINT_NAMES
from hullmocap.validate import as_array

J = len(JOINT_NAMES)


def joint_errors(positions, frames, truth) -> np.ndarray:
    """Distances (F, 15) metres between fitted and true joints; NaN where either is missing.

    Parameters
    ----------
    positions : (F, 15, 3) float, fitted joints, metres (NaN allowed)
    frames : (F,) int, the capture frame of each row of ``positions``
    truth : (K, 15, 3) float, true joints indexed by capture frame, metres
    """
    pos = as_array(positions, "positions", (None, J, 3), finite=False)
    true = as_array(truth, "truth", (None, J, 3), finite=False)
    ks = np.asarray(frames)
    if ks.shape != (len(pos),) or ks.dtype.kind not in "iu":
        raise ValueError(f"frames: expected ({len(pos)},) integers, got {ks.dtype} {ks.shape}")
    if len(ks) and (ks.min() < 0 or ks.max() >= len(true)):
        raise ValueError(f"frames: {int(ks.min())}..{int(ks.max())} outside the truth's "
                         f"{len(true)} frames")
    return np.linalg.norm(pos - true[ks], axis=-1)


@dataclass(frozen=True)
class ErrorSummary:
    """``mpjpe_mm`` over all joints and frames; ``per_joint_mm`` (15,) mean error of each joint
    (JOINT_NAMES order); ``max_mm`` the largest single error; ``frames`` with any error,
    ``missing`` joint-frames without one (a NaN on either side)."""

    mpjpe_mm: float
    per_joint_mm: np.ndarray
    max_mm: float
    frames: int
    missing: int

    def to_dict(self) -> dict:
        return {"mpjpe_mm": round(self.mpjpe_mm, 2), "max_mm": round(self.max_mm, 2),
                "per_joint_mm": {n: round(float(v), 2) for n, v in zip(JOINT_NAMES, self.per_joint_mm)},
                "frames": self.frames, "missing": self.missing}


def summarize_errors(errors) -> ErrorSummary:
    """:class:`ErrorSummary` of ``errors`` (F, 15) metres from :func:`joint_errors`."""
    e = as_array(errors, "errors", (None, J), finite=False)
    ok = np.isfinite(e)
    if not ok.any():
        nan = float("nan")
        return ErrorSummary(nan, np.full(J, nan), nan, 0, int(e.size))
    mm = np.where(ok, e, 0.0) * 1000.0
    counts = ok.sum(axis=0)
    with np.errstate(invalid="ignore"):
        per_joint = np.where(counts > 0, mm.sum(axis=0) / np.maximum(counts, 1), np.nan)
    return ErrorSummary(float(mm[ok].mean()), per_joint, float(mm[ok].max()),
                        int(ok.any(axis=1).sum()), int((~ok).sum()))


def true_flexion(truth_dir, frames) -> np.ndarray | None:
    """The true elbow and knee flexion (F, 4) radians, LIMB_NAMES order, of capture ``frames``
    (F,) from ``truth_dir/joints.npz``'s synthetic joints, measured as ``hullmocap eval`` does
    (the knee against the ankle); None where the truth has no synthetic joints."""
    from pathlib import Path

    from hullmocap.evaluation.evaluate import flexion

    file = Path(truth_dir) / "joints.npz"
    with np.load(file, allow_pickle=False) as npz:
        if "synth_positions" not in npz.files or "synth_names" not in npz.files:
            return None
        pos, names = npz["synth_positions"], [str(n) for n in npz["synth_names"]]
    ks = np.asarray(frames, dtype=np.int64)
    if len(ks) and ks.max() >= len(pos):
        raise ValueError(f"{file}: {len(pos)} frames, frame {int(ks.max())} asked for")
    try:
        return flexion(pos[ks], names)
    except KeyError as exc:
        raise ValueError(f"{file}: synth_names lacks the joint {exc}") from None
