"""The tracker's per-frame geometry, for a handful of points: projection into every camera of a
rig, DLT triangulation over the tracked cameras, and the silhouette test.

The same arithmetic as :meth:`hullmocap.camera.model.Camera.project` and
:meth:`hullmocap.camera.model.Rig.triangulate` (``refine=False``), without their input checks and
per-call set-up, which cost more than the work for five points (the tracker's inputs are its
own arrays, already checked). ``tests/test_tracking.py`` holds them to the originals.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numba import njit

from hullmocap.camera.model import Rig, distort_normalized

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)  # as camera/model.py
_R = 2                                        # the silhouette test's neighbourhood: (2R+1)^2 pixels


class RigGeometry:
    """Projection and silhouette tests in every camera of ``rig``, triangulation over the
    cameras at positions ``tracked`` (the tracker's cameras, in its order)."""

    def __init__(self, rig: Rig, tracked: list[int]):
        self.rig = rig
        self.tracked = list(tracked)
        self._R = [c.R_cam_world for c in rig]
        self._RT = [c.R_cam_world.T for c in rig]
        self._t = [c.t_cam_world for c in rig]
        self._f = [c.K[[0, 1], [0, 1]] for c in rig]
        self._c = [c.K[:2, 2] for c in rig]
        self._dist = [c.dist for c in rig]
        self._opencv = [len(c.dist) > 12 for c in rig]   # the tilted sensor: Camera.project
        sub = [rig[k] for k in self.tracked]
        self._Rt = np.stack([np.hstack([c.R_cam_world, c.t_cam_world[:, None]]) for c in sub])
        self._sub = sub
        # the fused kernel (check): every camera's parameters as arrays
        self._fused = not any(self._opencv)
        self._R_all = np.stack(self._R)
        self._t_all = np.stack(self._t)
        self._f_all = np.stack(self._f)
        self._c_all = np.stack(self._c)
        self._dist_all = np.zeros((len(rig), 12))
        for k, c in enumerate(rig):
            self._dist_all[k, :min(len(c.dist), 12)] = c.dist[:12]
        self._distorted = np.array([bool(np.any(c.dist)) for c in rig])
        self._tracked_arr = np.array(self.tracked, np.int64)
        self._plain = [k for k, c in enumerate(sub) if not np.any(c.dist)]   # no distortion
        self._c_sub = np.stack([c.K[:2, 2] for c in sub])[:, None]
        self._invf_sub = np.stack([1.0 / c.K[[0, 1], [0, 1]] for c in sub])[:, None]

    # -- projection ---------------------------------------------------------------------------
    def project(self, c: int, X: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> pixels (N, 2) in camera ``c`` of the rig (NaN behind it or
        for NaN points), as :meth:`Camera.project`."""
        if self._opencv[c]:
            return self.rig[c].project(X)
        Xc = X @ self._RT[c] + self._t[c]
        z = Xc[:, 2:3]
        if (z > 0).all():                               # (NaN compares False)
            return distort_normalized(Xc[:, :2] / z, self._dist[c]) * self._f[c] + self._c[c]
        uv = np.full((len(X), 2), np.nan)
        ok = np.isfinite(Xc).all(axis=1) & (Xc[:, 2] > 0)
        if ok.any():
            uv[ok] = distort_normalized(Xc[ok, :2] / Xc[ok, 2:3], self._dist[c]) * self._f[c] + self._c[c]
        return uv

    def project_all(self, X: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> pixels (C, N, 2) in every camera of the rig."""
        return np.stack([self.project(c, X) for c in range(len(self.rig))])

    # -- silhouettes ----------------------------------------------------------------------------
    def misses(self, uv_all: np.ndarray, masks) -> np.ndarray:
        """For points projected to ``uv_all`` (C, N, 2) (every camera of the rig): in how many
        cameras the point's pixel has no silhouette pixel (``masks``, (H, W) bool per camera)
        within 2 pixels, i.e. lies outside the silhouette dilated by a 5x5 square. NaN pixels
        and pixels outside the image count as no miss. Returns (N,) int.

        Scalar Python on purpose: for 5 points in 4 cameras it is several times cheaper than
        numpy's per-call overhead; the neighbourhood is looked at only when the pixel itself
        lies outside the silhouette."""
        out = [0] * uv_all.shape[1]
        for uv, mask in zip(uv_all.tolist(), masks):
            h, w = mask.shape
            for i, (u, v) in enumerate(uv):
                u, v = u + 0.5, v + 0.5                # pixel (i, j) covers [j - 0.5, j + 0.5)
                if not (0.0 <= u < w and 0.0 <= v < h):  # NaN fails too
                    continue
                u, v = int(u), int(v)                  # floor, for u, v >= 0
                if mask[v, u]:
                    continue
                if not mask[max(v - _R, 0):v + _R + 1, max(u - _R, 0):u + _R + 1].any():
                    out[i] += 1
        return np.array(out)

    def misses_of_points(self, X: np.ndarray, masks) -> np.ndarray:
        """:meth:`misses` of world points (N, 3); NaN points count as no miss."""
        return self.misses(self.project_all(X), masks)

    # -- triangulation --------------------------------------------------------------------------
    def triangulate(self, uv: np.ndarray) -> np.ndarray:
        """Linear (DLT) triangulation of pixels ``uv`` (C_tracked, N, 2), NaN where a camera does
        not see the point, as ``Rig.triangulate(uv, refine=False)`` of the tracked cameras:
        (N, 3), NaN with fewer than two views or behind a camera that sees the point."""
        seen = np.isfinite(uv).all(axis=-1)
        good = seen.sum(axis=0) >= 2
        X = np.full((uv.shape[1], 3), np.nan)
        if not good.any():
            return X
        all_good = bool(good.all())
        if not all_good:
            uv, seen = uv[:, good], seen[:, good]
        xy = np.zeros(uv.shape)
        for k, cam in enumerate(self._sub):
            s = seen[k]
            if s.any():
                xy[k, s] = cv2.undistortPoints(np.ascontiguousarray(uv[k, s]).reshape(-1, 1, 2), cam.K,
                                               cam.dist, criteria=_UNDISTORT_CRITERIA).reshape(-1, 2)
        Rt = self._Rt
        C = len(Rt)
        A = xy[..., :, None] * Rt[:, None, 2:3, :] - Rt[:, None, :2, :]     # (C, n, 2, 4)
        if not seen.all():
            A = A * seen[..., None, None]
        A = A.transpose(1, 0, 2, 3).reshape(-1, 2 * C, 4)
        h = np.linalg.svd(A)[2][:, -1]
        Xg = h[:, :3] / h[:, 3:]
        z = Xg @ Rt[:, 2, :3].T + Rt[:, 2, 3]                                  # (n, C)
        Xg[(seen.T & ~(z > 0)).any(axis=1)] = np.nan
        if all_good:
            return Xg
        X[good] = Xg
        return X

    # -- all of it in one call --------------------------------------------------------------------
    def check(self, uv: np.ndarray, masks=None):
        """Triangulate ``uv`` (C_tracked, N, 2) and check the points: positions (N, 3) as
        :meth:`triangulate`, reprojection errors (C_tracked, N) in pixels (NaN where not
        triangulated or not seen) and, given ``masks`` (every camera's), :meth:`misses` (N,)
        (else None). One numba call; the same results as the numpy methods up to rounding."""
        if not self._fused:                                    # a tilted sensor: numpy
            X = self.triangulate(uv)
            proj = self.project_all(X)
            err = np.linalg.norm(proj[self.tracked] - uv, axis=-1)
            return X, err, (None if masks is None else self.misses(proj, masks))
        xy = self._normalized(uv)
        X, err, miss = _check(xy, uv, self._Rt, self._R_all, self._t_all, self._f_all,
                              self._c_all, self._dist_all, self._distorted, self._tracked_arr,
                              tuple(masks) if masks is not None else (_NO_MASK,) * len(self._R_all),
                              masks is not None)   # one mask per camera either way: one compile
        return X, err, (miss if masks is not None else None)

    def _normalized(self, uv: np.ndarray) -> np.ndarray:
        """Undistorted normalized coordinates (C_tracked, N, 2) of ``uv``, NaN where NaN: for a
        camera without distortion (u - cx) / fx as ``cv2.undistortPoints`` computes it
        (times 1 / fx), otherwise ``cv2.undistortPoints``."""
        if len(self._plain) == len(self._sub):
            return (uv - self._c_sub) * self._invf_sub
        xy = np.full(uv.shape, np.nan)
        for k, cam in enumerate(self._sub):
            if k in self._plain:
                xy[k] = (uv[k] - self._c_sub[k]) * self._invf_sub[k]
                continue
            s = np.isfinite(uv[k]).all(axis=1)
            if s.any():
                xy[k, s] = cv2.undistortPoints(np.ascontiguousarray(uv[k, s]).reshape(-1, 1, 2), cam.K,
                                               cam.dist, criteria=_UNDISTORT_CRITERIA).reshape(-1, 2)
        return xy


_NO_MASK = np.ones((1, 1), bool)


@njit(cache=True)
def _distort_one(x, y, d):
    """camera.model.distort_normalized for one normalized point and 12 coefficients."""
    r2 = x * x + y * y
    r4 = r2 * r2
    radial = (1 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]))) / (1 + r2 * (d[5] + r2 * (d[6] + r2 * d[7])))
    xd = x * radial + 2 * d[2] * x * y + d[3] * (r2 + 2 * x * x) + d[8] * r2 + d[9] * r4
    yd = y * radial + d[2] * (r2 + 2 * y * y) + 2 * d[3] * x * y + d[10] * r2 + d[11] * r4
    return xd, yd


