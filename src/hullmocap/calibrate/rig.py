"""Extrinsic calibration of a whole camera rig from a planar board seen by several cameras.

Steps (:func:`calibrate_rig`): each camera's board pose per frame by planar PnP (OpenCV IPPE,
refined); the pose of each pair of cameras that saw the board in the same frames, and a
maximum spanning tree of the camera graph (most shared frames) chaining every camera to the
reference; bundle adjustment of every camera (extrinsics, optionally intrinsics) and board
pose together (:mod:`hullmocap.calibrate.bundle`, robust loss ``soft_l1`` of ``f_scale_px``
pixels; views above ``outlier_px`` dropped and the adjustment run again); the world frame:
with ``floor_frame``, the board lying on the floor (origin at its corner 0, x along the board,
Z up, metres; several floor frames give a least-squares floor plane), else the reference
camera's frame (not Z up: :mod:`hullmocap.calibrate.floor_align`).

Frames are synchronized: frame ``f`` of every camera is the same instant. A symmetric board
(``Board.symmetric``) can be numbered from opposite ends by two cameras; its views are
renumbered to agree before the camera graph (``RigResult.renumbered``). In full:
docs/calibration.md section 7, "Calibrating the rig" and "Symmetric boards".
:func:`detect_in_folder` finds the board in every camera's video or image folder;
:func:`draw_rig_view` draws the world axes and the other cameras into a camera's image.
"""

from __future__ import annotations

import logging
import os
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import cv2
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, minimum_spanning_tree
from scipy.spatial.transform import Rotation

from hullmocap.camera.model import Camera, Rig
from hullmocap.validate import as_array

from .bundle import BundleProblem, adjust

log = logging.getLogger(__name__)

#: world_from_board of a board lying on the floor printed side up (board z points into the floor)
FLOOR_FROM_BOARD = np.diag([1.0, -1.0, -1.0, 1.0])


class RigCalibrationError(ValueError):
    """The detections cannot calibrate the rig; the message names the cameras and frames."""


@dataclass(frozen=True)
class RigResult:
    """What :func:`calibrate_rig` found.

    Attributes
    ----------
    rig : Rig
        Cameras in the order given, camera_from_world in the world described by ``world``.
    rms_px : dict camera -> float
        RMS reprojection error (pixels) over the camera's views used in the adjustment.
    views : dict camera -> int
        Number of that camera's views (frames) used.
    frames : tuple of int
        Frames used in the adjustment.
    world_from_board : dict frame -> (4, 4) float array
        The adjusted board pose of each frame used, metres.
    view_rms_px : dict (camera, frame) -> float
        RMS reprojection error of each view used.
    world : str
        How the world frame was chosen, in words.
    dropped : tuple of str
        One line per view left out (camera, frame and why).
    pair_views : dict (camera, camera) -> int
        Frames each pair of cameras saw together (the camera graph).
    renumbered : tuple of str
        Symmetric boards only: one line per view whose corners were numbered from the other
        end to agree with the other cameras of its frame (module docstring).
    """

    rig: Rig
    rms_px: dict[str, float]
    views: dict[str, int]
    frames: tuple[int, ...]
    world_from_board: dict[int, np.ndarray]
    view_rms_px: dict[tuple[str, int], float]
    world: str
    dropped: tuple[str, ...] = ()
    pair_views: dict[tuple[str, str], int] = field(default_factory=dict)
    renumbered: tuple[str, ...] = ()

    def summary(self) -> str:
        """A few lines for people: per camera views and RMS, the world, the dropped views."""
        lines = [f"world: {self.world}", f"{len(self.frames)} frames used"]
        for cam in self.rig:
            c = [round(v, 3) for v in cam.center.tolist()]
            lines.append(f"{cam.name}: {self.views[cam.name]} views, RMS "
                         f"{self.rms_px[cam.name]:.3f} px, centre {c} m")
        lines += [f"dropped: {d}" for d in self.dropped]
        if self.renumbered:
            lines.append(f"symmetric board: {len(self.renumbered)} views renumbered from the "
                         "other end to agree with the other cameras")
        return "\n".join(lines)


