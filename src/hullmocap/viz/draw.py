"""Drawing on camera images: mask outlines, tracked features, the projected skeleton.

Pure functions: an image ``(H, W, 3)`` uint8 BGR is drawn on in place and returned. Pixel
coordinates follow docs/conventions.md ((u, v) = (column, row), origin at the centre of the
top-left pixel); NaN coordinates are skipped. Drawing is anti-aliased at sub-pixel precision.

Colours (BGR), the same in every picture of the report (docs/report.md):
silhouette outline white, reprojected hull outline yellow, the person's left side of the
skeleton blue-green, the right side orange, the centre line light grey, features magenta,
the true skeleton (synthetic captures) red.
"""

from __future__ import annotations

import cv2
import numpy as np

from hullmocap.skeleton.joints import FEATURE_NAMES, JOINT_INDEX, JOINT_NAMES
from hullmocap.validate import as_array

#: the skeleton's bones as pairs of standard joints (JOINT_NAMES)
BONES: tuple[tuple[str, str], ...] = (
    ("head", "neck"), ("neck", "pelvis"),
    ("neck", "l_shoulder"), ("l_shoulder", "l_elbow"), ("l_elbow", "l_hand"),
    ("neck", "r_shoulder"), ("r_shoulder", "r_elbow"), ("r_elbow", "r_hand"),
    ("pelvis", "l_hip"), ("l_hip", "l_knee"), ("l_knee", "l_foot"),
    ("pelvis", "r_hip"), ("r_hip", "r_knee"), ("r_knee", "r_foot"),
)
#: BONES as index pairs into JOINT_NAMES
BONE_INDEX: tuple[tuple[int, int], ...] = tuple((JOINT_INDEX[a], JOINT_INDEX[b]) for a, b in BONES)

SILHOUETTE_BGR = (255, 255, 255)
HULL_BGR = (0, 220, 255)
LEFT_BGR = (230, 200, 0)
RIGHT_BGR = (0, 140, 255)
CENTRE_BGR = (210, 210, 210)
FEATURE_BGR = (255, 0, 255)
TRUTH_BGR = (60, 40, 235)
_SHIFT = 4                      # cv2 fixed-point bits: 1/16 pixel
_AA = cv2.LINE_AA


def side_colour(joint: str) -> tuple[int, int, int]:
    """BGR colour of a joint or of the bone ending there: left, right or centre."""
    return LEFT_BGR if joint.startswith("l_") else RIGHT_BGR if joint.startswith("r_") else CENTRE_BGR


def _fixed(uv: np.ndarray) -> np.ndarray:
    """Pixel coordinates (N, 2) as cv2 fixed-point integers (pixel centres at integers)."""
    return np.rint(uv * (1 << _SHIFT)).astype(np.int32)


def _check_image(image) -> np.ndarray:
    if not (isinstance(image, np.ndarray) and image.dtype == np.uint8 and image.ndim == 3
            and image.shape[2] == 3):
        got = f"{image.dtype} {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
        raise ValueError(f"image: expected an (H, W, 3) uint8 BGR array, got {got}")
    return image


def draw_outline(image: np.ndarray, mask, colour=SILHOUETTE_BGR, thickness: int = 1,
                 scale: float = 1.0) -> np.ndarray:
    """Draw the outline of ``mask`` on ``image``.

    Parameters
    ----------
    image : (H', W', 3) uint8 BGR, drawn on in place
    mask : (H, W) bool, in camera pixels
    colour : BGR
    thickness : int, pixels of ``image``
    scale : float
        ``image`` is the camera image enlarged ``scale`` times (H' = scale * H).
    """
    img = _check_image(image)
    m = np.asarray(mask)
    if m.ndim != 2 or m.dtype != bool:
        raise ValueError(f"mask: expected an (H, W) bool array, got {m.dtype} {m.shape}")
    contours, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
    if contours:
        # contour points are pixel centres of the boundary pixels of the camera image
        scaled = [_fixed(to_image_pixels(c.reshape(-1, 2).astype(float), scale)).reshape(-1, 1, 2)
                  for c in contours]
        cv2.polylines(img, scaled, True, colour, thickness, _AA, _SHIFT)
    return img


def to_image_pixels(uv: np.ndarray, scale: float) -> np.ndarray:
    """Camera pixels (N, 2) to the pixels of the camera image enlarged ``scale`` times: a pixel
    centre u maps to (u + 0.5) * scale - 0.5."""
    return (np.asarray(uv, float) + 0.5) * scale - 0.5


def draw_features(image: np.ndarray, uv, names=FEATURE_NAMES, colour=FEATURE_BGR,
                  scale: float = 1.0, labels: bool = True) -> np.ndarray:
    """Draw tracked features as dots with their names.

    Parameters
    ----------
    image : (H', W', 3) uint8 BGR, drawn on in place
    uv : (N, 2) float, camera pixels; NaN rows (not tracked) are skipped
    names : N names (labels)
    scale : float, as in :func:`draw_outline`
    """
    img = _check_image(image)
    pts = as_array(uv, "uv", (len(names), 2), finite=False)
    radius = max(2.0, 1.5 * scale)
    font = 0.3 * max(1.0, scale * 0.75)
    for p, name in zip(to_image_pixels(pts, scale), names):
        if not np.all(np.isfinite(p)):
            continue
        c = _fixed(p[None])[0]
        cv2.circle(img, tuple(int(v) for v in c), int(radius * (1 << _SHIFT)), colour, -1, _AA, _SHIFT)
        if labels:
            org = (int(p[0] + radius + 2), int(p[1] - radius - 1))
            cv2.putText(img, name, org, cv2.FONT_HERSHEY_SIMPLEX, font, (0, 0, 0), 3, _AA)
            cv2.putText(img, name, org, cv2.FONT_HERSHEY_SIMPLEX, font, colour, 1, _AA)
    return img


def draw_skeleton(image: np.ndarray, uv, scale: float = 1.0, thickness: int = 2,
                  colour=None) -> np.ndarray:
    """Draw the 15 standard joints, projected, as bones (:data:`BONES`) and joint dots.

    Parameters
    ----------
    image : (H', W', 3) uint8 BGR, drawn on in place
    uv : (15, 2) float, camera pixels of the joints in JOINT_NAMES order; a bone with a NaN end
        is skipped
    scale : float, as in :func:`draw_outline`
    colour : BGR or None
        One colour for the whole skeleton (e.g. the truth); None: by side (:func:`side_colour`).
    """
    img = _check_image(image)
    pts = to_image_pixels(as_array(uv, "uv", (len(JOINT_NAMES), 2), finite=False), scale)
    ok = np.all(np.isfinite(pts), axis=1)
    fixed = _fixed(np.where(ok[:, None], pts, 0.0))
    for (a, b), (na, nb) in zip(BONE_INDEX, BONES):
        if ok[a] and ok[b]:
            cv2.line(img, tuple(map(int, fixed[a])), tuple(map(int, fixed[b])),
                     colour or side_colour(nb), thickness, _AA, _SHIFT)
    r = int(max(1.5, thickness) * (1 << _SHIFT))
    for j, name in enumerate(JOINT_NAMES):
        if ok[j]:
            cv2.circle(img, tuple(map(int, fixed[j])), r, colour or side_colour(name), -1, _AA, _SHIFT)
    return img


def draw_label(image: np.ndarray, text: str, org=(6, 16), size: float = 0.45) -> np.ndarray:
    """Write ``text`` (white on a dark outline) at pixel ``org`` (x, y of the baseline)."""
    img = _check_image(image)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, size, (0, 0, 0), 3, _AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, size, (255, 255, 255), 1, _AA)
    return img
