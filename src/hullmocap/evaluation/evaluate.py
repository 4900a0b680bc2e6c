"""``hullmocap eval``: a results folder against a capture's ``truth/``
(:mod:`hullmocap.evaluation.truth`; the JSON keys are documented in docs/run.md, "hullmocap
eval", and stable).

Measured: MPJPE overall and per joint with the model floor beside it (:mod:`hullmocap.fit.model_floor`),
jitter (the acceleration error), elbow and knee flexion errors, silhouette precision and recall per camera (exact, and outside
the 1-pixel band around the true boundary, where a pixel's colour mixes body and background),
hull IoU against the voxelized true body, 2D and 3D feature errors, tracker
re-initializations. Silhouettes and hulls are scored on up to ``sample`` frames spread evenly
over the run (reading and voxelizing every frame would take longer than the run).
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from hullmocap.export import read_joints
from hullmocap.fileio import read_toml
from hullmocap.fit.fitter import FitConfig
from hullmocap.fit.model_floor import model_floor
from hullmocap.hull import rle
from hullmocap.hull.grid import VoxelGrid
from hullmocap.pipeline.config import RunConfig
from hullmocap.skeleton.joints import FEATURE_NAMES, JOINT_NAMES, LIMB_NAMES

from .truth import CaptureTruth

EVAL_FORMAT_VERSION = 1
_BAND = np.ones((3, 3), np.uint8)
#: synthetic joints (hullmocap.synth.bones.SYNTH_JOINTS) of each limb's flexion: root,
#: middle, end (the leg's flexion is thigh against knee-to-ankle)
_FLEX = (("l_shoulder", "l_elbow", "l_hand"), ("r_shoulder", "r_elbow", "r_hand"),
         ("l_hip", "l_knee", "l_ankle"), ("r_hip", "r_knee", "r_ankle"))
#: the arms' flexion from standard joints
_ARMS = _FLEX[:2]


def boundary_band(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels within one pixel of the boundary of ``mask``, on either side."""
    m = mask.astype(np.uint8)
    return cv2.dilate(m, _BAND).astype(bool) & ~cv2.erode(m, _BAND).astype(bool)


