"""Limb thickness and hip width measured in the initialization frame's silhouettes
(:func:`hullmocap.skeleton.body_estimate.estimate_body` with ``views``; docs/fitting.md, "Body
dimensions").

The hull cannot tell them: at 64^3 a voxel is 3-4 cm, about the radius of a forearm. A camera's
silhouette can. A limb is a band in the image whose width, perpendicular to the limb's projected
axis, is its diameter times the focal length over its depth, whatever the limb's tilt (as long
as it does not point at the camera); at 320x240 and 4.5 m a pixel is about 1.5 cm at the body.
In the initialization pose the arms are spread horizontally and the legs stand slightly apart,
so each limb's middle is seen against the background by most cameras:

- **limb radii**: at 30, 50 and 70 % of each segment (upper arm, forearm, thigh, shank; their
  ends placed from the features and the proportions as in :func:`estimate_body`) and in every
  view, the silhouette is walked from the projected axis point both ways across the projected
  axis until it ends; width times depth over focal length is the diameter. A band that does not
  end within 1.6 times the default diameter (merged with the torso or the other leg) or a
  point off the silhouette does not count; of the rest the lower quartile is taken (a
  silhouette is never narrower than the limb, but where another body part lies behind the limb
  in a view it is wider);
- **hip width**: the thighs' axis points at 50, 70 and 90 % of the thigh are the centres of
  those bands, taken from every view where the band is no wider than 1.3 thighs (the legs
  apart there) and triangulated (the rig's :meth:`~hullmocap.camera.model.Rig.triangulate`); each
  hip lies on the line from its tracked foot through such a point, at the hip height (the
  median over the points found), and ``pelvis_hip`` is half their distance along the body's
  lateral axis.

Each measure is clamped to half and twice the default body's (scaled to the person's height);
where too few views see a limb clearly, the default stays. Written by hand: no library measures
a band's width across a projected 3D line in a mask; OpenCV projects and triangulates.
"""

from __future__ import annotations

import math

import numpy as np

#: where along each segment the width is measured (share of its length)
ALONG = (0.3, 0.5, 0.7)
#: metres: the short step along a limb (or outward) whose projection gives a view's image scale
#: and the direction across the limb
PROBE_M = 0.05


def _across(camera, point: np.ndarray, direction: np.ndarray):
    """(the point's projection (2,), the unit image normal (2,) across the projected axis along
    ``direction`` (3,), metres per pixel at the point), or None where the point is behind the
    camera or the axis within ~17 degrees of the viewing ray."""
    xc = camera.to_camera(point[None])[0]
    if xc[2] <= 0:
        return None
    uv = camera.project(np.stack([point, point + PROBE_M * direction]))
    d = uv[1] - uv[0]
    length = math.hypot(*d)
    metres_per_px = float(xc[2]) / float(0.5 * (camera.K[0, 0] + camera.K[1, 1]))
    if not np.all(np.isfinite(uv)) or length < 0.3 * PROBE_M / metres_per_px:
        return None
    return uv[0], np.array([-d[1], d[0]]) / length, metres_per_px


def _run(mask: np.ndarray, start: np.ndarray, step: np.ndarray, limit: float) -> float | None:
    """How far (px) the silhouette ``mask`` runs from ``start`` (2,) along the unit ``step``
    (2,), to its edge (half a sample past the last inside one); None where ``start`` is off it
    or the run goes on past ``limit`` px."""
    h, w = mask.shape

    def inside(s: float) -> bool:
        x, y = start + s * step
        i, j = int(round(y)), int(round(x))
        return 0 <= i < h and 0 <= j < w and bool(mask[i, j])

    if not inside(0.0):
        return None
    s = 0.0
    while inside(s + 0.5):
        s += 0.5
        if s > limit:
            return None
    return s + 0.25


def band(camera, mask: np.ndarray, point: np.ndarray, direction: np.ndarray, most_m: float):
    """The silhouette band across a limb at ``point`` (3,) metres whose axis runs along the
    unit ``direction`` (3,), in one view (``camera``, ``mask`` (H, W) bool): (centre offset px
    along the image normal, width px, metres per px at the point, the image normal (2,),
    the projected point (2,)), or None where the point projects off the silhouette or outside
    the image, the axis points at the camera, or the band does not end within ``most_m``."""
    got = _across(camera, point, direction)
    if got is None:
        return None
    uv, normal, metres_per_px = got
    plus = _run(mask, uv, normal, most_m / metres_per_px)
    minus = _run(mask, uv, -normal, most_m / metres_per_px)
    if plus is None or minus is None:
        return None
    return (plus - minus) / 2.0, plus + minus, metres_per_px, normal, uv


def limb_radius(views, a: np.ndarray, b: np.ndarray, default: float, most: float = 1.6) -> float | None:
    """The radius (m) of the limb segment ``a`` -> ``b`` (3,) seen in ``views`` (camera, mask)
    pairs (module docstring), or None with fewer than 3 clear widths."""
    direction = (b - a) / np.linalg.norm(b - a)
    radii = []
    for t in ALONG:
        point = a + t * (b - a)
        for camera, mask in views:
            got = band(camera, mask, point, direction, most * 2 * default)
            if got is not None:
                radii.append(0.5 * got[1] * got[2])
    if len(radii) < 3:
        return None
    return float(np.percentile(radii, 25))


def outer_radius(views, point: np.ndarray, direction: np.ndarray, outward: np.ndarray, most_m: float) -> list[float]:
    """Per view (where it can be measured), the distance (m) from a leg's axis point ``point``
    (3,) (the axis along ``direction``) to its silhouette's edge on the side of ``outward`` (3,),
    away from the other leg: the leg's radius, which a band merged with the other leg (the
    thighs close together) does not change."""
    out = []
    for camera, mask in views:
        got = _across(camera, point, direction)
        if got is None:
            continue
        uv, normal, metres_per_px = got
        side = float((camera.project((point + PROBE_M * outward)[None])[0] - uv) @ normal)
        if not abs(side) >= 0.5 * PROBE_M / metres_per_px:      # the outward side nearly along the ray
            continue
        run = _run(mask, uv, math.copysign(1.0, side) * normal, most_m / metres_per_px)
        if run is not None:
            out.append(run * metres_per_px)
    return out


def thigh_point(rig, views, point: np.ndarray, direction: np.ndarray, radius: float) -> np.ndarray | None:
    """The thigh's axis point (3,) near ``point``: the band centres of the views where the band
    is no wider than 1.3 thigh diameters, triangulated; None with fewer than two."""
    uv = np.full((len(views), 1, 2), np.nan)
    seen = 0
    for k, (camera, mask) in enumerate(views):
        got = band(camera, mask, point, direction, 2.5 * 2 * radius)
        if got is None:
            continue
        offset, width, metres_per_px, normal, centre = got
        if width * metres_per_px > 1.3 * 2 * radius:
            continue
        uv[k, 0] = centre + offset * normal
        seen += 1
    if seen < 2:
        return None
    x = rig.triangulate(uv, cameras=[camera.name for camera, _ in views])[0]
    return x if np.all(np.isfinite(x)) else None
