"""The exact renderer of synthetic frames: analytic ray casting of the body, the floor shadow,
shading, illumination drift and sensor noise.

Per camera and frame, each primitive is ray-cast only inside the image window that its bounding
sphere projects to (culling; ``cull=False`` casts every pixel, the oracle the tests compare
with). Masks are exact per pixel centre: a pixel is body iff its centre ray hits a primitive.
The image then goes through a small lens blur (``blur_sigma`` pixels), so that boundary pixels
mix body and background as a real camera's do, then gain, noise and 8-bit quantization.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from hullmocap.camera.model import Camera, Rig

from .bodyshape import FEATURE_LIMBS, FEATURE_PRIMITIVES, SHIRT, SKIN, TROUSERS
from .scene import Background, Room, RoomTextures, shadow_rays

AMBIENT, DIFFUSE = 0.5, 0.55
#: a floor pixel is "shadow" in the truth when the shadow darkens it by at least this fraction
SHADOW_TRUTH_DARKENING = 0.05
#: a feature is "visible" in a camera when at least this fraction of its skin region is unoccluded
VISIBLE_FRACTION = 0.5


@dataclass
class CameraFrame:
    """One camera's rendering of one frame.

    ``image``: (H, W, 3) uint8 BGR; ``mask``: (H, W) bool body; ``shadow``: (H, W) bool cast
    shadow (outside the body); ``label``: (H, W) int16, primitive index + 1 or 0;
    ``visible_fraction``: (5,) fraction of each feature's skin region in view, where the
    feature's own limb (neck, forearm, shank) covering its end does not count as occlusion.
    """

    image: np.ndarray
    mask: np.ndarray
    shadow: np.ndarray
    label: np.ndarray
    visible_fraction: np.ndarray


def cast_body(camera: Camera, rays: np.ndarray, prims, cull: bool = True, track=()):
    """Ray-cast ``prims`` through every pixel centre of ``camera``.

    Parameters
    ----------
    rays : (H, W, 3) unit world directions of the pixel centres.
    prims : list of (primitive, material).
    track : indices of primitives whose unoccluded pixels to return.

    Returns
    -------
    depth : (H, W) float, distance along the ray (inf = background)
    label : (H, W) int16, index + 1 of the nearest primitive (0 = background)
    hits : (len(prims),) int, pixels each primitive covers when nothing occludes it
    tracked : dict index -> (H, W) bool, those pixels, for the primitives in ``track``
    """
    h, w = rays.shape[:2]
    depth = np.full((h, w), np.inf)
    label = np.zeros((h, w), np.int16)
    hits = np.zeros(len(prims), int)
    tracked = {i: np.zeros((h, w), bool) for i in track}
    origin = camera.center
    fx = camera.K[0, 0]
    for idx, (prim, _) in enumerate(prims):
        window = _window(camera, prim, fx, w, h) if cull else (0, w, 0, h)
        if window is None:
            continue
        u0, u1, v0, v1 = window
        sub = rays[v0:v1, u0:u1]
        t = prim.intersect(origin, sub.reshape(-1, 3)).reshape(sub.shape[:2])
        hit = np.isfinite(t)
        n_hit = int(hit.sum())
        if n_hit == 0:
            continue
        hits[idx] = n_hit
        if idx in tracked:
            tracked[idx][v0:v1, u0:u1] = hit
        d = depth[v0:v1, u0:u1]
        closer = t < d
        d[closer] = t[closer]
        label[v0:v1, u0:u1][closer] = idx + 1
    return depth, label, hits, tracked


def _window(camera: Camera, prim, fx: float, w: int, h: int):
    """Pixel window (u0, u1, v0, v1) that contains the primitive's image, or None if none."""
    centre, radius = prim.bounds
    z = camera.to_camera(centre[None])[0, 2]
    if z - radius <= 0.05:
        return 0, w, 0, h
    uv = camera.project(centre[None])[0]
    if not np.all(np.isfinite(uv)):
        return 0, w, 0, h
    r_px = fx * radius / np.sqrt(z * z - radius * radius) * 1.2 + 3.0
    u0, u1 = int(np.floor(uv[0] - r_px)), int(np.ceil(uv[0] + r_px)) + 1
    v0, v1 = int(np.floor(uv[1] - r_px)), int(np.ceil(uv[1] + r_px)) + 1
    u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, w), min(v1, h)
    if u0 >= u1 or v0 >= v1:
        return None
    return u0, u1, v0, v1