@njit(cache=True)
def _check(xy, uv, Rt, R, t, f, c, dist, distorted, tracked, masks, silhouettes):
    """The kernel of RigGeometry.check: DLT over the tracked cameras (rows as Rig.triangulate
    builds them), projection into every camera, reprojection error, silhouette misses."""
    Ct, N = uv.shape[0], uv.shape[1]
    X = np.full((N, 3), np.nan)
    err = np.full((Ct, N), np.nan)
    miss = np.zeros(N, np.int64)
    A = np.empty((2 * Ct, 4))
    for n in range(N):
        views = 0
        for k in range(Ct):
            if math.isfinite(uv[k, n, 0]) and math.isfinite(uv[k, n, 1]):
                views += 1
        if views < 2:
            continue
        for k in range(Ct):
            if math.isfinite(uv[k, n, 0]) and math.isfinite(uv[k, n, 1]):
                x, y, w = xy[k, n, 0], xy[k, n, 1], 1.0
            else:
                x, y, w = 0.0, 0.0, 0.0
            for j in range(4):
                A[2 * k, j] = (x * Rt[k, 2, j] - Rt[k, 0, j]) * w
                A[2 * k + 1, j] = (y * Rt[k, 2, j] - Rt[k, 1, j]) * w
        h = np.linalg.svd(A)[2][3]
        p0, p1, p2 = h[0] / h[3], h[1] / h[3], h[2] / h[3]
        front = math.isfinite(p0) and math.isfinite(p1) and math.isfinite(p2)
        for k in range(Ct):                 # behind a camera that sees it: no point
            if math.isfinite(uv[k, n, 0]) and math.isfinite(uv[k, n, 1]):
                if not (p0 * Rt[k, 2, 0] + p1 * Rt[k, 2, 1] + p2 * Rt[k, 2, 2] + Rt[k, 2, 3] > 0):
                    front = False
        if front:
            X[n, 0], X[n, 1], X[n, 2] = p0, p1, p2
    for cam in range(R.shape[0]):
        kt = -1
        for k in range(Ct):
            if tracked[k] == cam:
                kt = k
        if kt < 0 and not silhouettes:
            continue
        for n in range(N):
            if math.isnan(X[n, 0]):
                continue
            xc = X[n, 0] * R[cam, 0, 0] + X[n, 1] * R[cam, 0, 1] + X[n, 2] * R[cam, 0, 2] + t[cam, 0]
            yc = X[n, 0] * R[cam, 1, 0] + X[n, 1] * R[cam, 1, 1] + X[n, 2] * R[cam, 1, 2] + t[cam, 1]
            zc = X[n, 0] * R[cam, 2, 0] + X[n, 1] * R[cam, 2, 1] + X[n, 2] * R[cam, 2, 2] + t[cam, 2]
            if not zc > 0:
                continue
            x, y = xc / zc, yc / zc
            if distorted[cam]:
                x, y = _distort_one(x, y, dist[cam])
            u, v = x * f[cam, 0] + c[cam, 0], y * f[cam, 1] + c[cam, 1]
            if kt >= 0:
                du, dv = u - uv[kt, n, 0], v - uv[kt, n, 1]
                err[kt, n] = math.sqrt(du * du + dv * dv)
            if silhouettes:
                mask = masks[cam]
                H, W = mask.shape
                u, v = u + 0.5, v + 0.5
                if not (0.0 <= u < W and 0.0 <= v < H):
                    continue
                iu, iv = int(u), int(v)
                if mask[iv, iu]:
                    continue
                inside = False
                for jv in range(max(iv - _R, 0), min(iv + _R + 1, H)):
                    for ju in range(max(iu - _R, 0), min(iu + _R + 1, W)):
                        if mask[jv, ju]:
                            inside = True
                if not inside:
                    miss[n] += 1
    return X, err, miss
