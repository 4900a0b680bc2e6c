"""One tracker step in one call: back-projection, silhouette, CamShift, window clamp, moments.

The OpenCV chain it replaces (``calcBackProject``, a multiplication by the silhouette,
``CamShift``, the tracker's growth clamp, ``moments``) is mostly per-call overhead on windows
of a few hundred pixels (docs/tracking.md, "Why these settings"); here it is one numba call. It is
OpenCV's algorithm (``modules/video/src/camshift.cpp``, ``modules/imgproc/src/moments.cpp``),
step for step: raw moments of uint8 images are exact integer sums, so every branch and
rounding comes out as OpenCV's. The back-projection is a lookup table built by
``cv2.calcBackProject`` itself (:func:`backprojection_table`), so that part is OpenCV's by
construction. ``tests/test_tracking.py`` holds the kernel to the OpenCV chain.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numba import njit

_TOLERANCE = 10                  # CamShift's margin around the mean-shift window (OpenCV's)
_DBL_EPSILON = np.finfo(np.float64).eps


def _hsv_division_tables():
    """OpenCV's tables for 8-bit BGR -> HSV (``RGB2HSV_b`` in color_hsv): 255 / v and
    180 / (6 diff) in 12-bit fixed point, rounded as ``saturate_cast<int>`` (to nearest even)."""
    i = np.arange(1, 256, dtype=np.float64)
    sdiv = np.zeros(256, np.int64)
    hdiv = np.zeros(256, np.int64)
    sdiv[1:] = np.rint((255 << _HSV_SHIFT) / i)
    hdiv[1:] = np.rint((180 << _HSV_SHIFT) / (6.0 * i))
    return sdiv, hdiv


_HSV_SHIFT = 12
_SDIV, _HDIV = _hsv_division_tables()


@njit(cache=True)
def _hue_saturation(b, g, r, sdiv, hdiv):
    """Hue (0-179) and saturation (0-255) of one BGR pixel, as ``cv2.cvtColor(...,
    COLOR_BGR2HSV)`` computes them for uint8 (integer arithmetic, the same tables)."""
    v = max(b, g, r)
    diff = v - min(b, g, r)
    s = (diff * sdiv[v] + (1 << (_HSV_SHIFT - 1))) >> _HSV_SHIFT
    if v == r:
        h = g - b
    elif v == g:
        h = b - r + 2 * diff
    else:
        h = r - g + 4 * diff
    h = (h * hdiv[diff] + (1 << (_HSV_SHIFT - 1))) >> _HSV_SHIFT
    if h < 0:
        h += 180
    return h, s


@njit(cache=True)
def bgr_to_hue_saturation(image):
    """(H, W, 3) uint8 BGR -> hue and saturation planes (H, W, 2) uint8, as OpenCV's HSV."""
    H, W = image.shape[:2]
    out = np.empty((H, W, 2), np.uint8)
    for j in range(H):
        for i in range(W):
            h, s = _hue_saturation(np.int64(image[j, i, 0]), np.int64(image[j, i, 1]),
                                   np.int64(image[j, i, 2]), _SDIV, _HDIV)
            out[j, i, 0], out[j, i, 1] = h, s
    return out


def backprojection_table(hist: np.ndarray, ranges=(0, 180, 0, 256)) -> np.ndarray:
    """(256, 256) uint8: ``cv2.calcBackProject`` of a hue-saturation histogram ``hist`` for
    every (hue, saturation) byte pair, so that ``table[h, s]`` is its back-projection."""
    hs = np.empty((256, 256, 3), np.uint8)
    hs[..., 0] = np.arange(256, dtype=np.uint8)[:, None]
    hs[..., 1] = np.arange(256, dtype=np.uint8)[None, :]
    hs[..., 2] = 0
    return cv2.calcBackProject([hs], [0, 1], hist, list(ranges), 1)


@njit(cache=True)
def _round(x):
    return int(np.rint(x))      # cvRound: to nearest, ties to even


@njit(cache=True)
def _moments(bp, x, y, w, h):
    """Raw moments m00, m10, m01, m20, m11, m02 of ``bp[y:y+h, x:x+w]`` in its own
    coordinates (exact: integer sums), and the central mu20, mu11, mu02 as OpenCV's
    ``Moments`` constructor computes them."""
    m00 = m10 = m01 = m20 = m11 = m02 = 0
    for j in range(h):
        row = bp[y + j]
        s0 = s1 = s2 = 0
        for i in range(w):
            v = np.int64(row[x + i])
            s0 += v
            s1 += v * i
            s2 += v * i * i
        m00 += s0
        m10 += s1
        m20 += s2
        m01 += s0 * j
        m11 += s1 * j
        m02 += s0 * j * j
    f00, f10, f01 = float(m00), float(m10), float(m01)
    cx = cy = 0.0
    if abs(f00) > _DBL_EPSILON:
        inv = 1.0 / f00
        cx, cy = f10 * inv, f01 * inv
    mu20 = float(m20) - f10 * cx
    mu11 = float(m11) - f10 * cy
    mu02 = float(m02) - f01 * cy
    return f00, f10, f01, mu20, mu11, mu02


@njit(cache=True)
def _intersect(x, y, w, h, W, H):
    """``Rect(x, y, w, h) & Rect(0, 0, W, H)``; the empty rectangle is (0, 0, 0, 0)."""
    x0, y0 = max(x, 0), max(y, 0)
    x1, y1 = min(x + w, W), min(y + h, H)
    if w <= 0 or h <= 0 or x1 <= x0 or y1 <= y0:
        return 0, 0, 0, 0
    return x0, y0, x1 - x0, y1 - y0


