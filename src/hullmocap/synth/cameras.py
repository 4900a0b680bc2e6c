"""A ring of synthetic cameras around the capture volume, cam0 and cam1 being the front pair.

The person starts facing +Y; the front pair stands at azimuths 90 deg -+ ``front_half_angle``
(cam0 on the person's right, cam1 on their left). The other cameras are placed by ``layout``:

- ``"ring"``: evenly spread over the rest of the circle. With 4 cameras this puts each back
  camera almost opposite a front one (azimuths 60, 120, 220, 320 deg): opposite cameras see
  nearly the same silhouette, so the hull is carved from about two directions only and is fat
  front to back (too fat for the torso PCA to find the shoulder line).
- ``"axes"`` (the default): the cameras' viewing axes (azimuth modulo 180 deg) evenly spread
  over the half circle the front pair leaves, each camera on the back half of the ring (4
  cameras: 60, 120, 200, 340 deg), as one would place cameras for a visual hull. Each camera looks at the volume centre; its focal length is chosen so that the
whole capture volume is in view with a margin (so every camera sees every voxel).
"""

from __future__ import annotations

import numpy as np

from hullmocap.camera.model import Camera, Rig

LAYOUTS = ("axes", "ring")


def ring_azimuths(n: int, front_half_angle: float, layout: str = "axes") -> np.ndarray:
    """Azimuths (radians, from +X toward +Y) of ``n`` >= 2 ring cameras (module docstring)."""
    if n < 2:
        raise ValueError(f"cameras: expected at least 2, got {n}")
    if layout not in LAYOUTS:
        raise ValueError(f"camera layout: expected one of {LAYOUTS}, got {layout!r}")
    half = min(front_half_angle, np.pi / n)
    front = [np.pi / 2 - half, np.pi / 2 + half]
    if layout == "ring":
        arc = 2 * np.pi - 2 * half
        rest = [np.pi / 2 + half + arc * j / (n - 1) for j in range(1, n - 1)]
    else:
        span = np.pi - 2 * half             # the axes the front pair leaves free
        axes = [np.pi / 2 + half + span * j / (n - 1) for j in range(1, n - 1)]
        rest = [a % np.pi + np.pi for a in axes]          # each camera on the back half
    return np.array(front + rest)


def ring_rig(n: int, size: tuple[int, int], volume_min, volume_max, distance: float = 3.6,
             height=1.7, front_half_angle: float = np.radians(30),
             margin_px: float = 4.0, distortion=None, layout: str = "axes",
             azimuth_jitter=None) -> Rig:
    """The ring rig (see module docstring). ``height``: metres, one for all or (n,) per camera;
    ``distortion``: (C, 5) or (5,) OpenCV coefficients; ``azimuth_jitter``: (n,) radians added
    to each camera's azimuth."""
    heights = np.broadcast_to(np.asarray(height, float), (n,))
    azimuths = ring_azimuths(n, front_half_angle, layout)
    if azimuth_jitter is not None:
        azimuths = azimuths + np.asarray(azimuth_jitter, float)
    vmin, vmax = np.asarray(volume_min, float), np.asarray(volume_max, float)
    target = (vmin + vmax) / 2
    corners = np.array([[x, y, z] for x in (vmin[0], vmax[0]) for y in (vmin[1], vmax[1])
                        for z in (vmin[2], vmax[2])])
    w, h = size
    cams = []
    for i, az in enumerate(azimuths):
        eye = np.array([distance * np.cos(az), distance * np.sin(az), heights[i]])
        probe = Camera.look_at(f"cam{i}", eye, target, size, fx=1.0)
        xc = probe.to_camera(corners)
        if np.any(xc[:, 2] <= 0.1):
            raise ValueError(f"cameras: distance {distance} m puts cam{i} inside the capture volume")
        tan = np.abs(xc[:, :2] / xc[:, 2:3])
        f = min((w / 2 - margin_px) / tan[:, 0].max(), (h / 2 - margin_px) / tan[:, 1].max())
        dist = None
        if distortion is not None:
            d = np.asarray(distortion, float)
            dist = d[i] if d.ndim == 2 else d
            f *= 1.0 - 0.5 * max(0.0, -dist[0])  # leave room for barrel distortion at the edges
        cams.append(Camera.look_at(f"cam{i}", eye, target, size, fx=f, dist=dist))
    return Rig(tuple(cams))