def calibrate_rig(detections: Mapping[str, Any], board, cameras=None, *,
                  image_sizes: Mapping[str, tuple[int, int]] | None = None,
                  refine_intrinsics: bool | None = None,
                  floor_frame: int | Sequence[int] | None = None,
                  reference: str | None = None, loss: str = "soft_l1", f_scale_px: float = 1.0,
                  min_corners: int = 6, outlier_px: float = 3.0,
                  symmetric: bool | None = None) -> RigResult:
    """Calibrate the extrinsics of a rig from board detections (see the module docstring).

    Parameters
    ----------
    detections : mapping camera name -> per-frame detections
        Per camera either a sequence (one entry per frame) or a mapping frame -> detection;
        a detection is None (board not found), an object with ``corners`` (n, 2) pixels and
        ``ids`` (n,) indices into ``board.object_points`` (:class:`hullmocap.calibrate.boards.Detection`),
        or an (n, 2) array of all the board's corners in order.
    board : object with ``object_points`` (N, 3) metres, or an (N, 3) array
        The board's points in its own frame (z = 0), e.g. :class:`hullmocap.calibrate.boards.Board`.
    cameras : Rig, sequence of Camera or mapping name -> Camera, optional
        Intrinsics (K, dist, size) of every camera; their extrinsics are ignored. Their order is
        the output order. Without it, each camera's intrinsics are first estimated from its own
        views (``calibrateCamera``, k1 k2) and the order is that of ``detections``.
    image_sizes : mapping name -> (width, height), optional
        When ``cameras`` is None: the image sizes (default: the detections' ``image_size``).
    refine_intrinsics : bool, optional
        Also adjust fx, fy, cx, cy, k1, k2 of every camera. Default: True without ``cameras``,
        False with.
    floor_frame : int or sequence of int, optional
        The frame (or frames) where the board lies on the floor, printed side up; defines the
        world (module docstring, step 4).
    reference : str, optional
        The camera held fixed during the adjustment and, without ``floor_frame``, the world
        (default: the first camera).
    loss, f_scale_px : str, float
        ``least_squares`` robust loss and its scale in pixels.
    min_corners : int
        Views with fewer corners are left out.
    outlier_px : float
        Views whose RMS reprojection error exceeds this (after PnP, and after the adjustment)
        are left out; after the adjustment the adjustment is then repeated once.
    symmetric : bool, optional
        The board looks the same turned half round (module docstring); default
        ``board.symmetric`` where the board has it, else False. Needs a full grid of
        ``cols x rows`` points (``board.cols``, ``board.rows``).

    Returns
    -------
    RigResult

    Raises
    ------
    RigCalibrationError (a ValueError)
        No board detected at all, a camera that never saw it usably, cameras that never saw it
        at the same time as the others (the groups are named), a floor frame without a
        detection, detections from images of another size than the camera's.
    ValueError
        Malformed arguments (named).
    """
    cams, names = _cameras_and_names(detections, cameras)
    obj = _object_points(board)
    floors = _floor_frames(floor_frame)
    if reference is not None and reference not in names:
        raise ValueError(f"reference: {reference!r} is not a camera ({', '.join(names)})")
    ref = 0 if reference is None else names.index(reference)
    if isinstance(min_corners, bool) or not isinstance(min_corners, (int, np.integer)) or min_corners < 4:
        raise ValueError(f"min_corners: expected an integer >= 4, got {min_corners!r}")
    if not (isinstance(outlier_px, (int, float)) and outlier_px > 0):
        raise ValueError(f"outlier_px: expected a positive number of pixels, got {outlier_px!r}")
    if refine_intrinsics is None:
        refine_intrinsics = cams is None
    views, counts, det_sizes, dropped = _views(detections, names, len(obj), int(min_corners))
    _check_seen(views, counts, names)
    if cams is None:
        cams = []
        for c, n in enumerate(names):
            size = _image_size(n, image_sizes, det_sizes[n])
            own = [views[k] for k in sorted(views) if k[0] == c]
            cams.append(_initial_intrinsics(n, size, own, obj))
    _check_sizes(cams, det_sizes, views)

    # 1. board pose per view
    views, T_cam_board = _board_poses(views, cams, obj, names, outlier_px, dropped)
    _check_seen(views, counts, names)
    if symmetric is None:
        symmetric = bool(getattr(board, "symmetric", False))
    renumbered = []
    if symmetric:
        renumbered = _resolve_symmetric(views, T_cam_board, obj, names)
    # 2. camera graph, initial camera and board poses
    shared, T_cam_ref, T_ref_board = _initial_poses(views, T_cam_board, ref, floors, names)
    # 3. bundle adjustment, again without the outlier views if there are any
    prob, x, T_cam_ref, intr, frames = _adjust_rig(
        cams, ref, views, obj, T_cam_ref, T_ref_board, counts, names, floors, refine_intrinsics,
        loss, f_scale_px, outlier_px, dropped)
    res = prob.residuals(x)
    vrms = prob.view_rms(res)
    # 4. the world frame, and the cameras in it
    T_ref_world, world = _world_frame(obj, T_ref_board, floors, names[ref])
    rig = _rig_in_world(cams, T_cam_ref, T_ref_world, prob, intr if refine_intrinsics else None)
    if floors and np.any(rig.centers[:, 2] < 0):
        log.warning("cameras %s are below the floor: does the board in frame %d lie printed "
                    "side up?", ", ".join(c.name for c in rig if c.center[2] < 0), floors[0])
    sq = (res.reshape(-1, 2) ** 2).sum(axis=1)
    rms = {n: float(np.sqrt(sq[prob.o_cam == c].mean())) if (prob.o_cam == c).any() else float("nan")
           for c, n in enumerate(names)}
    W = _inv(T_ref_world)
    pairs = {(names[a], names[b]): int(shared[a, b]) for a in range(len(names))
             for b in range(a + 1, len(names)) if shared[a, b]}
    return RigResult(
        rig=rig, rms_px=rms, views={n: sum(k[0] == c for k in prob.keys) for c, n in enumerate(names)},
        frames=tuple(frames), world_from_board={f: W @ T_ref_board[f] for f in frames},
        view_rms_px={(names[k[0]], k[1]): float(e) for k, e in zip(prob.keys, vrms)},
        world=world, dropped=tuple(dropped), pair_views=pairs, renumbered=tuple(renumbered))


# -- the steps --------------------------------------------------------------------------------

def _board_poses(views, cams, obj, names, outlier_px: float, dropped: list[str]):
    """Step 1: each view's camera_from_board (4, 4) by PnP; the views without one that fits
    within ``outlier_px`` are dropped (the reasons appended to ``dropped``). Returns (the
    views kept, their poses by (camera, frame))."""
    T_cam_board = {}
    for key, (ids, uv) in sorted(views.items()):
        T, err = board_pose(cams[key[0]], obj[ids], uv)
        if T is None or err > outlier_px:
            dropped.append(f"camera {names[key[0]]!r}, frame {key[1]}: no board pose fits "
                           f"(PnP RMS {err:.2f} px)")
            continue
        T_cam_board[key] = T
    return {k: v for k, v in views.items() if k in T_cam_board}, T_cam_board


