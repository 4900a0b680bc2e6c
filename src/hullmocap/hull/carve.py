"""The voxel visual hull: lookup tables from voxels to pixels, and carving (paper section 6).

A voxel is occupied when every camera that sees it finds its centre inside the silhouette, and
at least ``min_views`` cameras see it. "Sees" means the voxel centre projects (with lens
distortion) into the image, in front of the camera; a camera that does not see a voxel does not
carve it. The default ``min_views`` is every camera of the rig, right for rigs that see the whole
volume; rigs with partial views (a ring around a small object) pass fewer.

Speed, as in the paper, comes from projecting every voxel centre once per rig and grid
(:class:`HullCarver` keeps a pixel index per camera and voxel), and from an exact
coarse-to-fine test: voxels are grouped in blocks of ``block``^3; if a camera that sees a whole
block finds no silhouette pixel in the rectangle covering the block's voxel pixels (one lookup in
an integral image), the block is empty and its voxels are never visited. The result equals the
full-resolution carve exactly (the tests compare it with :func:`carve_naive`, the slow
per-frame projection kept as the oracle and the benchmark baseline).

The compiled loops are written here (numba) because no library carves from precomputed
per-voxel lookup tables; OpenCV does the projection and the integral images.
"""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np
from numba import njit, prange

from hullmocap.camera.model import Rig

from .grid import VoxelGrid

#: row of :func:`voxel_pixels` for a voxel the camera does not see
UNSEEN = -(2**31)


def voxel_pixels(rig: Rig, grid: VoxelGrid, footprint: int = 1) -> np.ndarray:
    """Top-left pixel ``(row, col)`` of every voxel centre's ``footprint`` x ``footprint`` pixel
    window in every camera, (C, N, 2) int32; row :data:`UNSEEN` where the camera does not see it
    (its centre projects outside the image, or lies behind the camera).

    ``footprint`` 1: the pixel containing the projected centre; 2: the four pixels whose centres
    surround it; 3: the nearest pixel and its eight neighbours. The window may reach past the
    image border; the carver clips it.
    """
    centres = grid.centres()
    lut = np.full((len(rig), len(centres), 2), UNSEEN, np.int32)
    for c, cam in enumerate(rig):
        ok, top_left = footprints(cam, centres, footprint)
        lut[c, ok] = top_left[ok][:, ::-1].astype(np.int32)
    return lut


