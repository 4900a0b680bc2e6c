"""Calibrated cameras and camera rigs: projection, undistortion, triangulation.

A :class:`Camera` is an OpenCV pinhole camera with OpenCV's distortion model; a :class:`Rig` is
an ordered tuple of uniquely named cameras. Conventions (``docs/conventions.md``): world Z up,
metres; camera axes x right, y down, z forward; extrinsics are camera_from_world,
``x_cam = R_cam_world @ x_world + t_cam_world``; pixels (u, v) = (column, row) with the origin at
the centre of the top-left pixel; missing observations are NaN.

Why hand-written rather than all OpenCV: OpenCV does the per-camera work (``projectPoints``,
``undistortPoints``, ``Rodrigues``), and we call it. What OpenCV lacks is the rig level:
DLT triangulation over many views where each point is seen by a different subset of cameras
(NaN-masked), a vectorized reprojection-error refinement, and reading and writing the
calibration.toml layout of anipose / aniposelib / Pose2Sim (``docs/formats.md``,
"calibration.toml v1"; in :mod:`hullmocap.camera.toml_io`). That part is ours, kept small.
"""

from __future__ import annotations

import operator
import os
from dataclasses import dataclass, field
from typing import Any, Iterable, Iterator, Sequence

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from hullmocap.fileio import read_toml, write_toml
from hullmocap.validate import (
    as_array,
    camera_matrix,
    distortion_coefficients,
    image_size,
    positive,
)

from . import toml_io

_ZERO3 = np.zeros(3)
# undistortPoints runs a fixed 5 iterations by default (0.1-3 px off at the corners for |k1| = 0.3).
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


def _rotation_matrix(rvec: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) -> rotation matrix (3, 3), through ``cv2.Rodrigues`` (as OpenCV)."""
    return cv2.Rodrigues(np.ascontiguousarray(rvec, dtype=np.float64))[0]


def _rotation_vector(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) -> rotation vector (3,), through scipy: ``cv2.Rodrigues`` loses
    up to 2e-5 near 180 degrees (a ring camera facing -Y), scipy's quaternion route does not."""
    return Rotation.from_matrix(R).as_rotvec()