def _initial_poses(views, T_cam_board, ref: int, floors, names):
    """Step 2: the camera graph (views shared, (C, C)), each camera's camera_from_ref (4, 4)
    chained through it, and each frame's ref_from_board (4, 4), the mean over the cameras
    that saw it. Raises RigCalibrationError for cameras not connected to the others, or a
    floor frame no camera saw."""
    by_frame = _by_frame(views)
    shared = _shared_frames(by_frame, len(names))
    _check_connected(shared, names)
    T_cam_ref = _chain(shared, T_cam_board, by_frame, ref)
    for f in floors:
        if f not in by_frame:
            raise RigCalibrationError(
                f"floor frame {f}: no camera detected the board there (or its views were "
                f"dropped); frames with detections: {_ranges(sorted(by_frame))}")
    T_ref_board = {f: _mean_pose([_inv(T_cam_ref[c]) @ T_cam_board[(c, f)] for c in cs])
                   for f, cs in by_frame.items()}
    return shared, T_cam_ref, T_ref_board


def _adjust_rig(cams, ref: int, views, obj, T_cam_ref, T_ref_board, counts, names, floors,
                refine_intrinsics: bool, loss: str, f_scale_px: float, outlier_px: float,
                dropped: list[str]):
    """Step 3: the bundle adjustment, repeated once without the views whose RMS exceeds
    ``outlier_px`` (the reasons appended to ``dropped``); ``T_ref_board`` is updated in place.
    Returns (the problem, its solution, camera_from_ref per camera, the intrinsics
    (C, 6) fx fy cx cy k1 k2, the frames adjusted)."""
    obs = dict(views)
    for attempt in range(2):
        frames = sorted(f for f, cs in _by_frame(obs).items()
                        if len(cs) >= 2 or refine_intrinsics or f in floors)
        _check_seen({k: None for k in obs if k[1] in frames}, counts, names)
        prob = BundleProblem(cams, ref, frames, obs, obj, refine_intrinsics)
        x = adjust(prob, prob.pack(T_cam_ref, T_ref_board), loss, f_scale_px)
        T_cam_ref, fitted, intr = prob.poses(x)
        T_ref_board.update(fitted)
        vrms = prob.view_rms(prob.residuals(x))
        bad = [(k, e) for k, e in zip(prob.keys, vrms) if e > outlier_px]
        if not bad or attempt == 1:
            break
        for k, e in bad:
            dropped.append(f"camera {names[k[0]]!r}, frame {k[1]}: RMS {e:.2f} px after the "
                           f"adjustment (outlier_px {outlier_px:g})")
            del obs[k]
        lost = [f for f in floors if f not in _by_frame(obs)]
        if lost:
            raise RigCalibrationError(f"floor frame {lost[0]}: every view of it was dropped as "
                                      "an outlier (see the dropped views)")
        _check_connected(_shared_frames(_by_frame(obs), len(names)), names)
    return prob, x, T_cam_ref, intr, frames


def _world_frame(obj, T_ref_board, floors, ref_name: str) -> tuple[np.ndarray, str]:
    """Step 4: ref_from_world (4, 4), from the board on the floor in ``floors`` or, without
    any, the reference camera's own frame; and the world's description."""
    if floors:
        T_ref_world = _floor_world(obj, [T_ref_board[f] for f in floors])
        world = (f"the board on the floor in frame {floors[0]}: origin at its corner 0, x along "
                 "its rows, z up, metres")
        if len(floors) > 1:
            world += f"; floor plane through the boards of frames {', '.join(map(str, floors))}"
        return T_ref_world, world
    return np.eye(4), (f"camera {ref_name!r}: origin at its centre, its axes (z forward, y down), "
                       "metres; not Z up (no floor frame; hullmocap calibrate align re-aligns it)")


def _rig_in_world(cams, T_cam_ref, T_ref_world, prob: BundleProblem, intr) -> Rig:
    """The cameras with their extrinsics in the world, and the adjusted intrinsics ``intr``
    (C, 6) where given (else their own)."""
    out = []
    for c, cam in enumerate(cams):
        K, dist = cam.K, cam.dist
        if intr is not None:
            K = np.array([[intr[c, 0], 0, intr[c, 2]], [0, intr[c, 1], intr[c, 3]], [0, 0, 1]])
            dist = prob.dist[c].copy()
            dist[:2] = intr[c, 4:6]
        E = T_cam_ref[c] @ T_ref_world
        out.append(Camera(cam.name, K, dist, cam.size, E[:3, :3], E[:3, 3]))
    return Rig(tuple(out))


# -- inputs -----------------------------------------------------------------------------------

