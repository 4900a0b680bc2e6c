"""calibration.toml v1: the camera tables of the layout anipose, aniposelib and Pose2Sim read
and write (``docs/formats.md``, "calibration.toml v1"), validated, as plain values.

:meth:`Rig.load <hullmocap.camera.model.Rig.load>`, :meth:`~hullmocap.camera.model.Rig.dump`,
:meth:`~hullmocap.camera.model.Rig.from_toml_dict` and
:meth:`~hullmocap.camera.model.Rig.to_toml_dict` build on this module; it knows nothing of
:class:`~hullmocap.camera.model.Camera`, so the two import in one direction only.
"""

from __future__ import annotations

from typing import Any, Iterable, NamedTuple

import numpy as np

from hullmocap.validate import (
    as_array,
    camera_matrix,
    distortion_coefficients,
    image_size,
    positive,
)

__all__ = ["FORMAT_VERSION", "HEADER", "CameraTable", "camera_tables", "toml_tables"]

FORMAT_VERSION = "calibration.toml v1"

_CAMERA_KEYS = ("matrix", "size", "distortions", "rotation", "translation")
HEADER = (f"{FORMAT_VERSION} (hullmocap): OpenCV pinhole cameras, pixels, metres.\n"
           "rotation: Rodrigues vector of R_cam_world; translation: t_cam_world;\n"
           "x_cam = R_cam_world @ x_world + t_cam_world. See docs/formats.md.")


class CameraTable(NamedTuple):
    """One camera table of a calibration.toml, validated: ``name``; ``K`` (3, 3) pixels;
    ``dist`` (0/4/5/8/12/14,) OpenCV coefficients; ``size`` (width, height) pixels; ``rvec``
    (3,) Rodrigues vector of R_cam_world; ``tvec`` (3,) t_cam_world, metres."""

    name: str
    K: np.ndarray
    dist: np.ndarray
    size: tuple[int, int]
    rvec: np.ndarray
    tvec: np.ndarray


def camera_tables(d: dict[str, Any], source: str = "<dict>",
                  units_scale: float = 1.0) -> list[CameraTable]:
    """The camera tables of parsed calibration.toml data, in file order (``source`` names it
    in errors; ``units_scale`` multiplies every translation, e.g. 0.001 for millimetres).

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
        cams.append(CameraTable(
            name, camera_matrix(t["matrix"], lab["matrix"]),
            distortion_coefficients(t["distortions"], lab["distortions"]),
            image_size(as_array(t["size"], lab["size"], (2,)), lab["size"]),
            as_array(t["rotation"], lab["rotation"], (3,)),
            as_array(t["translation"], lab["translation"], (3,)) * scale))
    if not cams:
        raise ValueError(f"{source}: no camera tables (a table with the keys "
                         f"{', '.join(_CAMERA_KEYS)})")
    return cams


def toml_tables(cameras: Iterable) -> dict[str, Any]:
    """The calibration.toml v1 tables ``cam_0``, ``cam_1``, ... of ``cameras`` (objects with
    ``name``, ``width``, ``height``, ``K``, ``dist``, ``rvec``, ``t_cam_world``: a
    :class:`~hullmocap.camera.model.Camera`), in order."""
    out = {}
    for i, c in enumerate(cameras):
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