@dataclass(frozen=True, eq=False, repr=False)
class Camera:
    """An OpenCV pinhole camera with distortion and camera_from_world extrinsics.

    Parameters
    ----------
    name : str
        Unique within a rig; also names the camera's video (``videos/<name>.mp4``).
    K : (3, 3) float array
        Intrinsics ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, pixels (no skew, as OpenCV).
    dist : (D,) float array or None
        OpenCV distortion ``k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]]``,
        D in {0, 4, 5, 8, 12, 14}; None or empty means no distortion.
    size : (int, int)
        Image ``(width, height)`` in pixels.
    R_cam_world : (3, 3) float array
        Rotation camera_from_world (orthonormal, det +1, tolerance 1e-6).
    t_cam_world : (3,) float array, metres
        ``x_cam = R_cam_world @ x_world + t_cam_world``.

    Notes
    -----
    Arrays are stored as read-only float64 copies. ``R_cam_world`` is stored as
    ``cv2.Rodrigues(rvec)`` of its rotation vector ``rvec`` (from scipy, accurate up to and at
    180 degrees; a change of about 1e-15), so that the rotation vector written to
    calibration.toml reads back to the identical matrix: a TOML round trip is exact.
    Equality compares every array exactly (``dist`` zero-padded to a common length).
    """

    name: str
    K: np.ndarray
    dist: np.ndarray
    size: tuple[int, int]
    R_cam_world: np.ndarray
    t_cam_world: np.ndarray
    # Internal: the rotation vector R came from (set by from_rvec); always filled in.
    _rvec: np.ndarray | None = field(default=None, kw_only=True, repr=False)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"camera name: expected a non-empty string, got {self.name!r}")
        lab = f"camera {self.name!r}"
        R = as_array(self.R_cam_world, f"{lab}: R_cam_world", (3, 3))
        err = np.abs(R.T @ R - np.eye(3)).max()
        if err > 1e-6 or np.linalg.det(R) < 0:
            raise ValueError(f"{lab}: R_cam_world: expected a rotation (orthonormal, det +1), got "
                             f"|R^T R - I| = {err:.2g}, det = {np.linalg.det(R):.6g}")
        rvec = None if self._rvec is None else as_array(self._rvec, f"{lab}: rvec", (3,))
        if rvec is None or not np.array_equal(_rotation_matrix(rvec), R):
            rvec = _rotation_vector(R)
        put = object.__setattr__
        put(self, "K", _frozen(camera_matrix(self.K, f"{lab}: K")))
        put(self, "dist", _frozen(distortion_coefficients(self.dist, f"{lab}: dist")))
        put(self, "size", image_size(self.size, f"{lab}: size"))
        put(self, "_rvec", _frozen(rvec))
        put(self, "R_cam_world", _frozen(_rotation_matrix(rvec)))
        put(self, "t_cam_world", _frozen(as_array(self.t_cam_world, f"{lab}: t_cam_world", (3,))))

    @classmethod
    def from_rvec(cls, name: str, K, dist, size, rvec, tvec) -> "Camera":
        """Camera from a Rodrigues rotation vector ``rvec`` (3,) and ``tvec`` (3,) metres, as
        OpenCV's ``calibrateCamera`` / ``solvePnP`` return them (camera_from_world)."""
        rvec = as_array(np.ravel(rvec), f"camera {name!r}: rvec", (3,))
        return cls(name, K, dist, size, _rotation_matrix(rvec), np.ravel(tvec), _rvec=rvec)

    @classmethod
    def look_at(cls, name: str, eye, target, size, fx: float, fy: float | None = None,
                cx: float | None = None, cy: float | None = None, up=(0.0, 0.0, 1.0),
                dist=None) -> "Camera":
        """Camera at world point ``eye`` (3,) looking at ``target`` (3,), metres.

        The image y axis (down) is ``-up`` projected onto the image plane, so the world's up
        appears up in the image. ``fy`` defaults to ``fx`` (pixels); the principal point
        defaults to the image centre ``((w - 1) / 2, (h - 1) / 2)``.
        """
        eye, target = (as_array(v, f"camera {name!r}: {n}", (3,))
                       for v, n in ((eye, "eye"), (target, "target")))
        up = as_array(up, f"camera {name!r}: up", (3,))
        w, h = image_size(size, f"camera {name!r}: size")
        z = target - eye
        if np.linalg.norm(z) == 0:
            raise ValueError(f"camera {name!r}: eye and target coincide at {eye.tolist()}")
        z = z / np.linalg.norm(z)
        y = -(up - (up @ z) * z)
        if np.linalg.norm(y) <= 1e-9 * np.linalg.norm(up):
            raise ValueError(f"camera {name!r}: up {up.tolist()} is parallel to the viewing "
                             "direction; pass another up")
        y = y / np.linalg.norm(y)
        R = np.stack([np.cross(y, z), y, z])
        fx = positive(fx, f"camera {name!r}: fx")
        fy = fx if fy is None else positive(fy, f"camera {name!r}: fy")
        cx = (w - 1) / 2 if cx is None else float(cx)
        cy = (h - 1) / 2 if cy is None else float(cy)
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        return cls(name, K, dist, (w, h), R, -R @ eye)

    @property
    def width(self) -> int:
        return self.size[0]

    @property
    def height(self) -> int:
        return self.size[1]

    @property
    def rvec(self) -> np.ndarray:
        """(3,) Rodrigues vector of ``R_cam_world``."""
        return self._rvec

    @property
    def center(self) -> np.ndarray:
        """(3,) camera centre in the world, metres: ``-R_cam_world.T @ t_cam_world``."""
        return -self.R_cam_world.T @ self.t_cam_world

    @property
    def P(self) -> np.ndarray:
        """(3, 4) projection matrix ``K [R_cam_world | t_cam_world]`` for undistorted pixels."""
        return self.K @ np.hstack([self.R_cam_world, self.t_cam_world[:, None]])

    def to_camera(self, points) -> np.ndarray:
        """World points (N, 3) metres -> camera coordinates (N, 3) metres."""
        X = as_array(points, "points", (None, 3), finite=False)
        return X @ self.R_cam_world.T + self.t_cam_world

    def to_world(self, points_cam) -> np.ndarray:
        """Camera coordinates (N, 3) metres -> world points (N, 3) metres."""
        X = as_array(points_cam, "points_cam", (None, 3), finite=False)
        return (X - self.t_cam_world) @ self.R_cam_world

    def project(self, points) -> np.ndarray:
        """Project world points (N, 3) metres to distorted pixels (N, 2).

        Points behind the camera (``z_cam <= 0``) or non-finite give NaN. Points far outside
        the field of view can fold back into the image under strong distortion (OpenCV's model).
        """
        return self._project(self.to_camera(points))[0]

    def _project(self, Xc: np.ndarray, jacobian: bool = False):
        """Camera-frame points (N, 3) -> pixels (N, 2) and optionally d(uv)/d(Xc) (N, 2, 3)."""
        uv = np.full((len(Xc), 2), np.nan)
        J = np.full((len(Xc), 2, 3), np.nan) if jacobian else None
        ok = np.isfinite(Xc).all(axis=1) & (Xc[:, 2] > 0)
        if not ok.any():
            return uv, J
        if jacobian or len(self.dist) > 12:   # OpenCV for the Jacobian and the tilted sensor
            img, jac = cv2.projectPoints(np.ascontiguousarray(Xc[ok]).reshape(-1, 1, 3),
                                         _ZERO3, _ZERO3, self.K, self.dist)
            uv[ok] = img.reshape(-1, 2)
            if jacobian:  # columns 3:6 are d/d(tvec), which equals d/d(Xc)
                J[ok] = jac[:, 3:6].reshape(-1, 2, 3)
        else:                                  # the same model in numpy (docs/calibration.md, 8.)
            xy = Xc[ok, :2] / Xc[ok, 2:3]
            xy = distort_normalized(xy, self.dist)
            uv[ok] = xy * self.K[[0, 1], [0, 1]] + self.K[:2, 2]
        return uv, J

    def normalized(self, uv) -> np.ndarray:
        """Distorted pixels (N, 2) -> undistorted normalized coordinates (N, 2) (x/z, y/z)."""
        uv = as_array(uv, "uv", (None, 2), finite=False)
        out = np.full(uv.shape, np.nan)
        ok = np.isfinite(uv).all(axis=1)
        if ok.any():
            pts = np.ascontiguousarray(uv[ok]).reshape(-1, 1, 2)
            out[ok] = cv2.undistortPoints(pts, self.K, self.dist,
                                          criteria=_UNDISTORT_CRITERIA).reshape(-1, 2)
        return out

    def undistort_points(self, uv) -> np.ndarray:
        """Distorted pixels (N, 2) -> undistorted pixels (N, 2) of the same K; NaN stays NaN.

        Iterates to convergence (1e-10 px), so ``project`` of the undistorted point reproduces
        ``uv`` to well under 1e-3 px for moderate distortion (|k1| up to about 0.3).
        """
        xy = self.normalized(uv)
        return xy * self.K[[0, 1], [0, 1]] + self.K[:2, 2]

    def rays(self, uv) -> np.ndarray:
        """Unit viewing directions (N, 3) in the world frame for distorted pixels (N, 2).

        Each ray starts at :attr:`center`; NaN pixels give NaN directions.
        """
        xy = self.normalized(uv)
        d = np.column_stack([xy, np.ones(len(xy))]) @ self.R_cam_world
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def __eq__(self, other) -> bool:
        if not isinstance(other, Camera):
            return NotImplemented
        n = max(len(self.dist), len(other.dist))
        pad = [np.pad(c.dist, (0, n - len(c.dist))) for c in (self, other)]
        return (self.name == other.name and self.size == other.size
                and np.array_equal(pad[0], pad[1])
                and all(np.array_equal(getattr(self, a), getattr(other, a))
                        for a in ("K", "R_cam_world", "t_cam_world")))

    __hash__ = None  # arrays inside: equal but not hashable

    def __repr__(self) -> str:
        c = np.round(self.center, 4).tolist()
        return (f"Camera(name={self.name!r}, size={self.size}, fx={self.K[0, 0]:g}, "
                f"fy={self.K[1, 1]:g}, dist={len(self.dist)} coefficients, center={c})")