def _cameras_and_names(detections, cameras) -> tuple[list[Camera] | None, list[str]]:
    if not isinstance(detections, Mapping) or not detections:
        raise ValueError(f"detections: expected a mapping camera name -> per-frame detections, "
                         f"got {type(detections).__name__}")
    cams = None
    if cameras is not None:
        if isinstance(cameras, Mapping):
            cams = [c if not isinstance(c, Camera) or c.name == k else
                    Camera(str(k), c.K, c.dist, c.size, c.R_cam_world, c.t_cam_world)
                    for k, c in cameras.items()]
        elif isinstance(cameras, (Rig, Sequence)) and not isinstance(cameras, str):
            cams = list(cameras)
        if not cams or not all(isinstance(c, Camera) for c in cams):
            raise ValueError(f"cameras: expected a Rig, a sequence of Camera or a mapping name -> "
                             f"Camera, got {cameras!r}")
        for c in cams:
            if len(c.dist) > 12:
                raise ValueError(f"camera {c.name!r}: the tilted-sensor distortion (14 "
                                 "coefficients) is not supported by the rig calibration")
    names = [c.name for c in cams] if cams is not None else [str(k) for k in detections]
    missing = [n for n in names if n not in detections]
    extra = [str(k) for k in detections if k not in names]
    if missing or extra:
        raise ValueError("detections: expected one entry per camera (" + ", ".join(names) + "); "
                         + "; ".join(([f"missing {', '.join(missing)}"] if missing else [])
                                     + ([f"not among the cameras: {', '.join(extra)}"] if extra else [])))
    if len(names) < 2:
        raise ValueError(f"detections: a rig needs at least 2 cameras, got {len(names)} ({', '.join(names)})")
    return cams, names


def _object_points(board) -> np.ndarray:
    pts = as_array(getattr(board, "object_points", board), "board.object_points", (None, 3))
    if len(pts) < 4:
        raise ValueError(f"board.object_points: expected at least 4 points, got {len(pts)}")
    if np.abs(pts[:, 2]).max() > 1e-9 * max(np.ptp(pts), 1.0):
        raise ValueError("board.object_points: expected a planar board (z = 0 for every point)")
    return pts


def _floor_frames(floor_frame) -> list[int]:
    if floor_frame is None:
        return []
    items = [floor_frame] if np.ndim(floor_frame) == 0 else list(floor_frame)
    for f in items:
        if isinstance(f, (bool, np.bool_)) or not isinstance(f, (int, np.integer)) or f < 0:
            raise ValueError(f"floor_frame: expected a frame number (integer >= 0) or a sequence "
                             f"of them, got {floor_frame!r}")
    if len(set(items)) != len(items):
        raise ValueError(f"floor_frame: a frame listed twice in {floor_frame!r}")
    return [int(f) for f in items]


def _views(detections, names: Sequence[str], n_points: int, min_corners: int):
    """Returns (camera index, frame) -> (ids (n,), uv (n, 2)); frames per camera; per camera
    {frame: (width, height)} of the detections that carry ``image_size``; dropped lines."""
    views, counts, sizes, dropped = {}, {}, {}, []
    for c, name in enumerate(names):
        per = detections[name]
        if isinstance(per, Mapping):
            items = list(per.items())
        elif isinstance(per, Sequence) and not isinstance(per, (str, bytes)):
            items = list(enumerate(per))
        else:
            raise ValueError(f"detections[{name!r}]: expected a sequence of detections (one per "
                             f"frame, None where the board was not found) or a mapping frame -> "
                             f"detection, got {type(per).__name__}")
        counts[name], sizes[name] = len(items), {}
        for f, det in items:
            if isinstance(f, (bool, np.bool_)) or not isinstance(f, (int, np.integer)) or f < 0:
                raise ValueError(f"detections[{name!r}]: frame keys must be integers >= 0, got {f!r}")
            if det is None:
                continue
            where = f"camera {name!r}, frame {f}"
            try:
                uv = np.asarray(getattr(det, "corners", det), dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"{where}: corners: expected numbers (n, 2), got {det!r}") from None
            uv = as_array(uv.reshape(-1, 2) if uv.ndim == 3 else uv, f"{where}: corners", (None, 2))
            ids = getattr(det, "ids", None)
            ids = np.arange(len(uv)) if ids is None else np.ravel(np.asarray(ids))
            if ids.dtype.kind not in "iu" or len(ids) != len(uv):
                raise ValueError(f"{where}: ids: expected {len(uv)} integers (one per corner), "
                                 f"got {ids.tolist()!r}")
            if len(ids) and (ids.min() < 0 or ids.max() >= n_points or len(np.unique(ids)) != len(ids)):
                raise ValueError(f"{where}: ids: expected distinct board point indices in "
                                 f"[0, {n_points}), got {ids.tolist()}")
            if getattr(det, "image_size", None) is not None:
                sizes[name][int(f)] = tuple(int(v) for v in det.image_size)
            if len(uv) < min_corners:
                dropped.append(f"{where}: {len(uv)} corners, fewer than min_corners = {min_corners}")
                continue
            views[(c, int(f))] = (ids.astype(int), uv)
    return views, counts, sizes, dropped


def _image_size(name: str, image_sizes, det_sizes: Mapping[int, tuple[int, int]]) -> tuple[int, int]:
    if image_sizes is not None and name in image_sizes:
        return tuple(int(v) for v in image_sizes[name])
    found = sorted(set(det_sizes.values()))
    if len(found) == 1:
        return found[0]
    if not found:
        raise ValueError(f"image_sizes: no image size for camera {name!r} (give the cameras' "
                         "intrinsics, or image_sizes, or detections carrying image_size)")
    raise RigCalibrationError(f"camera {name!r}: images of mixed sizes: " + _list_sizes(det_sizes))


def _list_sizes(det_sizes: Mapping[int, tuple[int, int]]) -> str:
    by: dict[tuple[int, int], list[int]] = {}
    for f, s in sorted(det_sizes.items()):
        by.setdefault(s, []).append(f)
    return "; ".join(f"{w}x{h} in frames {_ranges(fs)}" for (w, h), fs in by.items())