@njit(cache=True)
def _camshift(bp, x, y, w, h, iterations, eps):
    """``cv2.CamShift(bp, (x, y, w, h), (EPS | COUNT, iterations, eps))``'s window."""
    H, W = bp.shape
    if w <= 0 or h <= 0:
        raise ValueError("CamShift: input window has non-positive sizes")
    ww, wh = _intersect(x, y, w, h, W, H)[2:]        # meanShift's window, clipped first
    cx, cy, cw, ch = x, y, w, h
    eps2 = _round(max(eps, 0.0) ** 2)                # 0 for eps < 0.71: all iterations run
    for _ in range(max(iterations, 1)):
        cx, cy, cw, ch = _intersect(cx, cy, cw, ch, W, H)
        if cw == 0 and ch == 0 and cx == 0 and cy == 0:
            cx, cy = W // 2, H // 2
        cw, ch = max(cw, 1), max(ch, 1)
        m00, m10, m01 = _moments(bp, cx, cy, cw, ch)[:3]
        if abs(m00) < _DBL_EPSILON:
            break
        dx = _round(m10 / m00 - ww * 0.5)
        dy = _round(m01 / m00 - wh * 0.5)
        nx, ny = min(max(cx + dx, 0), W - cw), min(max(cy + dy, 0), H - ch)
        dx, dy, cx, cy = nx - cx, ny - cy, nx, ny
        if dx * dx + dy * dy < eps2:
            break
    x, y, w, h = cx - _TOLERANCE, cy - _TOLERANCE, cw + 2 * _TOLERANCE, ch + 2 * _TOLERANCE
    x, y = max(x, 0), max(y, 0)
    if x + w > W:
        w = W - x
    if y + h > H:
        h = H - y
    m00, m10, m01, mu20, mu11, mu02 = _moments(bp, x, y, w, h)
    if abs(m00) < _DBL_EPSILON:
        return x, y, w, h
    inv = 1.0 / m00
    xc = _round(m10 * inv + x)
    yc = _round(m01 * inv + y)
    a, b, c = mu20 * inv, mu11 * inv, mu02 * inv
    square = math.sqrt(4 * b * b + (a - c) * (a - c))
    theta = math.atan2(2 * b, a - c + square)
    cs, sn = math.cos(theta), math.sin(theta)
    rotate_a = max(0.0, cs * cs * mu20 + 2 * cs * sn * mu11 + sn * sn * mu02)
    rotate_c = max(0.0, sn * sn * mu20 - 2 * cs * sn * mu11 + cs * cs * mu02)
    length = math.sqrt(rotate_a * inv) * 4
    width = math.sqrt(rotate_c * inv) * 4
    if length < width:
        length, width = width, length
        cs, sn = sn, cs
    t0 = max(_round(abs(length * cs)), _round(abs(width * sn))) + 2
    w = min(t0, (W - xc) * 2)
    t0 = max(_round(abs(length * sn)), _round(abs(width * cs))) + 2
    h = min(t0, (H - yc) * 2)
    x = max(0, xc - w // 2)                          # C's int division; w > 0 here
    y = max(0, yc - h // 2)
    return x, y, min(W - x, w), min(H - y, h)


@njit(cache=True)
def backproject(bgr, mask, table):
    """(h, w) uint8: ``table[hue, saturation]`` (from :func:`backprojection_table`, or any
    (256, 256) uint8 table) of each pixel of ``bgr`` (h, w, 3) uint8 where ``mask`` (h, w) is
    set, 0 elsewhere; hue and saturation as OpenCV's HSV, computed inside the mask only."""
    H, W = mask.shape
    bp = np.zeros((H, W), np.uint8)
    for j in range(H):
        for i in range(W):
            if mask[j, i]:
                hh, ss = _hue_saturation(np.int64(bgr[j, i, 0]), np.int64(bgr[j, i, 1]),
                                         np.int64(bgr[j, i, 2]), _SDIV, _HDIV)
                bp[j, i] = table[hh, ss]
    return bp


@njit(cache=True)
def track_step(bgr, mask, table, x, y, w, h, max_w, max_h, iterations, eps):
    """One tracker step in a search window: ``bgr`` (h, w, 3) uint8 and ``mask`` (h, w) uint8
    0/1 of the window (hue and saturation computed only inside the silhouette), ``table`` from :func:`backprojection_table`, the start window
    (x, y, w, h) in window coordinates; CamShift with the termination criteria
    (EPS | COUNT, ``iterations``, ``eps``), its window shrunk about its centre to at most ``max_w`` x ``max_h`` and kept inside.

    Returns the window (x, y, w, h) and the moments m00, m10, m01 of the back-projection
    inside it (in its own coordinates), as ``cv2.moments`` gives them."""
    H, W = mask.shape
    bp = backproject(bgr, mask, table)
    x, y, w, h = _camshift(bp, x, y, w, h, iterations, eps)
    if w > max_w:                                    # the tracker's _clamp_window
        x, w = x + (w - max_w) // 2, max_w
    if h > max_h:
        y, h = y + (h - max_h) // 2, max_h
    x, y = max(0, min(x, W - 1)), max(0, min(y, H - 1))
    w, h = max(1, min(w, W - x)), max(1, min(h, H - y))
    m00, m10, m01 = _moments(bp, x, y, w, h)[:3]
    return x, y, w, h, m00, m10, m01