@dataclass(frozen=True)
class Rig:
    """An ordered tuple of uniquely named cameras.

    Parameters
    ----------
    cameras : sequence of Camera
        At least one; the order is the order of calibration.toml and of every ``(C, ...)`` axis.
    """

    cameras: tuple[Camera, ...]

    def __post_init__(self):
        cams = self.cameras
        cams = tuple(cams) if isinstance(cams, Iterable) and not isinstance(cams, str) else ()
        if not cams or not all(isinstance(c, Camera) for c in cams):
            raise ValueError(f"cameras: expected a sequence of one or more Camera objects (for "
                             f"one camera, (camera,)), got {self.cameras!r}")
        names = [c.name for c in cams]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"cameras: expected unique names, got duplicates {dup}")
        object.__setattr__(self, "cameras", cams)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)

    @property
    def centers(self) -> np.ndarray:
        """(C, 3) camera centres in the world, metres."""
        return np.stack([c.center for c in self.cameras])

    def __len__(self) -> int:
        return len(self.cameras)

    def __iter__(self) -> Iterator[Camera]:
        return iter(self.cameras)

    def __getitem__(self, key: int | str) -> Camera:
        """The camera called ``key`` (KeyError if none) or at position ``key`` (IndexError)."""
        if isinstance(key, str):
            try:
                return self.cameras[self.index(key)]
            except ValueError as exc:
                raise KeyError(str(exc)) from None
        return self.cameras[self._position(key, out_of_range=IndexError)]

    def index(self, name: str) -> int:
        """Position of the camera called ``name``; ValueError if there is none."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"camera {name!r}: not in the rig (cameras: "
                             f"{', '.join(self.names)})") from None

    def _position(self, key: int | str, out_of_range: type[Exception] = ValueError) -> int:
        if isinstance(key, str):
            return self.index(key)
        if isinstance(key, (bool, np.bool_)) or not hasattr(key, "__index__"):
            raise ValueError(f"camera {key!r}: expected a camera name (str) or index (int), "
                             f"got {type(key).__name__}")
        i, n = operator.index(key), len(self)
        if not -n <= i < n:
            raise out_of_range(f"camera index {i}: the rig has {n} cameras "
                               f"(0..{n - 1}, or -{n}..-1)")
        return i % n

    def subset(self, names_or_indices: Iterable[int | str]) -> "Rig":
        """A rig of the given cameras (a sequence of names or indices), in the order given."""
        if isinstance(names_or_indices, str) or not isinstance(names_or_indices, Iterable):
            raise ValueError(f"cameras: expected a sequence of camera names or indices, got "
                             f"{names_or_indices!r} (for one camera pass [{names_or_indices!r}])")
        return Rig(tuple(self.cameras[self._position(k)] for k in names_or_indices))

    def project(self, points) -> np.ndarray:
        """World points (N, 3) metres -> distorted pixels (C, N, 2); NaN where behind a camera."""
        X = as_array(points, "points", (None, 3), finite=False)
        return np.stack([c.project(X) for c in self.cameras])

    def reprojection_error(self, points, uv) -> np.ndarray:
        """Pixel distance (C, N) between ``project(points)`` (N, 3) and ``uv`` (C, N, 2).

        NaN where ``uv`` or the point is NaN, or the point is behind the camera.
        """
        X = as_array(points, "points", (None, 3), finite=False)
        uv = as_array(uv, "uv", (len(self), len(X), 2), finite=False)
        return np.linalg.norm(self.project(X) - uv, axis=-1)

    def triangulate(self, uv, cameras: Sequence[int | str] | None = None, weights=None,
                    refine: bool = True, iterations: int = 10) -> np.ndarray:
        """Triangulate points from distorted pixels seen by several cameras.

        Parameters
        ----------
        uv : (C, N, 2) float array, pixels
            Distorted observations; NaN marks a camera that did not see the point.
        cameras : sequence of str or int, optional
            The cameras ``uv`` refers to (C = ``len(cameras)``); default all, in rig order.
        weights : (C, N) float array, optional
            Non-negative confidence per observation; 0 ignores it. Scales the DLT rows and the
            squared reprojection residuals.
        refine : bool
            After the linear DLT (on undistorted normalized coordinates), minimise the weighted
            squared reprojection error in distorted pixels by Levenberg-Marquardt, vectorized
            over points (at most ``iterations`` steps).
        iterations : int
            Non-negative; 0 keeps the DLT estimate.

        Returns
        -------
        (N, 3) float array, metres
            NaN for points with fewer than two usable observations (weight > 0 and finite uv),
            and for points that come out behind (``z_cam <= 0``) any camera that observed them
            (weight > 0): the DLT intersects whole lines, so rays that only meet behind a
            camera, such as a mismatched feature, would otherwise give a point no camera saw.
        """
        if not isinstance(refine, (bool, np.bool_)):
            raise ValueError(f"refine: expected True or False, got {refine!r}")
        integer = isinstance(iterations, (int, np.integer)) and not isinstance(iterations, bool)
        if not integer or iterations < 0:
            raise ValueError(f"iterations: expected a non-negative integer, got {iterations!r}")
        rig = self if cameras is None else self.subset(cameras)
        C = len(rig)
        uv = as_array(uv, "uv", (C, None, 2), finite=False)
        N = uv.shape[1]
        w = np.ones((C, N)) if weights is None else as_array(weights, "weights", (C, N))
        if (w < 0).any():
            raise ValueError("weights: expected non-negative numbers, got negative values")
        w = np.where(np.isfinite(uv).all(axis=-1), w, 0.0)
        good = (w > 0).sum(axis=0) >= 2
        X = np.full((N, 3), np.nan)
        if not good.any():
            return X
        uv, w = uv[:, good], w[:, good]
        xy = np.nan_to_num(np.stack([c.normalized(p) for c, p in zip(rig, uv)]))
        Rt = np.stack([np.hstack([c.R_cam_world, c.t_cam_world[:, None]]) for c in rig])
        A = xy[..., :, None] * Rt[:, None, 2:3, :] - Rt[:, None, :2, :]    # (C, n, 2, 4)
        A = (A * w[..., None, None]).transpose(1, 0, 2, 3).reshape(-1, 2 * C, 4)
        h = np.linalg.svd(A)[2][:, -1]                                      # (n, 4)
        Xg = h[:, :3] / h[:, 3:]
        if refine:
            Xg = _refine(rig, Xg, uv, w, int(iterations))
        z = np.stack([Xg @ c.R_cam_world[2] + c.t_cam_world[2] for c in rig])       # (C, n)
        Xg[((w > 0) & ~(z > 0)).any(axis=0)] = np.nan  # behind an observing camera, or not finite
        X[good] = Xg
        return X

    @classmethod
    def load(cls, path: str | os.PathLike, units_scale: float = 1.0) -> "Rig":
        """Read a calibration.toml (ours, anipose's, aniposelib's or Pose2Sim's).

        ``units_scale`` multiplies every translation, converting a calibration made in other
        units to metres (0.001 for millimetres, the square size in metres for board units).
        Raises FileNotFoundError for a missing file, ValueError naming file, camera and key.
        """
        return cls.from_toml_dict(read_toml(path), source=str(path), units_scale=units_scale)

    @classmethod
    def from_toml_dict(cls, d: dict[str, Any], source: str = "<dict>",
                       units_scale: float = 1.0) -> "Rig":
        """Rig from parsed calibration.toml data (see :meth:`load`; ``source`` names it in errors).

        See :func:`hullmocap.camera.toml_io.camera_tables` for what counts as a camera.
        """
        cams = [Camera.from_rvec(c.name, c.K, c.dist, c.size, c.rvec, c.tvec)
                for c in toml_io.camera_tables(d, source=source, units_scale=units_scale)]
        try:
            return cls(tuple(cams))
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None

    def to_toml_dict(self) -> dict[str, Any]:
        """The calibration.toml v1 tables ``cam_0``, ``cam_1``, ... in rig order."""
        return toml_io.toml_tables(self.cameras)

    def dump(self, path: str | os.PathLike) -> None:
        """Write the rig as calibration.toml v1 (atomically); ``load`` reads it back exactly."""
        write_toml(path, self.to_toml_dict(), header=toml_io.HEADER)


def _refine(rig: Rig, X: np.ndarray, uv: np.ndarray, w: np.ndarray, iterations: int) -> np.ndarray:
    """Levenberg-Marquardt on each point (n, 3) given uv (C, n, 2) and weights w (C, n)."""

    def evaluate(X):
        r = np.empty(uv.shape)
        J = np.empty(uv.shape + (3,))
        for i, c in enumerate(rig):
            p, Jc = c._project(X @ c.R_cam_world.T + c.t_cam_world, jacobian=True)
            r[i], J[i] = p - uv[i], Jc @ c.R_cam_world
        used = w > 0
        cost = np.where(used, w * (r ** 2).sum(-1), 0.0).sum(0)
        cost[(used & np.isnan(r[..., 0])).any(0)] = np.inf  # behind a camera that sees it
        r, J = np.where(used[..., None], r, 0.0), np.where(used[..., None, None], J, 0.0)
        return cost, r, J

    X = X.copy()
    cost, r, J = evaluate(X)
    lam = np.full(len(X), 1e-3)
    for _ in range(iterations):
        act = np.isfinite(cost)  # a point behind a camera that sees it keeps its DLT estimate
                                 # (and triangulate sets it to NaN)
        Jt = J[:, act].transpose(1, 0, 2, 3).reshape(-1, 2 * len(rig), 3)       # (n, 2C, 3)
        rt = r[:, act].transpose(1, 0, 2).reshape(-1, 2 * len(rig), 1)          # (n, 2C, 1)
        wJ = np.repeat(w[:, act].T, 2, axis=1)[..., None] * Jt
        H, g = wJ.transpose(0, 2, 1) @ Jt, wJ.transpose(0, 2, 1) @ rt
        H = H + lam[act, None, None] * (np.eye(3) * H) + 1e-12 * np.eye(3)
        step = np.zeros_like(X)
        step[act] = -np.linalg.solve(H, g)[..., 0]
        cost_new, r_new, J_new = evaluate(X + step)
        better = act & (cost_new < cost)
        X[better] += step[better]
        cost[better], r[:, better] = cost_new[better], r_new[:, better]
        J[:, better] = J_new[:, better]
        lam = np.where(better, lam * 0.1, lam * 10.0)
        if np.all(~act | (np.abs(step).max(axis=1) < 1e-8)):  # steps under 10 nm: converged
            break
    return X


def distort_normalized(xy: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """OpenCV's distortion of normalized coordinates (N, 2) for up to 12 coefficients
    (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4]]]); equals ``cv2.projectPoints`` (tested)."""
    if len(dist) == 0 or not np.any(dist):
        return xy
    d = np.zeros(12)
    d[: len(dist)] = dist
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = d
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    r4 = r2 * r2
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r4
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r4
    return np.column_stack([xd, yd])