def mask_counts(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(6,) true positives, false positives, false negatives exactly, then outside the band."""
    core = ~boundary_band(truth)
    out = []
    for region in (np.ones_like(core), core):
        out += [int((pred & truth & region).sum()), int((pred & ~truth & region).sum()),
                int((~pred & truth & region).sum())]
    return np.array(out)


def _ratio(a, b) -> float:
    return float(a / b) if b else float("nan")


def flexion(positions: np.ndarray, names, limbs=None) -> np.ndarray:
    """(F, L) flexion angles (radians) of ``limbs`` ((root, middle, end) joint names; the four
    limbs against the generator's ankles by default) from joint positions (F, J, 3) named
    ``names``."""
    idx = {n: i for i, n in enumerate(names)}
    out = []
    for root, mid, end in (_FLEX if limbs is None else limbs):
        a = positions[:, idx[mid]] - positions[:, idx[root]]
        b = positions[:, idx[end]] - positions[:, idx[mid]]
        c = np.sum(a * b, 1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        out.append(np.arccos(np.clip(c, -1.0, 1.0)))
    return np.stack(out, 1)


def jitter(positions: np.ndarray, truth: np.ndarray, frames: np.ndarray) -> float:
    """Mean acceleration error (mm per frame^2) of fitted joints (F, 15, 3) metres against the
    truth, over runs of consecutive ``frames`` (F,): ``|x(t+1) - 2 x(t) + x(t-1)|`` of the error;
    0 for a fit that is off by a constant, large for one that shakes. NaN with no three
    consecutive frames."""
    ok = (frames[2:] - frames[1:-1] == 1) & (frames[1:-1] - frames[:-2] == 1)
    if not ok.any():
        return float("nan")
    e = positions - truth
    acc = np.linalg.norm(e[2:] - 2 * e[1:-1] + e[:-2], axis=-1)[ok] * 1000
    return float(np.nanmean(acc))


def evaluate_results(out: str | os.PathLike, capture: str | os.PathLike, sample: int = 40) -> dict:
    """The metrics (a dict of plain numbers, docs/run.md "eval") of results folder ``out``
    against ``capture``'s truth (:class:`~hullmocap.evaluation.truth.CaptureTruth`: any truth/
    in the documented layout). Fitted frames are matched to the truth by capture frame; those
    of the truth's init hold are left out (``init_frames_left_out``). A metric whose truth is
    absent (masks, body, the generator's extras) is left out. FileNotFoundError / ValueError
    naming what is missing."""
    out, capture = Path(out), Path(capture)
    truth_dir = capture / "truth"
    if not truth_dir.is_dir():
        raise FileNotFoundError(f"{capture}: no truth/ folder (eval needs the capture's ground "
                                "truth: truth/joints.npz, docs/formats.md section 7)")
    truth = CaptureTruth.load(truth_dir)
    res = read_joints(out / "joints.npz")
    fitted = res.extra.get("frames")
    if fitted is None:
        raise ValueError(f"{out / 'joints.npz'}: no 'frames' array (not written by hullmocap run?)")
    fitted = np.asarray(fitted, int)
    if fitted.ndim != 1 or len(fitted) != len(res.positions):
        raise ValueError(f"{out / 'joints.npz'}: 'frames' has shape {fitted.shape}, expected one capture "
                         f"frame index per fitted frame ({len(res.positions)},)")
    if len(fitted) == 0:
        raise ValueError(f"{out / 'joints.npz'}: no fitted frames")
    if fitted.min() < 0 or fitted.max() >= truth.n_frames:
        raise ValueError(f"{out}: frames {fitted.min()}..{fitted.max()} but {truth_dir} has "
                         f"frames 0..{truth.n_frames - 1}")
    keep = ~np.isin(fitted, truth.init_frames)
    if not keep.any():
        raise ValueError(f"{out}: every fitted frame ({fitted.min()}..{fitted.max()}) is in the "
                         f"init hold of {truth_dir / 'joints.npz'} (frames "
                         f"{truth.init_frames.min()}..{truth.init_frames.max()}): nothing to score")
    frames = fitted[keep]
    metrics: dict = {"format_version": EVAL_FORMAT_VERSION, "frames": int(len(frames)),
                     "init_frames_left_out": int((~keep).sum())}
    # the fit configuration the results were made with (refused, naming the file, if it is not one)
    fit_cfg = RunConfig.load(out / "config.toml").fit if (out / "config.toml").is_file() else FitConfig()
    metrics["mode"] = fit_cfg.mode
    # joints
    positions, phi = res.positions[keep], res.phi[keep]
    tpos = truth.positions[frames]
    err = np.linalg.norm(positions - tpos, axis=-1) * 1000
    metrics["mpjpe_mm"] = float(np.nanmean(err))
    metrics["mpjpe_per_joint_mm"] = {n: float(v) for n, v in zip(JOINT_NAMES, np.nanmean(err, 0))}
    if truth.dims is not None and np.isfinite(truth.positions[fitted[0]:fitted[-1] + 1]).all():
        # from the first fitted frame (the init pose the floor's fit starts from), scored frames only
        floor = model_floor(truth.positions[fitted[0]:fitted[-1] + 1], truth.dims, fit_cfg) * 1000
        floor = floor[frames - fitted[0]]
        metrics["model_floor_mm"] = float(floor.mean())
        metrics["model_floor_per_joint_mm"] = {n: float(v) for n, v in zip(JOINT_NAMES, floor.mean(0))}
    metrics["jitter_mm"] = jitter(positions, tpos, frames)
    metrics["flexion_error_deg"] = _flexion_errors(phi, truth, frames)
    # features
    feats = _features(out, truth, fitted, keep)
    if feats:
        metrics["features"] = feats
    # silhouettes and hull
    picks = frames[np.unique(np.linspace(0, len(frames) - 1, min(sample, len(frames))).astype(int))]
    vol = out / "volumes"
    if (vol / "grid.toml").is_file() and (truth.masks is not None or truth.synth is not None):
        if truth.masks is not None:
            metrics["silhouette"] = _silhouettes(vol, truth.masks, picks)
        if truth.synth is not None:
            metrics["hull_iou"] = _hull_iou(vol, truth.synth, picks)
        metrics["scored_frames"] = [int(k) for k in picks]
    metrics["reinitialized"] = int(feats.pop("_reinit", 0)) if feats else 0
    return metrics


def _flexion_errors(phi: np.ndarray, truth: CaptureTruth, frames: np.ndarray) -> dict:
    """Elbow and knee flexion errors (degrees) of the fitted ``phi`` (N, 4) radians: against
    the generator's ankles where the truth has them, else the arms only (a standard foot lies
    ahead of the ankle, so it gives no knee angle; the legs are NaN)."""
    if truth.synth is not None:
        from hullmocap.synth.bones import SYNTH_JOINTS
        flex_true = flexion(truth.synth.synth_positions[frames], SYNTH_JOINTS)
    else:
        flex_true = np.full((len(frames), 4), np.nan)
        flex_true[:, :2] = flexion(truth.positions[frames], JOINT_NAMES, _ARMS)
    flex_err = np.degrees(np.abs(phi - flex_true))
    bent = flex_true >= np.radians(30)

    def median(v):
        v = v[np.isfinite(v)]
        return float(np.median(v)) if len(v) else float("nan")
    return {"median": median(flex_err), "median_where_bent_30": median(flex_err[bent]),
            "per_limb_median": {n: median(flex_err[:, i]) for i, n in enumerate(LIMB_NAMES)}}


def _features(out: Path, truth: CaptureTruth, fitted: np.ndarray, keep: np.ndarray) -> dict:
    """The tracked features' errors over the scored frames; the re-initializations over the run."""
    path = out / "features.npz"
    if not path.is_file() or truth.features is None:
        return {}
    with np.load(path, allow_pickle=False) as f, np.load(truth.features, allow_pickle=False) as t:
        for key in ("xyz", "uv"):
            if key not in t.files:
                raise ValueError(f"{truth.features}: no {key!r} array (docs/formats.md section 7.2)")
        xyz, uv, reinit = f["xyz"][keep], f["uv"][:, keep], f["reinitialized"]
        txyz, tuv = t["xyz"], t["uv"]
        if txyz.shape[1:] != (5, 3) or tuv.shape[0] != uv.shape[0] or tuv.shape[2:] != (5, 2) \
                or len(txyz) <= fitted.max() or tuv.shape[1] <= fitted.max():
            raise ValueError(f"{truth.features}: 'xyz' {txyz.shape} and 'uv' {tuv.shape}, expected "
                             f"(F, 5, 3) and ({uv.shape[0]}, F, 5, 2) with F > {fitted.max()}")
        frames = fitted[keep]
        e3 = np.linalg.norm(xyz - txyz[frames], axis=-1) * 1000
        e2 = np.linalg.norm(uv - tuv[:, frames], axis=-1)
    e2 = np.where(np.isfinite(e2), e2, np.nan)
    return {"median_3d_mm": float(np.nanmedian(e3)),
            "per_feature_median_3d_mm": {n: float(v) for n, v in zip(FEATURE_NAMES, np.nanmedian(e3, 0))},
            "median_2d_px": float(np.nanmedian(e2)) if np.isfinite(e2).any() else float("nan"),
            "_reinit": int(reinit.sum())}


def _silhouettes(vol: Path, masks: Path, picks) -> dict:
    out = {}
    for cam_dir in sorted(p for p in (vol / "masks").iterdir() if p.is_dir()):
        total = np.zeros(6)
        for k in picks:
            pred = rle.decode((cam_dir / f"{k:06d}.rle").read_bytes())
            png = masks / cam_dir.name / f"{k:06d}.png"
            img = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise FileNotFoundError(f"{png}: missing or unreadable true mask")
            total += mask_counts(pred, img > 127)
        tp, fp, fn, btp, bfp, bfn = total
        out[cam_dir.name] = {"precision": _ratio(tp, tp + fp), "recall": _ratio(tp, tp + fn),
                             "precision_outside_band": _ratio(btp, btp + bfp),
                             "recall_outside_band": _ratio(btp, btp + bfn)}
    return out


def _hull_iou(vol: Path, truth, picks) -> dict:
    g = read_toml(vol / "grid.toml")
    grid = VoxelGrid(tuple(g["origin"]), float(g["voxel_size"]), tuple(g["shape"]))
    ious = []
    for k in picks:
        hull = rle.decode((vol / "hull" / f"{k:06d}.rle").read_bytes())
        body = truth.occupancy(grid, int(k))
        union = (hull | body).sum()
        ious.append(_ratio((hull & body).sum(), union))
    return {"mean": float(np.nanmean(ious)), "median": float(np.nanmedian(ious)),
            "min": float(np.nanmin(ious))}


def swap_and_recovery(xyz: np.ndarray, predicted: np.ndarray, truth: np.ndarray,
                      seen: np.ndarray) -> tuple[int, list[int]]:
    """Identity measures of tracked features against the truth (docs/tracking.md, "Measured").

    ``xyz``, ``truth`` (F, 5, 3) metres; ``predicted`` (F, 5) bool (a guess, not an identity
    claim); ``seen`` (F, 5) bool: the feature is visible in both front cameras. Returns the
    longest identity swap in frames (a triangulated hand or foot nearer the other one's truth
    than its own, the two more than 10 cm apart) and, for every occlusion, the frames after it
    ends until the feature is within 30 mm of the truth (99: not within 30 frames)."""
    e3 = np.linalg.norm(xyz - truth, axis=2)
    longest = 0
    for a, b in ((1, 2), (2, 1), (3, 4), (4, 3)):
        swapped = (np.linalg.norm(xyz[:, a] - truth[:, b], axis=1)
                   < np.linalg.norm(xyz[:, a] - truth[:, a], axis=1))
        swapped &= (np.linalg.norm(truth[:, a] - truth[:, b], axis=1) > 0.1) & ~predicted[:, a]
        runs = np.diff(np.r_[0, swapped.astype(int), 0])
        longest = max(longest, int((np.flatnonzero(runs == -1) - np.flatnonzero(runs == 1)).max(initial=0)))
    recovery = []
    for i in range(xyz.shape[1]):
        for e in np.flatnonzero(np.diff(np.r_[0, (~seen[:, i]).astype(int), 0]) == -1):
            back = np.flatnonzero(e3[e:e + 30, i] < 0.030)
            recovery.append(int(back[0]) if len(back) else 99)
    return longest, recovery