def _check_sizes(cams: Sequence[Camera], det_sizes, views) -> None:
    """RigCalibrationError for detections in images of another size than their camera's, or
    corners outside the camera's image."""
    for c, cam in enumerate(cams):
        other = {f: s for f, s in det_sizes[cam.name].items() if s != cam.size}
        if other:
            raise RigCalibrationError(
                f"camera {cam.name!r}: its intrinsics are for {cam.width}x{cam.height} images, "
                f"but the board was detected in " + _list_sizes(other))
        w, h = cam.size
        for (ci, f), (_, uv) in views.items():
            if ci == c and not ((uv >= -0.5).all() and (uv[:, 0] <= w - 0.5).all()
                                and (uv[:, 1] <= h - 0.5).all()):
                raise RigCalibrationError(
                    f"camera {cam.name!r}, frame {f}: corners outside its {w}x{h} image "
                    "(intrinsics of another camera or image size?)")


def _initial_intrinsics(name: str, size, obs: list[tuple[np.ndarray, np.ndarray]],
                        obj: np.ndarray) -> Camera:
    """A first guess of a camera's intrinsics from its own views (OpenCV ``calibrateCamera``
    with k1, k2 only), or RigCalibrationError naming the camera."""
    if len(obs) < 3:
        raise RigCalibrationError(
            f"camera {name!r}: {len(obs)} views of the board, too few to estimate its intrinsics "
            "(at least 3 at different angles; or give its intrinsics, --intrinsics)")
    w, h = size
    f0 = 1.2 * max(w, h)
    K0 = np.array([[f0, 0, (w - 1) / 2], [0, f0, (h - 1) / 2], [0, 0, 1]])
    flags = cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3
    objs = [obj[ids].astype(np.float32) for ids, _ in obs]
    imgs = [uv.astype(np.float32).reshape(-1, 1, 2) for _, uv in obs]
    try:
        _, K, dist, _, _ = cv2.calibrateCamera(objs, imgs, (w, h), K0, np.zeros(5), flags=flags)
    except cv2.error as exc:
        last = str(exc).strip().splitlines()[-1]
        raise RigCalibrationError(f"camera {name!r}: intrinsics from its {len(obs)} views failed "
                                  f"(OpenCV: {last}); give its intrinsics (--intrinsics)") from None
    if not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise RigCalibrationError(f"camera {name!r}: intrinsics from its {len(obs)} views are not "
                                  "usable; give its intrinsics (--intrinsics)")
    K[0, 1] = 0.0
    return Camera(name, K, np.ravel(dist)[:5], (w, h), np.eye(3), np.zeros(3))


# -- initial poses ----------------------------------------------------------------------------

def _pose(rvec, tvec) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, float).reshape(3))[0]
    T[:3, 3] = np.ravel(tvec)
    return T


