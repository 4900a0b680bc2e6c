"""calibration.toml v1: reading and writing a :class:`~hullmocap.camera.model.Rig`.

The layout is the one anipose, aniposelib and Pose2Sim read and write (``docs/formats.md``,
"calibration.toml v1"). :meth:`Rig.load`, :meth:`Rig.dump`, :meth:`Rig.from_toml_dict` and
:meth:`Rig.to_toml_dict` delegate here; callers may use either.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from hullmocap.checks import as_array, positive
from hullmocap.fileio import read_toml, write_toml

from .model import FORMAT_VERSION, Camera, Rig, _check_dist, _check_K, _check_size

__all__ = ["FORMAT_VERSION", "load_rig", "dump_rig", "rig_from_toml_dict", "rig_to_toml_dict"]

_CAMERA_KEYS = ("matrix", "size", "distortions", "rotation", "translation")
_HEADER = (f"{FORMAT_VERSION} (hullmocap): OpenCV pinhole cameras, pixels, metres.\n"
           "rotation: Rodrigues vector of R_cam_world; translation: t_cam_world;\n"
           "x_cam = R_cam_world @ x_world + t_cam_world. See docs/formats.md.")


def load_rig(path: str | os.PathLike, units_scale: float = 1.0) -> Rig:
    """Read a calibration.toml (ours, anipose's, aniposelib's or Pose2Sim's).

    ``units_scale`` multiplies every translation, converting a calibration made in other
    units to metres (0.001 for millimetres, the square size in metres for board units).
    Raises FileNotFoundError for a missing file, ValueError naming file, camera and key.
    """
    return rig_from_toml_dict(read_toml(path), source=str(path), units_scale=units_scale)


def rig_from_toml_dict(d: dict[str, Any], source: str = "<dict>", units_scale: float = 1.0) -> Rig:
    """Rig from parsed calibration.toml data (see :func:`load_rig`; ``source`` names it in errors).

    A camera is any table holding one of the keys matrix, size, distortions, rotation,
    translation; all five are then required. ``[metadata]``, other tables, and extra keys
    are ignored; ``name`` defaults to the table name; camera order is the file order.
    ``fisheye``, where present, must be a boolean, and false.
    """
    scale = positive(units_scale, "units_scale")
    if not isinstance(d, dict):
        raise ValueError(f"{source}: expected a table of camera tables, got {type(d).__name__} "
                         f"{d!r:.60}")
    cams = []
    for table, t in d.items():
        is_camera = isinstance(t, dict) and any(k in t for k in _CAMERA_KEYS)
        if not is_camera or table == "metadata":
            continue
        name = t.get("name", table)
        where = f"{source}: [{table}] camera {name}"
        if not isinstance(name, str) or not name:
            raise ValueError(f"{where}: key 'name': expected a non-empty string, got {name!r}")
        fisheye = t.get("fisheye", False)
        if not isinstance(fisheye, bool):
            raise ValueError(f"{where}: key 'fisheye': expected a TOML boolean (true or false), "
                             f"got {fisheye!r}")
        if fisheye:
            raise ValueError(f"{where}: fisheye calibration is not supported yet")
        for key in _CAMERA_KEYS:
            if key not in t:
                raise ValueError(f"{where}: missing key '{key}'")
        lab = {key: f"{where}: key '{key}'" for key in _CAMERA_KEYS}
        cams.append(Camera.from_rvec(
            name, _check_K(t["matrix"], lab["matrix"]),
            _check_dist(t["distortions"], lab["distortions"]),
            _check_size(as_array(t["size"], lab["size"], (2,)), lab["size"]),
            as_array(t["rotation"], lab["rotation"], (3,)),
            as_array(t["translation"], lab["translation"], (3,)) * scale))
    if not cams:
        raise ValueError(f"{source}: no camera tables (a table with the keys "
                         f"{', '.join(_CAMERA_KEYS)})")
    try:
        return Rig(tuple(cams))
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def rig_to_toml_dict(rig: Rig) -> dict[str, Any]:
    """The calibration.toml v1 tables ``cam_0``, ``cam_1``, ... of ``rig``, in rig order."""
    out = {}
    for i, c in enumerate(rig.cameras):
        dist = np.pad(c.dist, (0, 5 - len(c.dist))) if len(c.dist) <= 5 else c.dist
        out[f"cam_{i}"] = {
            "name": c.name,
            "size": [int(c.width), int(c.height)],
            "matrix": c.K.tolist(),
            "distortions": dist.tolist(),
            "rotation": c.rvec.tolist(),
            "translation": c.t_cam_world.tolist(),
            "fisheye": False,
        }
    return out


def dump_rig(rig: Rig, path: str | os.PathLike) -> None:
    """Write ``rig`` as calibration.toml v1 (atomically); :func:`load_rig` reads it back exactly."""
    write_toml(path, rig_to_toml_dict(rig), header=_HEADER)
