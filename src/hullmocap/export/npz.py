"""Results ``joints.npz``: fitted joint positions, limb angles, scores, flags (and rotations).

Keys (docs/formats.md, "joints.npz", format version 1):

=============== ================ ======= ================================================
key             shape            dtype   meaning
=============== ================ ======= ================================================
format_version  ()               int64   1
positions       (F, 15, 3)       float64 standard joints, metres, world axes; NaN: none
names           (15,)            <U      ``hullmocap.skeleton.joints.JOINT_NAMES``
fps             ()               float64 frames per second
phi             (F, 4)           float64 elbow/knee flexion, radians, 0 = straight
rho             (F, 4)           float64 angle of the elbow/knee about the limb, radians
score           (F, 4)           float64 layer-2 match score per limb
flags           (F,)             uint32  bit field of the ``FLAG_*`` constants
rotations       (F, J, 3, 3)     float64 optional: global rotations of the BVH joints
bvh_joints      (J,)             <U      with rotations: their names
=============== ================ ======= ================================================

Limbs in ``LIMB_NAMES`` order (l_arm, r_arm, l_leg, r_leg). Any further key is an ``extra``
array, kept as it is. Written atomically with ``numpy.savez_compressed``; no object arrays, so
``numpy.load(path)`` reads it with its default ``allow_pickle=False``.
"""

from __future__ import annotations

import io
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hullmocap.fileio import atomic_write_bytes
from hullmocap.fit.flags import (  # noqa: F401
    ALL_FLAGS,
    FLAG_EMPTY_HULL,
    FLAG_FEATURE_MISSING,
    FLAG_FEET_FROM_HULL,
    FLAG_HAND_OUT_OF_REACH,
    FLAG_LOW_SCORE,
    FLAG_NAMES,
    FLAG_REINITIALIZED,
    FLAG_RHO_CARRIED,
    flag_names,
)
from hullmocap.skeleton.joints import JOINT_NAMES, LIMB_NAMES
from hullmocap.skeleton.standard import BVH_JOINTS
from hullmocap.validate import as_array, positive

__all__ = ["JOINTS_FORMAT_VERSION", "FLAG_REINITIALIZED", "FLAG_RHO_CARRIED", "FLAG_EMPTY_HULL",
           "FLAG_FEATURE_MISSING", "FLAG_LOW_SCORE", "FLAG_FEET_FROM_HULL", "FLAG_HAND_OUT_OF_REACH",
           "FLAG_NAMES", "flag_names", "JointsFile",
           "write_joints", "read_joints"]

JOINTS_FORMAT_VERSION = 1

_KEYS = ("format_version", "positions", "names", "fps", "phi", "rho", "score", "flags",
         "rotations", "bvh_joints")


@dataclass(frozen=True, eq=False)
class JointsFile:
    """A results ``joints.npz`` as read by :func:`read_joints` (arrays as in the module table;
    ``rotations`` and ``bvh_joints`` None when absent; ``extra``: any other keys)."""

    positions: np.ndarray
    fps: float
    phi: np.ndarray
    rho: np.ndarray
    score: np.ndarray
    flags: np.ndarray
    rotations: np.ndarray | None = None
    bvh_joints: tuple[str, ...] | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    names: tuple[str, ...] = JOINT_NAMES

    @property
    def n_frames(self) -> int:
        return len(self.positions)


def write_joints(path: str | os.PathLike, positions, fps: float, phi, rho, score, flags,
                 rotations=None, bvh_joints=None, extra: dict | None = None) -> None:
    """Write a results ``joints.npz`` atomically (see the module table for every key).

    Parameters
    ----------
    positions : (F, 15, 3) float array, metres; NaN allowed (no estimate), infinities not.
    fps : float > 0
    phi, rho : (F, 4) float arrays, radians (NaN allowed).
    score : (F, 4) float array (NaN allowed).
    flags : (F,) integer array >= 0 made of the ``FLAG_*`` bits only.
    rotations : (F, J, 3, 3) float array, optional
        Global ``world_from_rest`` rotations of the BVH joints (finite).
    bvh_joints : J names, optional
        Names of the rotations' joints; default ``skeleton.standard.BVH_JOINTS`` when
        ``rotations`` is given. Refused without ``rotations``.
    extra : dict of str -> array, optional
        Further arrays (numbers, bool or str; no objects) under keys not in the table.
    """
    arrays = _validated(dict(
        positions=positions, fps=fps, phi=phi, rho=rho, score=score, flags=flags,
        rotations=rotations, bvh_joints=bvh_joints), source="write_joints")
    extra = dict(extra or {})
    for key, value in extra.items():
        if not isinstance(key, str) or not key.isidentifier() or key in _KEYS:
            raise ValueError(f"extra: expected new identifier keys (not {', '.join(_KEYS)}), "
                             f"got {key!r}")
        arr = np.asarray(value)
        if arr.dtype.kind not in "biufcUS":
            raise ValueError(f"extra[{key!r}]: expected an array of numbers, bool or str, "
                             f"got dtype {arr.dtype}")
        arrays[key] = arr
    payload = {"format_version": np.int64(JOINTS_FORMAT_VERSION),
               "names": np.array(JOINT_NAMES)}
    payload.update(arrays)
    payload["fps"] = np.float64(payload["fps"])
    if payload.get("rotations") is None:
        payload.pop("rotations", None)
        payload.pop("bvh_joints", None)
    else:
        payload["bvh_joints"] = np.array(payload["bvh_joints"])
    buf = io.BytesIO()
    np.savez_compressed(buf, **payload)
    atomic_write_bytes(path, buf.getvalue())