def footprints(cam, points: np.ndarray, footprint: int) -> tuple[np.ndarray, np.ndarray]:
    """Whether ``cam`` sees each point (N,) and the (u, v) of its footprint's top-left pixel (N, 2)."""
    w, h = cam.size
    uv = cam.project(points)
    with np.errstate(invalid="ignore"):
        seen = (uv[:, 0] >= -0.5) & (uv[:, 0] < w - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < h - 0.5)
        if footprint % 2:
            top_left = np.floor(uv + 0.5) - (footprint - 1) // 2
        else:
            top_left = np.floor(uv) - (footprint // 2 - 1)
    return seen, top_left


def check_masks(rig: Rig, masks: Sequence[np.ndarray]) -> list[np.ndarray]:
    """``masks`` as one (H, W) bool array per camera of ``rig``, or ValueError naming the camera."""
    masks = list(masks)
    if len(masks) != len(rig):
        raise ValueError(f"masks: expected one per camera ({len(rig)}: {', '.join(rig.names)}), got {len(masks)}")
    out = []
    for cam, m in zip(rig, masks):
        m = np.asarray(m)
        w, h = cam.size
        if m.shape != (h, w):
            raise ValueError(f"masks[{cam.name}]: expected shape ({h}, {w}) for a {w}x{h} camera, got {m.shape}")
        if m.dtype != bool:
            raise ValueError(f"masks[{cam.name}]: expected a bool array, got dtype {m.dtype}")
        out.append(m)
    return out


class HullCarver:
    """Carves visual hulls of one rig on one grid; build once, call :meth:`carve` per frame.

    Parameters
    ----------
    rig : Rig
    grid : VoxelGrid
    min_views : int, optional
        Cameras that must see a voxel for it to be kept (default: all of them). 0 keeps voxels no
        camera sees (a partial hull, to be intersected with others').
    footprint : int
        Pixels tested per voxel and camera (:func:`voxel_pixels`): the voxel is "in the
        silhouette" if any of them is. 1 is the paper's test of the centre's pixel; the default
        2 also accepts a silhouette pixel whose centre is next to the projected voxel centre, so
        that the hull of exact silhouettes contains the voxelized body (a centre that projects
        inside the silhouette can still fall in a pixel whose own centre is outside).
    block : int
        Edge of the coarse blocks in voxels (1 disables the coarse test).
    """

    def __init__(self, rig: Rig, grid: VoxelGrid, min_views: int | None = None,
                 footprint: int = 2, block: int = 4):
        if min_views is None:
            min_views = len(rig)
        if isinstance(min_views, bool) or not 0 <= int(min_views) <= len(rig):
            raise ValueError(f"min_views: expected an integer in [0, {len(rig)}], got {min_views!r}")
        if footprint not in (1, 2, 3):
            raise ValueError(f"footprint: expected 1, 2 or 3 pixels, got {footprint!r}")
        if int(block) < 1:
            raise ValueError(f"block: expected an integer >= 1, got {block!r}")
        self.rig, self.grid, self.min_views = rig, grid, int(min_views)
        self.footprint, self.block = int(footprint), int(block)
        self.lut = voxel_pixels(rig, grid, self.footprint)
        self.n_views = (self.lut[..., 0] != UNSEEN).sum(axis=0).astype(np.int32)
        self.views_ok = self.n_views >= self.min_views
        self._sizes = np.array([cam.size for cam in rig], np.int64)       # (C, 2) w, h
        self._rects, self._all_seen = self._block_rects()

    @property
    def in_view(self) -> np.ndarray:
        """(X, Y, Z) bool: voxels seen by at least ``min_views`` cameras."""
        return self.views_ok.reshape(self.grid.shape)

    def _block_rects(self):
        """Per camera and block: the pixel rectangle (r0, c0, r1, c1) covering the footprints of
        the block's voxels, and whether the camera sees every voxel of the block."""
        X, Y, Z = self.grid.shape
        b = self.block
        n_blocks = (-(-X // b)) * (-(-Y // b)) * (-(-Z // b))
        C = len(self.rig)
        rects = np.zeros((C, n_blocks, 4), np.int32)
        all_seen = np.zeros((C, n_blocks), np.bool_)
        _block_rects(self.lut, np.array(self.grid.shape, np.int64), b, self.footprint, rects, all_seen)
        return rects, all_seen

    def carve(self, masks: Sequence[np.ndarray]) -> np.ndarray:
        """The visual hull (X, Y, Z) bool of one frame's silhouettes (one (H, W) bool per camera).

        An empty mask empties the hull (in every voxel that camera sees); an all-true mask
        carves nothing.
        """
        masks = check_masks(self.rig, masks)
        C = len(masks)
        H1 = int(self._sizes[:, 1].max()) + 1
        W1 = int(self._sizes[:, 0].max()) + 1
        integrals = np.zeros((C, H1, W1), np.int32)
        for c, m in enumerate(masks):
            integrals[c, : m.shape[0] + 1, : m.shape[1] + 1] = cv2.integral(m.view(np.uint8), sdepth=cv2.CV_32S)
        out = np.empty(self.grid.n_voxels, np.bool_)
        _carve(integrals, self._sizes, self.lut, self._rects, self._all_seen, self.views_ok,
               np.array(self.grid.shape, np.int64), self.block, self.footprint, out)
        return out.reshape(self.grid.shape)


def carve_naive(rig: Rig, grid: VoxelGrid, masks: Sequence[np.ndarray],
                min_views: int | None = None, footprint: int = 2) -> np.ndarray:
    """The same hull as :meth:`HullCarver.carve`, projecting every voxel every call and testing
    footprints pixel by pixel (the oracle and the benchmark baseline)."""
    masks = check_masks(rig, masks)
    if min_views is None:
        min_views = len(rig)
    centres = grid.centres()
    keep = np.ones(len(centres), bool)
    views = np.zeros(len(centres), int)
    for cam, m in zip(rig, masks):
        h, w = m.shape
        seen, top_left = footprints(cam, centres, footprint)
        inside = np.zeros(len(centres), bool)
        col0, row0 = top_left[seen, 0].astype(int), top_left[seen, 1].astype(int)
        hit = np.zeros(len(col0), bool)
        for dr in range(footprint):
            for dc in range(footprint):
                r, c = row0 + dr, col0 + dc
                ok = (r >= 0) & (r < h) & (c >= 0) & (c < w)
                hit[ok] |= m[r[ok], c[ok]]
        inside[seen] = hit
        keep &= inside | ~seen
        views += seen
    return (keep & (views >= min_views)).reshape(grid.shape)


def hull_silhouette(camera, grid: VoxelGrid, occupancy: np.ndarray) -> np.ndarray:
    """The image (H, W) bool of the occupied voxels seen by ``camera``, each drawn as a disk of
    the size of a sphere with the voxel's volume (for checking a hull against silhouettes and
    for overlays)."""
    occ = grid.check(occupancy)
    w, h = camera.size
    out = np.zeros((h, w), np.uint8)
    if not occ.any():
        return out.astype(bool)
    inner = occ.copy()
    inner[1:-1, 1:-1, 1:-1] &= (occ[:-2, 1:-1, 1:-1] & occ[2:, 1:-1, 1:-1] & occ[1:-1, :-2, 1:-1]
                                & occ[1:-1, 2:, 1:-1] & occ[1:-1, 1:-1, :-2] & occ[1:-1, 1:-1, 2:])
    inner[[0, -1]] = False
    inner[:, [0, -1]] = False
    inner[:, :, [0, -1]] = False
    pts = grid.points(occ & ~inner)                       # the surface is enough
    z = camera.to_camera(pts)[:, 2]
    uv = camera.project(pts)
    ok = np.isfinite(uv).all(axis=1) & (z > 0)
    uv, z = uv[ok], z[ok]
    radius = camera.K[0, 0] * 0.62 * grid.voxel_size / z
    col, row = np.floor(uv[:, 0] + 0.5).astype(int), np.floor(uv[:, 1] + 0.5).astype(int)
    inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    for r in np.unique(np.maximum(np.rint(radius[inside]), 0).astype(int)):
        sel = inside & (np.maximum(np.rint(radius), 0).astype(int) == r)
        layer = np.zeros((h, w), np.uint8)
        layer[row[sel], col[sel]] = 1
        if r > 0:
            layer = cv2.dilate(layer, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
        out |= layer
    return out.astype(bool)


def intersect_partial_hulls(partials: Sequence[np.ndarray], in_view: np.ndarray) -> np.ndarray:
    """The hull of all cameras from partial hulls of camera groups (each carved with
    ``min_views=0``) and the whole rig's ``in_view`` (X, Y, Z) bool."""
    partials = list(partials)
    if not partials:
        raise ValueError("partials: expected at least one partial hull, got none")
    out = in_view.copy()
    for i, p in enumerate(partials):
        if p.shape != in_view.shape or p.dtype != bool:
            raise ValueError(f"partials[{i}]: expected a {in_view.shape} bool array, got {p.dtype} {p.shape}")
        out &= p
    return out


@njit(inline="always")
def _rect_sum(I, r0, c0, r1, c1, h, w):
    """Silhouette pixels in rows r0..r1, columns c0..c1 (inclusive, clipped to h x w)."""
    r0, c0 = max(r0, 0), max(c0, 0)
    r1, c1 = min(r1, h - 1), min(c1, w - 1)
    if r0 > r1 or c0 > c1:
        return 0
    return I[r1 + 1, c1 + 1] - I[r0, c1 + 1] - I[r1 + 1, c0] + I[r0, c0]


@njit(parallel=True, cache=True)
def _carve(integrals, sizes, lut, rects, all_seen, views_ok, shape, b, k, out):
    X, Y, Z = shape[0], shape[1], shape[2]
    nbx, nby, nbz = (X + b - 1) // b, (Y + b - 1) // b, (Z + b - 1) // b
    C = integrals.shape[0]
    for blk in prange(nbx * nby * nbz):
        bx = blk // (nby * nbz)
        by = (blk // nbz) % nby
        bz = blk % nbz
        empty = False
        for c in range(C):
            if all_seen[c, blk] and _rect_sum(integrals[c], rects[c, blk, 0], rects[c, blk, 1],
                                              rects[c, blk, 2], rects[c, blk, 3],
                                              sizes[c, 1], sizes[c, 0]) == 0:
                empty = True
                break
        for i in range(bx * b, min(bx * b + b, X)):
            for j in range(by * b, min(by * b + b, Y)):
                base = (i * Y + j) * Z
                for kk in range(bz * b, min(bz * b + b, Z)):
                    v = base + kk
                    if empty or not views_ok[v]:
                        out[v] = False
                        continue
                    keep = True
                    for c in range(C):
                        r0 = lut[c, v, 0]
                        if r0 == UNSEEN:
                            continue
                        c0 = lut[c, v, 1]
                        if _rect_sum(integrals[c], r0, c0, r0 + k - 1, c0 + k - 1,
                                     sizes[c, 1], sizes[c, 0]) == 0:
                            keep = False
                            break
                    out[v] = keep


@njit(parallel=True, cache=True)
def _block_rects(lut, shape, b, k, rects, all_seen):
    X, Y, Z = shape[0], shape[1], shape[2]
    nby, nbz = (Y + b - 1) // b, (Z + b - 1) // b
    n_blocks = rects.shape[1]
    for c in range(lut.shape[0]):
        for blk in prange(n_blocks):
            bx, by, bz = blk // (nby * nbz), (blk // nbz) % nby, blk % nbz
            r0, c0, r1, c1 = 2**31 - 1, 2**31 - 1, -(2**31), -(2**31)
            seen_all = True
            for i in range(bx * b, min(bx * b + b, X)):
                for j in range(by * b, min(by * b + b, Y)):
                    for kk in range(bz * b, min(bz * b + b, Z)):
                        v = (i * Y + j) * Z + kk
                        row, col = lut[c, v, 0], lut[c, v, 1]
                        if row == UNSEEN:
                            seen_all = False
                            continue
                        r0, r1 = min(r0, row), max(r1, row + k - 1)
                        c0, c1 = min(c0, col), max(c1, col + k - 1)
            rects[c, blk, 0], rects[c, blk, 1], rects[c, blk, 2], rects[c, blk, 3] = r0, c0, r1, c1
            all_seen[c, blk] = seen_all and r1 >= r0
