"""The static room of a synthetic capture: textured floor and walls, a light, the floor shadow.

The room is a box (floor at z = 0) with procedural textures (tiles, panels, smooth colour noise
from the seed), so that background subtraction is not trivial. A directional light casts the
body's shadow onto the floor: a shadow map on a floor grid, found by casting rays from the floor
toward the light, softened by a Gaussian blur. Shadowed floor is darker with the same
chromaticity (a pure gain), as the shadow models of Horprasert et al. and Cheung et al. assume.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import map_coordinates

from hullmocap.camera.model import Camera

FLOOR, WALL_X_NEG, WALL_X_POS, WALL_Y_NEG, WALL_Y_POS, CEILING = range(6)


@dataclass(frozen=True)
class Room:
    """Room geometry and light (metres); ``light``: unit direction *toward* the light."""

    half_size: float = 6.0
    height: float = 3.2
    light: tuple[float, float, float] = (0.35, -0.45, 0.82)
    shadow_strength: float = 0.45   # darkening of fully shadowed floor (0 = none, 1 = black)
    shadow_blur: float = 0.035      # Gaussian sigma of the penumbra, metres
    shadow_cell: float = 0.015      # shadow map resolution, metres
    shadow_extent: float = 3.0      # the shadow map covers [-extent, extent]^2 metres
    #: the person's colours, BGR 0-255 under full light: skin (head, hands, bare feet), shirt,
    #: trousers
    skin: tuple[float, float, float] = (105.0, 140.0, 205.0)
    shirt: tuple[float, float, float] = (70.0, 150.0, 45.0)
    trousers: tuple[float, float, float] = (135.0, 60.0, 45.0)

    @property
    def light_dir(self) -> np.ndarray:
        v = np.asarray(self.light, float)
        return v / np.linalg.norm(v)


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], cells: int) -> np.ndarray:
    """Smooth random field in [-1, 1] of ``shape`` (bicubic upsampling of a coarse grid)."""
    coarse = rng.uniform(-1, 1, (cells, cells)).astype(np.float32)
    return cv2.resize(coarse, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)


class Background:
    """What one camera sees of the empty room: colour image and per-pixel floor coordinates.

    ``image``: (H, W, 3) float32 BGR in [0, 255] before noise; ``floor_xy``: (H, W, 2) float32
    world (x, y) of the floor point seen at each pixel (NaN where the pixel sees a wall);
    ``rays``: (H, W, 3) unit world directions of the pixel centres (distortion included).
    """

    def __init__(self, camera: Camera, room: Room, textures: "RoomTextures"):
        w, h = camera.size
        uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
        rays = camera.rays(np.column_stack([uu.ravel(), vv.ravel()]))
        self.rays = rays.reshape(h, w, 3)
        o = camera.center
        t_all = np.full((len(rays), 6), np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_all[:, FLOOR] = np.where(rays[:, 2] < 0, -o[2] / rays[:, 2], np.inf)
            t_all[:, CEILING] = np.where(rays[:, 2] > 0, (room.height - o[2]) / rays[:, 2], np.inf)
            for axis, (neg, pos) in ((0, (WALL_X_NEG, WALL_X_POS)), (1, (WALL_Y_NEG, WALL_Y_POS))):
                d = rays[:, axis]
                t_all[:, neg] = np.where(d < 0, (-room.half_size - o[axis]) / d, np.inf)
                t_all[:, pos] = np.where(d > 0, (room.half_size - o[axis]) / d, np.inf)
        surface = np.argmin(t_all, axis=1)
        t = t_all[np.arange(len(rays)), surface]
        points = o + t[:, None] * rays
        colour = textures.colour(surface, points)
        self.image = colour.reshape(h, w, 3).astype(np.float32)
        floor = surface == FLOOR
        xy = np.where(floor[:, None], points[:, :2], np.nan)
        self.floor_xy = xy.reshape(h, w, 2).astype(np.float32)
        # shadow-map sampling coordinates for cv2.remap (outside the map -> no shadow)
        cell, ext = room.shadow_cell, room.shadow_extent
        maps = (self.floor_xy + ext) / cell - 0.5
        self.shadow_map_x = np.nan_to_num(maps[..., 0], nan=-10.0)
        self.shadow_map_y = np.nan_to_num(maps[..., 1], nan=-10.0)


class RoomTextures:
    """Procedural colours of floor, walls and ceiling, fixed by the seed."""

    def __init__(self, room: Room, seed: int):
        rng = np.random.default_rng([seed, 7])
        self.room = room
        self.floor_noise = _smooth_noise(rng, (512, 512), 24)
        self.wall_noise = _smooth_noise(rng, (256, 1024), 16)
        self.wall_tint = rng.uniform(-12, 12, (6, 3))

    def _sample(self, field: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Bilinear lookup of ``field`` at fractional coordinates a (rows), b (cols) in [0, 1]."""
        h, w = field.shape
        rows = np.clip(a * (h - 1), 0, h - 1)
        cols = np.clip(b * (w - 1), 0, w - 1)
        return map_coordinates(field, [rows, cols], order=1)

    def colour(self, surface: np.ndarray, points: np.ndarray) -> np.ndarray:
        """BGR colours (N, 3) float in [0, 255] for surface ids (N,) and world points (N, 3)."""
        room = self.room
        out = np.zeros((len(points), 3))
        s = room.half_size
        floor = surface == FLOOR
        if floor.any():
            x, y = points[floor, 0], points[floor, 1]
            tile = 0.6
            checker = ((np.floor(x / tile) + np.floor(y / tile)) % 2)[:, None]
            grout = ((np.abs((x / tile) % 1 - 0.5) > 0.47) | (np.abs((y / tile) % 1 - 0.5) > 0.47))
            base = np.where(checker > 0, [[128, 140, 152]], [[150, 158, 166]]).astype(float)
            n = self._sample(self.floor_noise, (y + s) / (2 * s), (x + s) / (2 * s))
            base = base + 22 * n[:, None] * np.array([[0.9, 1.0, 1.1]])
            base[grout] = [95, 100, 105]
            out[floor] = base
        walls = (surface != FLOOR) & (surface != CEILING)
        if walls.any():
            p = points[walls]
            along = np.where(np.isin(surface[walls], (WALL_X_NEG, WALL_X_POS)), p[:, 1], p[:, 0])
            z = p[:, 2]
            n = self._sample(self.wall_noise, z / room.height, (along + s) / (2 * s))
            panel = (np.floor((along + s) / 0.9) % 2)[:, None]
            base = np.where(panel > 0, [[176, 186, 192]], [[188, 192, 196]]).astype(float)
            base = base + 18 * n[:, None] + self.wall_tint[surface[walls]]
            base[z < 0.12] = [70, 75, 80]            # skirting board
            stripe = np.abs(z - 1.0) < 0.03
            base[stripe] = [110, 120, 150]           # a painted stripe at 1 m
            # a pale skin-coloured poster on two walls: a distractor for the skin trackers
            sw = surface[walls]
            poster = (((sw == WALL_Y_NEG) & (along > 0.8) & (along < 2.0))
                      | ((sw == WALL_X_POS) & (along > -2.2) & (along < -1.2))) & (z > 0.7) & (z < 1.7)
            base[poster] = [150, 172, 205]
            out[walls] = base
        ceiling = surface == CEILING
        out[ceiling] = [205, 208, 210]
        return np.clip(out, 0, 255)


def shadow_rays(room: Room) -> tuple[np.ndarray, float, float]:
    """Floor points (N, 3) of the shadow-map cells and the map's (extent, cell) in metres."""
    n = int(round(2 * room.shadow_extent / room.shadow_cell))
    c = -room.shadow_extent + (np.arange(n) + 0.5) * room.shadow_cell
    xx, yy = np.meshgrid(c, c)
    return np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)]), room.shadow_extent, room.shadow_cell
