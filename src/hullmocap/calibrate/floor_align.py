"""Floor alignment: move a calibrated rig into the world hullmocap assumes (Z up, metres, the
floor at z = 0), for rigs whose world is something else, typically the first camera's frame
(anipose, aniposelib and Pose2Sim calibrations; ``calibrate rig`` without a floor frame).

Two sources of the floor, each with its assumption stated in the result (docs/calibration.md,
"Floor alignment"):

- :func:`align_floor_from_board`: a board lying flat on the floor, printed side up, seen by one
  or more cameras of the rig. The world becomes the one ``calibrate rig --floor-frame`` gives:
  origin at the board's corner 0, x along its rows, z up. With two or more cameras the corners
  are triangulated (and the board's size checks the rig's units); with one, the board pose
  comes from that camera alone (PnP).
- :func:`align_floor_from_cameras`: no board. The cameras are assumed to stand at about the
  same height above a level floor (a ring of tripods, wall mounts at one height) and to have
  no large roll: the plane through the camera centres is horizontal, the side their image +y
  axes (down) point to on average is down, and the floor lies ``camera_height`` below that
  plane. Origin below the centroid of the camera centres, x the first camera's image right
  made horizontal, y = z cross x (its horizontal forward). The fit's residuals (heights about
  the plane, the angle between the plane's normal and the cameras' mean up) are reported and
  warned about.

Both return a :class:`FloorAlignment` with the moved rig and the transform ``new_from_old``;
neither changes intrinsics.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from hullmocap.camera.model import Rig

from .rig import FLOOR_FROM_BOARD, board_pose, transform_rig

#: warn when a camera centre lies further than this from the plane fitted through them (m)
HEIGHT_SPREAD_WARN_M = 0.10
#: warn when the cameras' mean up vector is further than this from the plane's normal (deg)
TILT_WARN_DEG = 15.0
#: warn when the triangulated board is larger or smaller than the board string by this share
SCALE_WARN = 0.02


@dataclass(frozen=True)
class FloorAlignment:
    """The result of a floor alignment.

    Attributes
    ----------
    rig : Rig
        The cameras in the new world (Z up, floor z = 0, metres if the input was).
    new_from_old : (4, 4) float array
        ``x_new = R x_old + t`` (rigid; the units are not changed).
    method : str
        ``"board"`` or ``"cameras"``.
    assumption : str
        What the new world rests on, in words (for the user and the log).
    checks : dict str -> float
        ``"board"``: ``scale`` (triangulated board size / the board string's; NaN with one
        camera), ``rms_px`` (reprojection error of the board in the rig), ``cameras`` (how many
        saw it). ``"cameras"``: ``height_rms_m``, ``height_max_m`` (camera centres about their
        plane), ``tilt_deg`` (plane normal vs the cameras' mean up), ``roll_max_deg`` (largest
        angle between a camera's image x axis and the floor plane).
    warnings : tuple of str
        Doubts about the assumption (a camera far off the plane, a tilted mean up, a board whose
        size does not match the rig's units, cameras ending up below the floor).
    """

    rig: Rig
    new_from_old: np.ndarray
    method: str
    assumption: str
    checks: dict
    warnings: tuple[str, ...] = ()

    def summary(self) -> str:
        lines = [f"floor alignment from the {self.method}: {self.assumption}"]
        lines += [f"  {k}: {v:.4g}" for k, v in self.checks.items()]
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def camera_world(rig: Rig, atol: float = 1e-6) -> str | None:
    """The name of the camera whose frame is the rig's world (rotation identity, centre at the
    origin, to ``atol``), or None: such a world has y down, not Z up, and needs aligning."""
    for cam in _check_rig(rig):
        if np.allclose(cam.R_cam_world, np.eye(3), atol=atol) and np.allclose(
                cam.t_cam_world, 0, atol=atol):
            return cam.name
    return None


def _check_rig(rig) -> Rig:
    if not isinstance(rig, Rig):
        raise ValueError(f"rig: expected a Rig (Rig.load('calibration.toml')), got "
                         f"{type(rig).__name__}")
    return rig


def _frame(origin: np.ndarray, x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """new_from_old (4, 4) of the world with ``origin``, x axis and z axis (old coordinates)."""
    x = x - (x @ z) * z
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])               # rows: new axes in old coordinates
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, -R @ origin
    return T


def align_floor_from_cameras(rig: Rig, camera_height: float) -> FloorAlignment:
    """Align ``rig`` to Z up from its cameras' geometry (module docstring).

    Parameters
    ----------
    rig : Rig
        At least 3 cameras whose centres are not on one line.
    camera_height : float
        Mean height of the camera centres above the floor, in the rig's units (metres).

    Raises ValueError for fewer than 3 cameras, centres (nearly) on a line, or a height that is
    not a positive number."""
    rig = _check_rig(rig)
    if isinstance(camera_height, bool) or not isinstance(camera_height, (int, float)) \
            or not np.isfinite(camera_height) or camera_height <= 0:
        raise ValueError(f"camera_height: expected a positive number of metres (the cameras' "
                         f"mean height above the floor), got {camera_height!r}")
    if len(rig) < 3:
        raise ValueError(f"floor from the cameras needs at least 3 cameras, the rig has "
                         f"{len(rig)} ({', '.join(rig.names)}); use a board on the floor "
                         "(align_floor_from_board, --board/--image)")
    C = rig.centers
    m = C.mean(axis=0)
    _, s, Vt = np.linalg.svd(C - m)
    if s[1] < 0.05 * s[0]:
        raise ValueError(f"floor from the cameras: the camera centres lie (nearly) on one line "
                         f"(spread {s[0]:.3g} along it, {s[1]:.3g} across), so they do not fix a "
                         "plane; use a board on the floor (--board/--image)")
    n = Vt[2]
    up = -np.array([cam.R_cam_world[1] for cam in rig])     # world direction of image -y
    mean_up = up.mean(axis=0)
    if np.linalg.norm(mean_up) < 1e-9 or n @ mean_up == 0:
        raise ValueError("floor from the cameras: their image axes do not tell which side is up")
    n = n if n @ mean_up > 0 else -n
    h = (C - m) @ n
    tilt = float(np.degrees(np.arccos(np.clip(n @ mean_up / np.linalg.norm(mean_up), -1, 1))))
    roll = max(float(np.degrees(np.arcsin(min(1.0, abs(cam.R_cam_world[0] @ n))))) for cam in rig)
    origin = m - camera_height * n
    T = _frame(origin, rig[0].R_cam_world[0], n)
    warnings = []
    if np.abs(h).max() > HEIGHT_SPREAD_WARN_M:
        all_h = ", ".join(f"{c.name} {v:+.2f}" for c, v in zip(rig, h))
        warnings.append(f"cameras not at one height: {all_h} m from the plane through the "
                        "camera centres (a camera higher or lower than the others tilts the "
                        "plane), so the floor may not be level; use a board on the floor")
    if tilt > TILT_WARN_DEG:
        warnings.append(f"the cameras' mean up direction is {tilt:.1f} deg from the plane's "
                        "normal: cameras tilted or rolled, or not at one height? The floor may "
                        "be tilted; use a board on the floor")
    checks = {"height_rms_m": float(np.sqrt(np.mean(h ** 2))),
              "height_max_m": float(np.abs(h).max()), "tilt_deg": tilt, "roll_max_deg": roll}
    assumption = (f"cameras at one height, {camera_height:g} m above a level floor (the plane "
                  "through their centres is horizontal; up is the side opposite their image "
                  f"+y axes); origin below their centroid, x along {rig[0].name}'s image right "
                  "made horizontal")
    return FloorAlignment(transform_rig(rig, T), T, "cameras", assumption, checks, tuple(warnings))


def _corners(det: Any, n_points: int, label: str) -> tuple[np.ndarray, np.ndarray]:
    if det is None:
        raise ValueError(f"{label}: no board detected")
    if hasattr(det, "corners") and hasattr(det, "ids"):
        uv, ids = np.asarray(det.corners, float), np.asarray(det.ids, int)
    else:
        uv = np.asarray(det, float)
        if uv.shape != (n_points, 2):
            raise ValueError(f"{label}: expected a Detection or ({n_points}, 2) corner pixels, "
                             f"got shape {uv.shape}")
        ids = np.arange(n_points)
    if uv.ndim != 2 or uv.shape[1] != 2 or len(uv) != len(ids) or len(ids) < 4:
        raise ValueError(f"{label}: expected at least 4 corners (n, 2) with their ids, got "
                         f"{uv.shape} corners")
    return ids, uv


def _rigid_fit(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, float]:
    """B ~ s R A + t: the (4, 4) transform [R t] (the scale kept apart) and s."""
    ca, cb = A.mean(axis=0), B.mean(axis=0)
    U, S, Vt = np.linalg.svd((B - cb).T @ (A - ca))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = float((S * np.diag(D)).sum() / ((A - ca) ** 2).sum())
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, cb - s * R @ ca
    return T, s


def align_floor_from_board(rig: Rig, detections: Mapping[str, Any], board) -> FloorAlignment:
    """Align ``rig`` to the world of a board lying on the floor, printed side up (module
    docstring): origin at its corner 0, x along its rows, z up.

    Parameters
    ----------
    rig : Rig
    detections : mapping camera name -> detection
        Views of the floor board at one moment: a :class:`hullmocap.calibrate.boards.Detection` (or any
        object with ``corners`` (n, 2) and ``ids`` (n,)), or an (N, 2) array of all corners in
        order. Cameras without a view may be left out.
    board : object with ``object_points`` (N, 3), or an (N, 3) array (metres)

    Raises ValueError for unknown cameras, no usable view, a board pose that fits no view."""
    rig = _check_rig(rig)
    obj = np.asarray(getattr(board, "object_points", board), float)
    if obj.ndim != 2 or obj.shape[1] != 3 or len(obj) < 4:
        raise ValueError(f"board: expected object_points (N, 3) with N >= 4, got shape {obj.shape}")
    if not isinstance(detections, Mapping) or not detections:
        raise ValueError("detections: expected a mapping camera name -> detection of the floor "
                         f"board, got {detections!r}")
    unknown = [n for n in detections if n not in rig.names]
    if unknown:
        raise ValueError(f"detections: unknown cameras {unknown} (the rig has "
                         f"{', '.join(rig.names)})")
    views = {n: _corners(d, len(obj), f"camera {n!r}") for n, d in detections.items()
             if d is not None}
    if not views:
        raise ValueError(f"no camera sees the floor board (detections for {', '.join(detections)} "
                         "are all empty)")
    names = [n for n in rig.names if n in views]
    warnings = []
    if len(names) >= 2:
        uv = np.full((len(names), len(obj), 2), np.nan)
        for i, n in enumerate(names):
            ids, p = views[n]
            uv[i, ids] = p
        X = rig.triangulate(uv, cameras=names)
        ok = np.isfinite(X).all(axis=1)
        if ok.sum() < 4:
            raise ValueError(f"floor board: only {int(ok.sum())} corners seen by two or more of "
                             f"{', '.join(names)} (need 4); are the detections of one moment?")
        old_from_board, scale = _rigid_fit(obj[ok], X[ok])
        if abs(scale - 1) > SCALE_WARN:
            warnings.append(f"the board triangulates {scale:.4g} times its size: the rig is not "
                            "in the board's units (import it with --units) or the board string "
                            "is wrong")
    else:
        n = names[0]
        ids, p = views[n]
        T, err = board_pose(rig[n], obj[ids], p)
        if T is None:
            raise ValueError(f"camera {n!r}: no board pose fits its view of the floor board")
        E = np.eye(4)
        E[:3, :3], E[:3, 3] = rig[n].R_cam_world, rig[n].t_cam_world
        old_from_board, scale = np.linalg.inv(E) @ T, float("nan")
        warnings.append(f"the floor board is seen by {n} alone: its pose (and the floor) rests on "
                        "that camera's view only; a view from a second camera checks the units")
    # residuals of the board in the rig at the fitted pose
    X = (obj * (scale if np.isfinite(scale) else 1.0)) @ old_from_board[:3, :3].T \
        + old_from_board[:3, 3]
    err = np.concatenate([np.linalg.norm(rig[n].project(X[views[n][0]]) - views[n][1], axis=1)
                          for n in names])
    T = FLOOR_FROM_BOARD @ np.linalg.inv(old_from_board)    # rigid: the rig's units are kept
    out = transform_rig(rig, T)
    below = [c.name for c in out if c.center[2] < 0]
    if below:
        warnings.append(f"cameras {', '.join(below)} end up below the floor: does the board lie "
                        "printed side up?")
    checks = {"cameras": float(len(names)), "scale": scale,
              "rms_px": float(np.sqrt(np.mean(err ** 2)))}
    assumption = ("a board lying flat on the floor, printed side up, seen by "
                  f"{', '.join(names)}: origin at its corner 0, x along its rows, z up")
    return FloorAlignment(out, T, "board", assumption, checks, tuple(warnings))