def read_joints(path: str | os.PathLike) -> JointsFile:
    """Read and validate a results ``joints.npz``.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Naming the file and the key: not an NPZ file, a newer ``format_version``, a missing
        key, wrong ``names``, a wrong shape or dtype, frame counts that disagree, unknown
        flag bits, rotations without bvh_joints (or the reverse).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such joints.npz file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{path}: not a readable joints.npz (NumPy NPZ) file: {exc}") from exc
    src = str(path)
    version = data.get("format_version")
    if version is not None:
        if version.shape != () or version.dtype.kind not in "iu" or int(version) < 1:
            raise ValueError(f"{src}: format_version: expected an integer >= 1, got {version!r}")
        if int(version) > JOINTS_FORMAT_VERSION:
            raise ValueError(f"{src}: format_version {int(version)} is newer than this "
                             f"hullmocap reads (up to {JOINTS_FORMAT_VERSION}); upgrade hullmocap")
    missing = [k for k in ("positions", "names", "fps", "phi", "rho", "score", "flags")
               if k not in data]
    if missing:
        raise ValueError(f"{src}: missing keys {', '.join(missing)}")
    names = data["names"]
    if names.dtype.kind != "U" or tuple(names.tolist()) != JOINT_NAMES:
        raise ValueError(f"{src}: names: expected {', '.join(JOINT_NAMES)}, got {names!r}")
    for key, kinds in (("positions", "f"), ("phi", "f"), ("rho", "f"), ("score", "f"),
                       ("fps", "f"), ("flags", "iu"), ("rotations", "f")):
        if key in data and data[key].dtype.kind not in kinds:
            want = "float64" if kinds == "f" else "an integer"
            raise ValueError(f"{src}: {key}: expected dtype {want}, got {data[key].dtype}")
    if "fps" in data and data["fps"].shape != ():
        raise ValueError(f"{src}: fps: expected a scalar, got shape {data['fps'].shape}")
    arrays = _validated({k: data.get(k) for k in ("positions", "fps", "phi", "rho", "score",
                                                 "flags", "rotations", "bvh_joints")}, src)
    extra = {k: v for k, v in data.items() if k not in _KEYS}
    bvh = arrays["bvh_joints"]
    return JointsFile(positions=arrays["positions"], fps=arrays["fps"], phi=arrays["phi"],
                      rho=arrays["rho"], score=arrays["score"], flags=arrays["flags"],
                      rotations=arrays["rotations"],
                      bvh_joints=None if bvh is None else tuple(bvh), extra=extra)


def _validated(a: dict, source: str) -> dict:
    """Check and convert the standard arrays; messages start with ``source``."""
    pos = as_array(a["positions"], f"{source}: positions", (None, len(JOINT_NAMES), 3),
                   finite=False)
    F = len(pos)
    out = {"positions": pos, "fps": positive(a["fps"], f"{source}: fps")}
    for key in ("phi", "rho", "score"):
        out[key] = as_array(a[key], f"{source}: {key}", (F, len(LIMB_NAMES)), finite=False)
    for key in ("positions", "phi", "rho", "score"):
        if np.isinf(out[key]).any():
            raise ValueError(f"{source}: {key}: expected finite numbers or NaN, got infinities")
    flags = np.asarray(a["flags"])
    if flags.dtype.kind not in "iu" or flags.shape != (F,):
        raise ValueError(f"{source}: flags: expected ({F},) integers, got shape {flags.shape} "
                         f"dtype {flags.dtype}")
    bad = (flags < 0) | ((flags.astype(np.int64) & ~ALL_FLAGS) != 0)
    if bad.any():
        f = int(np.argmax(bad))
        raise ValueError(f"{source}: flags: frame {f} has unknown bits in {int(flags[f])}; "
                         f"known bits: {FLAG_NAMES}")
    out["flags"] = flags.astype(np.uint32)
    rot, names = a.get("rotations"), a.get("bvh_joints")
    if rot is None:
        if names is not None:
            raise ValueError(f"{source}: bvh_joints: given without rotations")
        out["rotations"] = out["bvh_joints"] = None
        return out
    if names is None:
        if source != "write_joints":
            raise ValueError(f"{source}: rotations: given without bvh_joints")
        names = BVH_JOINTS
    names = np.asarray(names)
    if names.ndim != 1 or names.dtype.kind != "U" or len(set(names.tolist())) < len(names):
        raise ValueError(f"{source}: bvh_joints: expected (J,) distinct names, got {names!r}")
    out["rotations"] = as_array(rot, f"{source}: rotations", (F, len(names), 3, 3))
    out["bvh_joints"] = tuple(names.tolist())
    return out
