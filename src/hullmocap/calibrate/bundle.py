"""Bundle adjustment of a camera rig and the board poses seen by it.

:class:`BundleProblem` lays out the parameters and residuals and computes the Jacobian
analytically as a sparse matrix (each corner's residual depends on one camera's pose and
intrinsics and one board pose); :func:`adjust` minimizes with ``scipy.optimize.least_squares``
(trust-region reflective, LSMR steps on the sparse Jacobian, a robust loss). Used by
:func:`hullmocap.calibrate.rig.calibrate_rig`.

Rotations are rotation vectors; their derivative is ``d(R(r) p)/dr = -R(r) [p]x Jr(r)`` with
the right Jacobian ``Jr`` of SO(3). Projection is OpenCV's pinhole model with up to 12
distortion coefficients (``k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4``; the tilted-sensor terms
``tx ty`` are not supported).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import coo_matrix
from scipy.spatial.transform import Rotation

#: intrinsics adjusted with refine=True, in the order they sit in the parameter vector
INTRINSIC_PARAMS = ("fx", "fy", "cx", "cy", "k1", "k2")


class BundleProblem:
    """The adjustment of a rig's cameras and board poses.

    Parameters (the vector ``x``): per camera other than ``ref`` its rotation vector and
    translation camera_from_ref (6); with ``refine``, per camera fx, fy, cx, cy, k1, k2 (6; the
    other distortion terms stay at the cameras' values); per frame the rotation vector and
    translation ref_from_board (6). The reference camera is fixed (the gauge). Residuals:
    u and v in pixels of every observed corner, observation by observation.

    ``cams``: (C,) Camera (intrinsics used as the start or as fixed values); ``frames``: the
    frame numbers adjusted; ``obs``: (camera index, frame) -> (ids (n,), uv (n, 2));
    ``obj``: (N, 3) board points.
    """

    def __init__(self, cams, ref, frames, obs, obj, refine):
        self.cams, self.ref, self.frames, self.obj, self.refine = cams, ref, frames, obj, refine
        C, nf = len(cams), len(frames)
        fidx = {f: i for i, f in enumerate(frames)}
        keys = sorted(k for k in obs if k[1] in fidx)
        self.keys = keys
        self.o_cam = np.concatenate([np.full(len(obs[k][0]), k[0]) for k in keys])
        self.o_frame = np.concatenate([np.full(len(obs[k][0]), fidx[k[1]]) for k in keys])
        self.o_pt = np.concatenate([obs[k][0] for k in keys])
        self.o_uv = np.concatenate([obs[k][1] for k in keys])
        self.o_view = np.concatenate([np.full(len(obs[k][0]), i) for i, k in enumerate(keys)])
        self.others = [c for c in range(C) if c != ref]
        self.others_pos = np.zeros(C, int)
        self.others_pos[self.others] = np.arange(len(self.others))
        self.n_ext = 6 * len(self.others)
        self.n_int = len(INTRINSIC_PARAMS) * C if refine else 0
        self.n = self.n_ext + self.n_int + 6 * nf
        self.dist = [np.pad(c.dist, (0, max(0, 5 - len(c.dist)))) for c in cams]

    def pack(self, T_cam_ref, T_ref_board) -> np.ndarray:
        """The parameter vector of camera poses ``T_cam_ref`` (index -> (4, 4)), board poses
        ``T_ref_board`` (frame -> (4, 4)) and the cameras' intrinsics."""
        x = []
        for c in self.others:
            T = T_cam_ref[c]
            x += [Rotation.from_matrix(T[:3, :3]).as_rotvec(), T[:3, 3]]
        if self.refine:
            for cam, d in zip(self.cams, self.dist):
                x.append([cam.K[0, 0], cam.K[1, 1], cam.K[0, 2], cam.K[1, 2], d[0], d[1]])
        for f in self.frames:
            T = T_ref_board[f]
            x += [Rotation.from_matrix(T[:3, :3]).as_rotvec(), T[:3, 3]]
        return np.concatenate([np.ravel(a) for a in x])

    def unpack(self, x):
        """Rotation vectors and translations (C, 3) x 2 of the cameras, intrinsics (C, 6),
        rotation vectors and translations (F, 3) x 2 of the boards."""
        C = len(self.cams)
        rv = np.zeros((C, 3))
        tv = np.zeros((C, 3))
        e = x[:self.n_ext].reshape(-1, 6)
        rv[self.others], tv[self.others] = e[:, :3], e[:, 3:]
        if self.refine:
            intr = x[self.n_ext:self.n_ext + self.n_int].reshape(C, -1)
        else:
            intr = np.array([[c.K[0, 0], c.K[1, 1], c.K[0, 2], c.K[1, 2], d[0], d[1]]
                             for c, d in zip(self.cams, self.dist)])
        b = x[self.n_ext + self.n_int:].reshape(-1, 6)
        return rv, tv, intr, b[:, :3], b[:, 3:]

    def poses(self, x) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray], np.ndarray]:
        """Camera poses (index -> (4, 4) camera_from_ref), board poses (frame -> (4, 4)
        ref_from_board) and intrinsics (C, 6) of the parameter vector ``x``."""
        rv, tv, intr, brv, btv = self.unpack(x)
        return ({c: _pose(rv[c], tv[c]) for c in range(len(self.cams))},
                {f: _pose(brv[i], btv[i]) for i, f in enumerate(self.frames)}, intr)

    def _evaluate(self, x, jacobian: bool):
        rv, tv, intr, brv, btv = self.unpack(x)
        Rc = Rotation.from_rotvec(rv).as_matrix()
        Rb = Rotation.from_rotvec(brv).as_matrix()
        oc, of = self.o_cam, self.o_frame
        P = self.obj[self.o_pt]
        Y = np.einsum("nij,nj->ni", Rb[of], P) + btv[of]           # reference frame
        Xc = np.einsum("nij,nj->ni", Rc[oc], Y) + tv[oc]           # camera frame
        z = np.maximum(Xc[:, 2], 1e-6)
        xy = Xc[:, :2] / z[:, None]
        D = np.zeros((len(xy), 12))
        for c in range(len(self.cams)):
            d = self.dist[c][:12].copy()
            d[:2] = intr[c, 4:6]
            D[oc == c, :len(d)] = d
        xyd, dxyd, dk = _distort_jac(xy, D)
        f, pp = intr[oc, :2], intr[oc, 2:4]
        res = (xyd * f + pp - self.o_uv).ravel()
        if not jacobian:
            return res, None
        M = len(oc)
        dxy_dX = np.zeros((M, 2, 3))                               # d(x/z, y/z)/d(Xc)
        dxy_dX[:, 0, 0] = dxy_dX[:, 1, 1] = 1 / z
        dxy_dX[:, :, 2] = -xy / z[:, None]
        duv_dX = f[:, :, None] * (dxyd @ dxy_dX)                   # (M, 2, 3)
        blocks = []                                                # (mask, first column, (M, 2, w))
        dX_drc = -Rc[oc] @ _skew(Y) @ _right_jacobian(rv)[oc]
        blocks.append((oc != self.ref, 6 * self.others_pos[oc],
                       np.concatenate([duv_dX @ dX_drc, duv_dX], axis=2)))
        if self.refine:
            dI = np.zeros((M, 2, 6))
            dI[:, 0, 0], dI[:, 1, 1] = xyd[:, 0], xyd[:, 1]
            dI[:, 0, 2] = dI[:, 1, 3] = 1.0
            dI[:, :, 4:6] = f[:, :, None] * dk
            blocks.append((np.ones(M, bool), self.n_ext + 6 * oc, dI))
        duv_dtb = duv_dX @ Rc[oc]
        duv_drb = duv_dtb @ (-Rb[of] @ _skew(P) @ _right_jacobian(brv)[of])
        blocks.append((np.ones(M, bool), self.n_ext + self.n_int + 6 * of,
                       np.concatenate([duv_drb, duv_dtb], axis=2)))
        rows, cols, vals = [], [], []
        obs_rows = np.stack([2 * np.arange(M), 2 * np.arange(M) + 1], axis=1)
        for mask, col0, J in blocks:
            shape = (int(mask.sum()), 2, J.shape[2])
            rows.append(np.broadcast_to(obs_rows[mask][:, :, None], shape).ravel())
            cols.append(np.broadcast_to(col0[mask][:, None, None] + np.arange(shape[2]), shape).ravel())
            vals.append(J[mask].ravel())
        J = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(2 * M, self.n)).tocsr()
        return res, J

    def residuals(self, x) -> np.ndarray:
        """(2M,) u, v residuals in pixels, observation by observation."""
        return self._evaluate(x, False)[0]

    def jacobian(self, x):
        """(2M, n) sparse Jacobian of :meth:`residuals` (analytic)."""
        return self._evaluate(x, True)[1]

    def view_rms(self, res: np.ndarray) -> np.ndarray:
        sq = res.reshape(-1, 2) ** 2
        s = np.bincount(self.o_view, sq.sum(axis=1), minlength=len(self.keys))
        n = np.bincount(self.o_view, minlength=len(self.keys))
        return np.sqrt(s / n)