class Renderer:
    """Renders frames of a body moving in the room for every camera of ``rig``.

    Built once per capture: per-camera rays, background images and shadow-map lookups.
    """

    def __init__(self, rig: Rig, room: Room, seed: int, noise_sigma: float = 2.0,
                 blur_sigma: float = 0.0):
        self.rig, self.room, self.seed, self.noise_sigma = rig, room, seed, noise_sigma
        self.blur_sigma = blur_sigma
        textures = RoomTextures(room, seed)
        self.backgrounds = [Background(cam, room, textures) for cam in rig]
        self._floor_points, extent, cell = shadow_rays(room)
        self._map_n = int(round(2 * extent / cell))
        self._light = room.light_dir
        #: BGR albedo of each material, [0, 255]
        self.albedo = {SKIN: np.array(room.skin, float), SHIRT: np.array(room.shirt, float),
                       TROUSERS: np.array(room.trousers, float)}

    def shadow_map(self, prims) -> np.ndarray:
        """Soft shadow (n, n) float32 in [0, 1] on the floor grid of ``room`` (row = y, col = x)."""
        n, room, L = self._map_n, self.room, self._light
        occ = np.zeros((n, n), np.float32)
        pts = self._floor_points.reshape(n, n, 3)
        for prim, _ in prims:
            centre, radius = prim.bounds
            foot = centre - centre[2] / L[2] * L
            r = radius / L[2] + room.shadow_cell
            lo = np.floor((foot[:2] - r + room.shadow_extent) / room.shadow_cell).astype(int)
            hi = np.ceil((foot[:2] + r + room.shadow_extent) / room.shadow_cell).astype(int) + 1
            c0, r0 = np.maximum(lo, 0)
            c1, r1 = np.minimum(hi, n)
            if c0 >= c1 or r0 >= r1:
                continue
            sub = pts[r0:r1, c0:c1].reshape(-1, 3)
            t = prim.intersect(sub, np.broadcast_to(L, sub.shape))
            occ[r0:r1, c0:c1] = np.maximum(occ[r0:r1, c0:c1],
                                           np.isfinite(t).reshape(r1 - r0, c1 - c0))
        sigma = room.shadow_blur / room.shadow_cell
        return cv2.GaussianBlur(occ, (0, 0), sigma)

    def render(self, prims, frame: int, gain: float = 1.0, cull: bool = True,
               noise: bool = True) -> list[CameraFrame]:
        """All cameras' :class:`CameraFrame` for one frame's primitives.

        ``frame`` seeds the sensor noise (with the capture seed and the camera index), so a
        frame renders to the same bytes whatever order frames are rendered in.
        """
        shadow = self.shadow_map(prims)
        out = []
        for c, (cam, bg) in enumerate(zip(self.rig, self.backgrounds)):
            depth, label, _, own = cast_body(cam, bg.rays, prims, cull=cull, track=FEATURE_PRIMITIVES)
            mask = label > 0
            s = cv2.remap(shadow, bg.shadow_map_x, bg.shadow_map_y, cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
            darkening = self.room.shadow_strength * s
            darkening[mask] = 0.0
            img = bg.image * (1.0 - darkening)[..., None]
            self._shade(img, cam, bg.rays, depth, label, prims)
            frac = np.zeros(len(FEATURE_PRIMITIVES))
            for i, (feat, limb) in enumerate(zip(FEATURE_PRIMITIVES, FEATURE_LIMBS)):
                free = own[feat]
                n = free.sum()
                seen = (label == feat + 1) | ((label == limb + 1) & free)
                frac[i] = (seen & free).sum() / n if n else 0.0
            out.append(CameraFrame(self.sensor(img, gain, frame, c, noise), mask,
                                   darkening >= SHADOW_TRUTH_DARKENING, label, frac))
        return out

    def render_background(self, index: int, gain: float = 1.0, noise: bool = True) -> list[np.ndarray]:
        """The empty room, one (H, W, 3) uint8 image per camera; ``index`` seeds the noise."""
        return [self.sensor(bg.image.copy(), gain, -1 - index, c, noise)
                for c, bg in enumerate(self.backgrounds)]

    def _shade(self, img, cam, rays, depth, label, prims) -> None:
        L = self._light
        for idx, (prim, material) in enumerate(prims):
            sel = label == idx + 1
            if not sel.any():
                continue
            pts = cam.center + depth[sel][:, None] * rays[sel]
            lambert = np.clip(prim.normals(pts) @ L, 0.0, None)
            img[sel] = self.albedo[material] * (AMBIENT + DIFFUSE * lambert)[:, None]

    def sensor(self, img: np.ndarray, gain: float, frame: int, cam_index: int, noise: bool) -> np.ndarray:
        """Optics and sensor: lens blur, illumination gain, noise, 8-bit quantization."""
        if self.blur_sigma > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.blur_sigma)
        if gain != 1.0:
            img *= gain
        if noise and self.noise_sigma > 0:
            rng = np.random.default_rng([self.seed, frame + 1_000_000, cam_index])
            img += rng.standard_normal(img.shape, dtype=np.float32) * self.noise_sigma
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)