def _inv(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def board_pose(cam: Camera, obj: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray | None, float]:
    """camera_from_board (4, 4) and RMS px of one view: planar PnP (IPPE, both solutions
    refined by LM, the better one in front of the camera); (None, inf) if none."""
    o = np.ascontiguousarray(obj, np.float64).reshape(-1, 1, 3)
    p = np.ascontiguousarray(uv, np.float64).reshape(-1, 1, 2)
    best, best_err = None, np.inf
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(o, p, cam.K, cam.dist, flags=cv2.SOLVEPNP_IPPE)
        for r, t in zip(rvecs[:n], tvecs[:n]):
            r, t = cv2.solvePnPRefineLM(o, p, cam.K, cam.dist, r.copy(), t.copy())
            proj = cv2.projectPoints(o, r, t, cam.K, cam.dist)[0].reshape(-1, 2)
            err = float(np.sqrt(np.mean(np.sum((proj - uv) ** 2, axis=1))))
            if err < best_err and t[2, 0] > 0:
                best, best_err = _pose(r, t), err
    except cv2.error:
        pass
    return best, best_err


def _mean_pose(Ts: Sequence[np.ndarray]) -> np.ndarray:
    """Robust mean of rigid transforms (4, 4): the mean of those within 3 median deviations
    (at least 2 degrees, 1e-9 in translation) of the first mean."""
    Ts = np.asarray(Ts)
    rot = Rotation.from_matrix(Ts[:, :3, :3])
    ang = (rot * rot.mean().inv()).magnitude()
    t = Ts[:, :3, 3]
    dt = np.linalg.norm(t - np.median(t, axis=0), axis=1)
    keep = (ang <= max(3 * np.median(ang), np.radians(2))) & (dt <= max(3 * np.median(dt), 1e-9))
    if not keep.any():
        keep[:] = True
    out = np.eye(4)
    out[:3, :3] = rot[keep].mean().as_matrix()
    out[:3, 3] = t[keep].mean(axis=0)
    return out


def _by_frame(views) -> dict[int, list[int]]:
    out: dict[int, list[int]] = {}
    for c, f in sorted(views):
        out.setdefault(f, []).append(c)
    return out


def _shared_frames(by_frame, n: int) -> np.ndarray:
    """(C, C) int: frames in which both cameras saw the board."""
    shared = np.zeros((n, n), int)
    for cs in by_frame.values():
        idx = np.array(cs)
        shared[np.ix_(idx, idx)] += 1
    np.fill_diagonal(shared, 0)
    return shared


def _check_connected(shared: np.ndarray, names: Sequence[str]) -> None:
    n_comp, label = connected_components(csr_matrix(shared > 0), directed=False)
    if n_comp == 1:
        return
    groups = [[names[c] for c in range(len(names)) if label[c] == g] for g in range(n_comp)]
    alone = [g[0] for g in groups if len(g) == 1]
    text = " and ".join("{" + ", ".join(g) + "}" for g in groups)
    hint = (f" ({', '.join(alone)} never saw the board in a frame where another camera saw it "
            "too)") if alone else ""
    raise RigCalibrationError(
        f"the camera graph is disconnected: {n_comp} groups of cameras never saw the board in "
        f"the same frame: {text}{hint}. Record frames where a camera of each group sees the "
        "board at the same time")


def _chain(shared: np.ndarray, T_cam_board, by_frame, ref: int) -> dict[int, np.ndarray]:
    """camera_from_ref (4, 4) of every camera, along a maximum spanning tree of shared frames."""
    weight = np.where(shared > 0, shared.max() + 1 - shared, 0).astype(float)
    tree = minimum_spanning_tree(csr_matrix(weight)).toarray()
    tree = (tree + tree.T) > 0
    T_cam_ref = {ref: np.eye(4)}
    queue = deque([ref])
    while queue:
        a = queue.popleft()
        for b in np.flatnonzero(tree[a]):
            if b in T_cam_ref:
                continue
            rel = [T_cam_board[(b, f)] @ _inv(T_cam_board[(a, f)])            # b_from_a
                   for f, cs in by_frame.items() if a in cs and b in cs]
            T_cam_ref[int(b)] = _mean_pose(rel) @ T_cam_ref[a]
            queue.append(int(b))
    return T_cam_ref


def _half_turn(obj: np.ndarray) -> np.ndarray:
    """(4, 4) board_from_board turning a symmetric grid half round about its centre: point k
    goes to point N-1-k (row-major grid)."""
    c = (obj[0] + obj[-1]) / 2
    F = np.diag([-1.0, -1.0, 1.0, 1.0])
    F[:2, 3] = 2 * c[:2]
    if not np.allclose(obj[::-1] @ F[:3, :3].T + F[:3, 3], obj, atol=1e-9 * max(1.0, np.abs(obj).max())):
        raise ValueError("symmetric: the board points are not a grid symmetric under a half "
                         "turn (point k -> N-1-k); give symmetric=False")
    return F


def _resolve_symmetric(views, T_cam_board, obj: np.ndarray, names) -> list[str]:
    """Renumber views of a symmetric board (in place: ``views`` and ``T_cam_board``) so that
    every camera of a frame numbers the corners alike (module docstring). Returns a line per
    renumbered view."""
    F = _half_turn(obj)
    N = len(obj)
    by_frame = _by_frame(views)
    C = len(names)
    # per pair: the relative pose most frames agree on, and each frame's parity under it
    parity: dict[tuple[int, int], dict[int, int]] = {}
    support = np.zeros((C, C), int)
    for a in range(C):
        for b in range(a + 1, C):
            fs = [f for f, cs in by_frame.items() if a in cs and b in cs]
            if len(fs) < 2:
                continue
            hyp = [(f, p, T_cam_board[(b, f)] @ (F if p else np.eye(4)) @ _inv(T_cam_board[(a, f)]))
                   for f in fs for p in (0, 1)]                               # b_from_a

            def near(A, B):
                ang = np.degrees(np.arccos(np.clip((np.trace(A[:3, :3] @ B[:3, :3].T) - 1) / 2, -1, 1)))
                d = np.linalg.norm(A[:3, 3] - B[:3, 3])
                return ang < 3.0 and d < 0.05 * max(np.linalg.norm(A[:3, 3]), 1e-9)

            votes = [sum(near(h[2], g[2]) for g in hyp) for h in hyp]
            best = hyp[int(np.argmax(votes))][2]
            if max(votes) < 2:
                continue
            par = {}
            for f, p, T in hyp:
                if near(T, best) and f not in par:
                    par[f] = p
            parity[a, b] = par
            support[a, b] = support[b, a] = len(par)
    out = []
    for f, cs in sorted(by_frame.items()):
        flip = {cs[0]: 0}
        queue = deque([cs[0]])
        while queue:                                  # strongest pairs first would be nicer;
            a = queue.popleft()                       # any consistent path will do here
            for b in sorted(cs, key=lambda b: -support[a, b]):
                if b in flip:
                    continue
                key = (min(a, b), max(a, b))
                if f in parity.get(key, {}):
                    flip[b] = flip[a] ^ parity[key][f]
                    queue.append(b)
        for c in cs:
            if flip.get(c, 0):
                ids, uv = views[(c, f)]
                views[(c, f)] = (N - 1 - ids, uv)
                T_cam_board[(c, f)] = T_cam_board[(c, f)] @ F
                out.append(f"camera {names[c]!r}, frame {f}")
    return out


def _floor_world(obj: np.ndarray, T_ref_boards: Sequence[np.ndarray]) -> np.ndarray:
    """ref_from_world (4, 4) of boards lying on the floor (module docstring, step 4)."""
    first = T_ref_boards[0] @ FLOOR_FROM_BOARD            # FLOOR_FROM_BOARD is its own inverse
    if len(T_ref_boards) == 1:
        return first
    X = np.concatenate([obj @ T[:3, :3].T + T[:3, 3] for T in T_ref_boards])
    m = X.mean(axis=0)
    n = np.linalg.svd(X - m)[2][2]
    n = n if n @ first[:3, 2] > 0 else -n
    o = first[:3, 3] - ((first[:3, 3] - m) @ n) * n
    x = first[:3, 0] - (first[:3, 0] @ n) * n
    x /= np.linalg.norm(x)
    out = np.eye(4)
    out[:3, :3] = np.column_stack([x, np.cross(n, x), n])
    out[:3, 3] = o
    return out


# -- messages ---------------------------------------------------------------------------------

def _ranges(frames: Sequence[int]) -> str:
    """'0-4, 7, 9-10' for [0, 1, 2, 3, 4, 7, 9, 10] (at most 12 runs listed)."""
    if not frames:
        return "none"
    runs, start, prev = [], frames[0], frames[0]
    for f in list(frames[1:]) + [None]:
        if f is not None and f == prev + 1:
            prev = f
            continue
        runs.append(f"{start}" if start == prev else f"{start}-{prev}")
        if f is not None:
            start = prev = f
    more = f", ... ({len(runs) - 12} more runs)" if len(runs) > 12 else ""
    return ", ".join(runs[:12]) + more


def _check_seen(views, counts: Mapping[str, int], names: Sequence[str]) -> None:
    """RigCalibrationError when no camera or only some cameras have usable views."""
    per = {n: sorted(f for c, f in views if names[c] == n) for n in names}
    seen = [n for n in names if per[n]]
    if not seen:
        frames = ", ".join(f"{n} {counts[n]}" for n in names)
        raise RigCalibrationError(
            f"no board detected in any frame of any camera (frames examined: {frames}); check "
            "the board string (a checkerboard counts inner corners, COLSxROWS) and that the "
            "board is in view")
    if len(seen) == 1:
        n = seen[0]
        raise RigCalibrationError(
            f"the board was found only in camera {n!r} (frames {_ranges(per[n])}); no usable "
            f"detection in {', '.join(m for m in names if m != n)}. Every camera must see the "
            "board at the same time as another camera")
    unseen = [n for n in names if not per[n]]
    if unseen:
        raise RigCalibrationError(
            f"no usable board detection in camera{'s' if len(unseen) > 1 else ''} "
            + ", ".join(f"{n} ({counts[n]} frames)" for n in unseen) + "; found in "
            + ", ".join(f"{n} (frames {_ranges(per[n])})" for n in seen))


# -- re-expressing and drawing a rig ----------------------------------------------------------

def transform_rig(rig: Rig, new_from_old: np.ndarray) -> Rig:
    """The same cameras in another world frame: ``new_from_old`` (4, 4) maps old world
    coordinates to new ones (``x_new = R x_old + t``); intrinsics unchanged."""
    T = as_array(new_from_old, "new_from_old", (4, 4))
    old_from_new = _inv(T)
    cams = []
    for cam in rig:
        E = np.eye(4)
        E[:3, :3], E[:3, 3] = cam.R_cam_world, cam.t_cam_world
        E = E @ old_from_new
        cams.append(Camera(cam.name, cam.K, cam.dist, cam.size, E[:3, :3], E[:3, 3]))
    return Rig(tuple(cams))


def _segment(cam: Camera, a: np.ndarray, b: np.ndarray, n: int = 24) -> np.ndarray | None:
    """Pixels (m, 2) of the world segment a-b clipped to z_cam > 0.05 m (sampled: distortion
    bends lines), or None when none of it is in front of the camera."""
    za, zb = cam.to_camera(np.stack([a, b]))[:, 2]
    lo, hi = 0.0, 1.0
    if za <= 0.05 and zb <= 0.05:
        return None
    if za <= 0.05:
        lo = (0.05 - za) / (zb - za)
    elif zb <= 0.05:
        hi = (0.05 - za) / (zb - za)
    s = np.linspace(lo, hi, n)[:, None]
    uv = cam.project(a + s * (b - a))
    return uv[np.isfinite(uv).all(axis=1) & (np.abs(uv) < 1e5).all(axis=1)]


def draw_rig_view(rig: Rig, camera: str | int, image: np.ndarray, axis_length: float = 0.5) -> np.ndarray:
    """A copy of ``image`` (H, W, 3) uint8 BGR of ``camera`` with the world axes (x red, y green,
    z blue, ``axis_length`` metres from the origin) and the other cameras' centres (circles with
    their names) drawn in. Anything behind the camera is left out."""
    cam = rig[camera]
    img = as_array(image, "image", (cam.height, cam.width, 3), dtype=np.uint8).copy()
    scale = max(1, round(max(cam.size) / 640))
    o = np.zeros(3)
    for axis, colour, label in ((0, (0, 0, 255), "x"), (1, (0, 200, 0), "y"), (2, (255, 0, 0), "z")):
        end = np.zeros(3)
        end[axis] = axis_length
        uv = _segment(cam, o, end)
        if uv is None or len(uv) < 2:
            continue
        pts = np.round(uv * 16).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], False, colour, 2 * scale, cv2.LINE_AA, shift=4)
        tip = uv[-1]
        cv2.putText(img, label, (int(tip[0]) + 3, int(tip[1]) - 3), cv2.FONT_HERSHEY_SIMPLEX,
                    0.4 * scale, colour, scale, cv2.LINE_AA)
    for other in rig:
        if other.name == cam.name:
            continue
        uv = cam.project(other.center[None])[0]
        if not np.isfinite(uv).all() or np.any(np.abs(uv) > 1e5):
            continue
        p = (int(round(uv[0])), int(round(uv[1])))
        cv2.circle(img, p, 5 * scale, (0, 255, 255), scale, cv2.LINE_AA)
        cv2.putText(img, other.name, (p[0] + 6 * scale, p[1] - 4 * scale), cv2.FONT_HERSHEY_SIMPLEX,
                    0.4 * scale, (0, 255, 255), scale, cv2.LINE_AA)
    return img