def adjust(problem: BundleProblem, x0: np.ndarray, loss: str = "soft_l1",
           f_scale: float = 1.0) -> np.ndarray:
    """Robust least squares from ``x0`` with the sparse analytic Jacobian; LSMR solved tightly
    for each step (its default tolerance costs 5-10x more iterations on joint intrinsics)."""
    sol = least_squares(problem.residuals, x0, jac=problem.jacobian, method="trf",
                        tr_solver="lsmr", tr_options={"atol": 1e-12, "btol": 1e-12},
                        loss=loss, f_scale=f_scale, x_scale="jac", ftol=1e-10, xtol=1e-10,
                        gtol=1e-10, max_nfev=200)
    return sol.x


def _pose(rvec, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rvec).as_matrix()
    T[:3, 3] = t
    return T


def _skew(v: np.ndarray) -> np.ndarray:
    """(N, 3) -> (N, 3, 3) cross-product matrices [v]x."""
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return S


def _right_jacobian(r: np.ndarray) -> np.ndarray:
    """(N, 3) rotation vectors -> (N, 3, 3) right Jacobians of SO(3):
    d(R(r) p)/dr = -R(r) [p]x Jr(r)."""
    th = np.linalg.norm(r, axis=1)
    K = _skew(r)
    small = th < 1e-4
    ts = np.where(small, 1.0, th)
    a = np.where(small, 0.5 - th ** 2 / 24, (1 - np.cos(ts)) / ts ** 2)
    b = np.where(small, 1 / 6 - th ** 2 / 120, (ts - np.sin(ts)) / ts ** 3)
    return np.eye(3) - a[:, None, None] * K + b[:, None, None] * (K @ K)


