"""The tracker's per-frame geometry, for a handful of points: projection into every camera of a
rig, DLT triangulation over the tracked cameras, and the silhouette test.

The same arithmetic as :meth:`hullmocap.camera.Camera.project` and
:meth:`hullmocap.camera.Rig.triangulate` (``refine=False``), without their input checks and
per-call set-up, which cost more than the work for five points (the tracker's inputs are its
own arrays, already checked). ``tests/test_tracking.py`` holds them to the originals.
"""

from __future__ import annotations

import cv2
import numpy as np

from .camera import Rig, _distort

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)  # as camera.py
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

    # -- projection ---------------------------------------------------------------------------
    def project(self, c: int, X: np.ndarray) -> np.ndarray:
        """World points (N, 3) -> pixels (N, 2) in camera ``c`` of the rig (NaN behind it or
        for NaN points), as :meth:`Camera.project`."""
        if self._opencv[c]:
            return self.rig[c].project(X)
        Xc = X @ self._RT[c] + self._t[c]
        z = Xc[:, 2:3]
        if (z > 0).all():                               # (NaN compares False)
            return _distort(Xc[:, :2] / z, self._dist[c]) * self._f[c] + self._c[c]
        uv = np.full((len(X), 2), np.nan)
        ok = np.isfinite(Xc).all(axis=1) & (Xc[:, 2] > 0)
        if ok.any():
            uv[ok] = _distort(Xc[ok, :2] / Xc[ok, 2:3], self._dist[c]) * self._f[c] + self._c[c]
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