def write_rig_views(rig: Rig, images: Mapping[str, np.ndarray], folder: str | os.PathLike,
                    axis_length: float = 0.5) -> list[Path]:
    """Write :func:`draw_rig_view` of each camera in ``images`` (name -> image) as
    ``folder/<cam>.png``; returns the paths."""
    from hullmocap.fileio import atomic_write_bytes
    folder = Path(folder)
    paths = []
    for name, image in images.items():
        ok, buf = cv2.imencode(".png", draw_rig_view(rig, name, image, axis_length))
        if not ok:
            raise RuntimeError(f"camera {name!r}: PNG encoding failed")
        path = folder / f"{name}.png"
        atomic_write_bytes(path, buf.tobytes())
        paths.append(path)
    return paths


# -- detections from a folder of videos -------------------------------------------------------

@dataclass(frozen=True)
class FolderDetections:
    """The board found in every camera's frames (:func:`detect_in_folder`).

    ``names``: cameras in order; ``detections``: name -> {frame: Detection or None} for every
    frame examined (None: no board found); ``sizes``: name -> (width, height); ``frames``: the frames examined
    (the same for every camera); ``sources``: name -> path of the video or image folder.
    """

    names: tuple[str, ...]
    detections: dict[str, dict[int, Any]]
    sizes: dict[str, tuple[int, int]]
    frames: tuple[int, ...]
    sources: dict[str, Path]

    def read(self, name: str, frame: int) -> np.ndarray:
        """Frame ``frame`` of camera ``name``: (H, W, 3) uint8 BGR."""
        from hullmocap.capture.sources import open_source
        with open_source(self.sources[name]) as src:
            return src.read(frame)