def _distort_jac(xy: np.ndarray, D: np.ndarray):
    """OpenCV's distortion (12 coefficients per point, ``D`` (N, 12): k1 k2 p1 p2 k3 k4 k5 k6
    s1 s2 s3 s4) of normalized ``xy`` (N, 2): distorted (N, 2), d(distorted)/d(xy) (N, 2, 2)
    and d(distorted)/d(k1, k2) (N, 2, 2)."""
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = D.T
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    a = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    b = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
    rad = a / b
    drad = ((k1 + r2 * (2 * k2 + 3 * k3 * r2)) * b - a * (k4 + r2 * (2 * k5 + 3 * k6 * r2))) / b ** 2
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + s1 * r2 + s2 * r2 * r2
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + s3 * r2 + s4 * r2 * r2
    sx, sy = s1 + 2 * s2 * r2, s3 + 2 * s4 * r2
    J = np.empty((len(x), 2, 2))
    J[:, 0, 0] = rad + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x + 2 * x * sx
    J[:, 0, 1] = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y + 2 * y * sx
    J[:, 1, 0] = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y + 2 * x * sy
    J[:, 1, 1] = rad + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x + 2 * y * sy
    dk = np.empty((len(x), 2, 2))
    dk[:, 0, 0], dk[:, 1, 0] = x * r2 / b, y * r2 / b
    dk[:, 0, 1], dk[:, 1, 1] = x * r2 * r2 / b, y * r2 * r2 / b
    return np.column_stack([xd, yd]), J, dk