def camera_sources(videos_dir: str | os.PathLike, names: Sequence[str] | None = None) -> dict[str, Path]:
    """name -> source path in ``videos_dir``: ``<name>.mp4`` (or another video extension) or
    an image folder ``<name>/``. Without ``names``, every video and non-hidden folder there,
    sorted by name."""
    from hullmocap.capture.sources import VIDEO_EXTENSIONS
    d = Path(videos_dir)
    if not d.is_dir():
        raise FileNotFoundError(f"{d}: no such folder (expected a folder of videos <cam>.mp4 or "
                                "image folders <cam>/)")
    if names is None:
        found = sorted({p.stem if p.is_file() else p.name for p in d.iterdir()
                        if not p.name.startswith(".")
                        and (p.is_dir() or p.suffix.lower() in VIDEO_EXTENSIONS)})
        if len(found) < 2:
            raise FileNotFoundError(f"{d}: expected videos or image folders of at least 2 "
                                    f"cameras, found {found or 'none'}")
        names = found
    return {n: d / n for n in names}


def detect_in_folder(videos_dir: str | os.PathLike, board, names: Sequence[str] | None = None,
                     every: int = 1, include: Sequence[int] = (),
                     progress: Callable[[int, int], None] | None = None,
                     detect: Callable | None = None) -> FolderDetections:
    """Find ``board`` (a :class:`hullmocap.calibrate.boards.Board`) in every ``every``-th frame of every
    camera's source in ``videos_dir`` (:func:`camera_sources`).

    Every camera must have the same number of frames (synchronized recordings); otherwise the
    first frames common to all are used and a warning names the counts. Frames in ``include``
    (e.g. the floor frames) are examined whatever ``every``. ``detect(board, image) ->
    Detection | None`` defaults to :func:`hullmocap.calibrate.boards.detect`. ``progress(done, total)`` is
    called after each frame.
    """
    from hullmocap.capture.sources import open_source
    if detect is None:
        from .boards import detect
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"every: expected a positive integer, got {every!r}")
    sources = camera_sources(videos_dir, names)
    opened = {}
    try:
        for n, p in sources.items():
            opened[n] = open_source(p)
        counts = {n: s.n_frames for n, s in opened.items()}
        n_frames = min(counts.values())
        if len(set(counts.values())) > 1:
            log.warning("cameras have different numbers of frames (%s): using the first %d of "
                        "each; are the recordings synchronized?",
                        ", ".join(f"{n} {k}" for n, k in counts.items()), n_frames)
        late = [f for f in include if not 0 <= f < n_frames]
        if late:
            raise ValueError(f"frame {late[0]}: not in the videos (they have {n_frames} frames, "
                             f"0..{n_frames - 1})")
        frames = tuple(sorted(set(range(0, n_frames, int(every))) | {int(f) for f in include}))
        wanted = set(frames)
        found: dict[str, dict[int, Any]] = {n: {} for n in sources}
        total, done = len(frames) * len(sources), 0
        for n, src in opened.items():
            for f, image in zip(range(n_frames), src.iter_frames(0, n_frames)):
                if f not in wanted:
                    continue
                found[n][f] = detect(board, image)
                done += 1
                if progress:
                    progress(done, total)
        sizes = {n: tuple(s.size) for n, s in opened.items()}
    finally:
        for s in opened.values():
            s.close()
    return FolderDetections(tuple(sources), found, sizes, frames,
                            {n: Path(s.path) for n, s in opened.items()})


def picture_frames(result: RigResult, floor_frame: int | Sequence[int] | None = None) -> dict[str, int]:
    """A frame per camera to draw its picture into: the (first) floor frame where the camera saw
    the board there, else the frame it shared with the most cameras."""
    floors = _floor_frames(floor_frame)
    seen: dict[int, list[str]] = {}
    for name, f in result.view_rms_px:
        seen.setdefault(f, []).append(name)
    out = {}
    for cam in result.rig.names:
        own = [f for f, names in seen.items() if cam in names]
        if floors and floors[0] in own:
            out[cam] = floors[0]
        elif own:
            out[cam] = max(own, key=lambda f: (len(seen[f]), -f))
        else:
            out[cam] = min(result.frames) if result.frames else 0
    return out
