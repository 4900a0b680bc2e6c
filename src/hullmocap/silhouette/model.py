"""Background subtraction with shadow removal: per-pixel colour statistics -> binary silhouettes.

The model (paper section 4, after Cheung et al. 2000 and Horprasert et al. 1999): each pixel's
background colour has a mean ``mu`` and a per-channel standard deviation ``sigma``, learned from
frames of the empty scene. A new colour ``I`` is compared in units of ``sigma``:

- ``d2 = sum(((I - mu) / sigma) ** 2)`` (the Mahalanobis distance, diagonal covariance): at most
  ``background_d2`` -> background;
- otherwise the brightness distortion ``alpha`` (the gain that best explains ``I`` as
  ``alpha * mu``) and the chromaticity distortion ``cd = |(I - alpha mu) / min(sigma,
  shadow_sigma_max)|`` (what the gain cannot explain) decide: ``cd <= shadow_cd`` with
  ``shadow_alpha_min <= alpha < 1`` is a shadow (darker, same chromaticity), with
  ``1 <= alpha <= highlight_alpha_max`` an illumination change; both are background.
  Everything else is the person.

With ``gain_compensation`` (the default) each frame's global colour gain is divided out first:
per channel the median of frame / mean over a grid of pixels (the person and the shadows are a
small share of them: a person filling most of a view biases it), the expected colour
``gain * mu`` clipped at 255 as the camera clips.
Auto-exposure and daylight change a whole image's brightness; the static model's highlight
test takes only gains up to ``highlight_alpha_max``, and per-pixel adaptation cannot follow
pixels the person stands in front of.

The chromaticity test's sigma is capped (``shadow_sigma_max``): with a noisy camera (sensor
noise of 6 grey levels and more) ``shadow_cd`` sigmas are 30 levels of colour, and skin in
front of a skin-coloured wall, darker and of nearly its hue, passed for the wall's shadow (the
hands and face cut out of the silhouette, the init pose not found); a shadow's own colour
noise is then left to the clean-up below.

Then morphological clean-up (opening, closing) and the connected components that are at least
``min_component_fraction`` of the largest one (and ``min_component_area`` pixels) are kept.

The per-pixel classification is a compiled loop (numba): numpy would need a dozen full-image
temporaries per frame; OpenCV has no such model (its MOG2 is the benchmark baseline). The
numpy form is the tests' oracle, ``tests/oracles/silhouette.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numba import njit, prange

BACKGROUND, FOREGROUND, SHADOW, HIGHLIGHT = 0, 1, 2, 3
#: background pixels darker than this (grey levels) say little about the gain
_GAIN_MIN_LEVEL = 10.0


#: frames of the empty scene per camera the background model is fitted to (``[run]
#: background_frames``)
BACKGROUND_FRAMES = 30


@dataclass(frozen=True)
class SilhouetteConfig:
    """Thresholds of the background model (docs/config.md)."""

    sigma_floor: float = 2.5            # grey levels: lowest per-channel sigma (noise, codecs)
    background_d2: float = 16.0         # squared sigma-distance still called background
    shadow_cd: float = 5.0              # chromaticity distortion (sigma units) of shadow/highlight ...
    shadow_sigma_max: float = 3.5       # ... with sigma at most this (grey levels)
    shadow_alpha_min: float = 0.35      # darkest shadow: colour >= 35 % of the background's
    highlight_alpha_max: float = 1.25   # brightest illumination change still background
    open_radius: int = 1                # pixels; 0 = no opening
    close_radius: int = 1               # pixels; 0 = no closing
    min_component_fraction: float = 0.02  # keep components >= this fraction of the largest
    min_component_area: int = 12        # ... and of at least this many pixels
    adaptation_rate: float = 0.0        # 0 = static model; else per-frame update of background pixels
    gain_compensation: bool = True      # each frame's global colour gain divided out first

    def __post_init__(self):
        for key in ("sigma_floor", "background_d2", "shadow_cd", "shadow_alpha_min", "shadow_sigma_max"):
            if not getattr(self, key) > 0:
                raise ValueError(f"silhouette {key}: expected a positive number, got {getattr(self, key)!r}")
        if not self.shadow_alpha_min < 1 <= self.highlight_alpha_max:
            raise ValueError("silhouette: expected shadow_alpha_min < 1 <= highlight_alpha_max, got "
                             f"{self.shadow_alpha_min} and {self.highlight_alpha_max}")
        if not 0 <= self.adaptation_rate < 1:
            raise ValueError(f"silhouette adaptation_rate: expected a number in [0, 1), got {self.adaptation_rate!r}")
        if self.open_radius < 0 or self.close_radius < 0 or self.min_component_area < 0:
            raise ValueError("silhouette: radii and min_component_area must be >= 0")


@dataclass
class BackgroundModel:
    """Per-pixel background statistics of one camera: ``mean`` and ``sigma`` (H, W, 3) float32,
    BGR grey levels. Learn it with :meth:`fit`; ``segment`` a frame into a silhouette."""

    mean: np.ndarray
    sigma: np.ndarray
    config: SilhouetteConfig = field(default_factory=SilhouetteConfig)

    @classmethod
    def fit(cls, frames, config: SilhouetteConfig | None = None, name: str = "background") -> "BackgroundModel":
        """Learn the model from frames of the empty scene, (N, H, W, 3) uint8 or a sequence of
        (H, W, 3) uint8 images (N >= 1; a handful to a few dozen is typical)."""
        config = config or SilhouetteConfig()
        stack = _stack(frames, name)
        data = stack.astype(np.float32)
        mean = data.mean(axis=0)
        sigma = data.std(axis=0) if len(data) > 1 else np.zeros_like(mean)
        sigma = np.maximum(sigma, np.float32(config.sigma_floor))
        return cls(np.ascontiguousarray(mean), np.ascontiguousarray(sigma), config)

    @property
    def shape(self) -> tuple[int, int]:
        return self.mean.shape[:2]

    def _check(self, frame, name: str) -> np.ndarray:
        img = np.asarray(frame)
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(f"{name}: expected an (H, W, 3) uint8 BGR image, got {img.dtype} {img.shape}")
        if img.shape[:2] != self.shape:
            raise ValueError(f"{name}: expected {self.shape[1]}x{self.shape[0]} pixels like the "
                             f"background, got {img.shape[1]}x{img.shape[0]}")
        return np.ascontiguousarray(img)

    def gain(self, frame) -> np.ndarray:
        """The frame's global colour gain against the background (3,) float32, BGR: per
        channel the median of frame / mean over every 4th pixel of every 4th row (the person
        and the shadows are a small share of them), 1 where ``gain_compensation`` is off."""
        if not self.config.gain_compensation:
            return np.ones(3, np.float32)
        out = np.ones(3, np.float32)
        _gain(np.asarray(frame), self.mean, np.float32(_GAIN_MIN_LEVEL), out)
        return out

    def classify(self, frame, name: str = "frame", gain: np.ndarray | None = None) -> np.ndarray:
        """Raw per-pixel classes (H, W) uint8: BACKGROUND, FOREGROUND, SHADOW, HIGHLIGHT;
        ``gain`` (3,) the frame's (:meth:`gain` when None)."""
        img = self._check(frame, name)
        c = self.config
        gain = self.gain(img) if gain is None else np.asarray(gain, np.float32)
        out = np.empty(self.shape, np.uint8)
        _classify(img, self.mean, self.sigma, gain, np.float32(c.background_d2), np.float32(c.shadow_cd ** 2),
                  np.float32(c.shadow_alpha_min), np.float32(c.highlight_alpha_max),
                  np.float32(c.shadow_sigma_max), out)
        return out

    def segment(self, frame, name: str = "frame") -> np.ndarray:
        """The silhouette (H, W) bool of ``frame`` (H, W, 3) uint8, cleaned up (module docstring).

        With ``adaptation_rate > 0`` the model then follows slow illumination changes: the
        mean of every background pixel moves toward the frame (divided by its gain) by that
        fraction.
        """
        img = self._check(frame, name)
        gain = self.gain(img)
        raw = self.classify(img, name, gain) == FOREGROUND
        mask = clean_mask(raw, self.config)
        if self.config.adaptation_rate > 0:
            _adapt(np.ascontiguousarray(img), mask, self.mean, gain, np.float32(self.config.adaptation_rate))
        return mask


def fit_rig(rig, backgrounds, config: SilhouetteConfig | None = None) -> list[BackgroundModel]:
    """One :class:`BackgroundModel` per camera of ``rig`` from ``backgrounds`` (one sequence of
    frames per camera, in rig order), checking count and image sizes against the calibration."""
    backgrounds = list(backgrounds)
    if len(backgrounds) != len(rig):
        raise ValueError(f"backgrounds: expected one sequence per camera ({len(rig)}: "
                         f"{', '.join(rig.names)}), got {len(backgrounds)}")
    models = []
    for cam, frames in zip(rig, backgrounds):
        model = BackgroundModel.fit(frames, config, name=f"background of {cam.name}")
        if model.shape != (cam.height, cam.width):
            raise ValueError(f"background of {cam.name}: frames are {model.shape[1]}x{model.shape[0]}, "
                             f"the calibration says {cam.width}x{cam.height}")
        models.append(model)
    return models


def segment_frame(models: list[BackgroundModel], images, frame: int | None = None) -> list[np.ndarray]:
    """Silhouettes (one (H, W) bool per camera) of one frame's ``images`` (one per model)."""
    images = list(images)
    if len(images) != len(models):
        raise ValueError(f"images: expected one per camera ({len(models)}), got {len(images)}")
    where = "" if frame is None else f" frame {frame}"
    return [m.segment(img, name=f"camera {i}{where}") for i, (m, img) in enumerate(zip(models, images))]


def clean_mask(raw: np.ndarray, config: SilhouetteConfig) -> np.ndarray:
    """Opening, closing, then the large connected components of a raw foreground mask.

    The components are found inside the bounding box of what the opening left (the person,
    once isolated noise is gone), which keeps this step cheap.
    """
    m = raw.view(np.uint8) if raw.dtype == bool else raw.astype(np.uint8)
    if config.open_radius:
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, _disk(config.open_radius))
    if config.close_radius:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, _disk(config.close_radius))
    x, y, w, h = cv2.boundingRect(m)
    out = np.zeros(raw.shape, bool)
    if w == 0:
        return out
    sub = m[y:y + h, x:x + w]
    n, labels, stats, _ = cv2.connectedComponentsWithStats(sub, connectivity=8)
    area = stats[1:, cv2.CC_STAT_AREA]
    keep_min = max(config.min_component_area, config.min_component_fraction * area.max())
    keep = np.zeros(n, bool)
    keep[1:] = area >= keep_min
    out[y:y + h, x:x + w] = labels == 1 + int(np.argmax(area)) if keep.sum() == 1 else keep[labels]
    return out


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def _stack(frames, name: str) -> np.ndarray:
    if isinstance(frames, np.ndarray) and frames.ndim == 4:
        stack = frames
    else:
        frames = list(frames)
        if not frames:
            raise ValueError(f"{name}: expected at least one background frame, got none")
        shapes = {np.asarray(f).shape for f in frames}
        if len(shapes) != 1:
            raise ValueError(f"{name}: background frames differ in size: {sorted(shapes)}")
        stack = np.stack([np.asarray(f) for f in frames])
    if stack.dtype != np.uint8 or stack.ndim != 4 or stack.shape[3] != 3 or len(stack) == 0:
        raise ValueError(f"{name}: expected (N, H, W, 3) uint8 BGR frames, got {stack.dtype} {stack.shape}")
    return stack


@njit(parallel=True, cache=True, fastmath=True)
def _classify(img, mean, sigma, gain, bg_d2, cd2_max, alpha_min, alpha_max, cd_sigma_max, out):
    h, w = out.shape
    for r in prange(h):
        for c in range(w):
            d2 = np.float32(0.0)
            num = np.float32(0.0)
            den = np.float32(0.0)
            for k in range(3):
                s = sigma[r, c, k]
                x = np.float32(img[r, c, k])
                m = min(mean[r, c, k] * gain[k], np.float32(255.0))       # the camera clips
                z = (x - m) / s
                d2 += z * z
                num += x * m / (s * s)
                den += m * m / (s * s)
            if d2 <= bg_d2:
                out[r, c] = 0
                continue
            alpha = num / den if den > 0 else np.float32(0.0)
            cd2 = np.float32(0.0)
            for k in range(3):
                m = min(mean[r, c, k] * gain[k], np.float32(255.0))
                z = (np.float32(img[r, c, k]) - alpha * m) / min(sigma[r, c, k], cd_sigma_max)
                cd2 += z * z
            if cd2 <= cd2_max and alpha_min <= alpha < 1.0:
                out[r, c] = 2
            elif cd2 <= cd2_max and 1.0 <= alpha <= alpha_max:
                out[r, c] = 3
            else:
                out[r, c] = 1


@njit(cache=True)
def _gain(img, mean, min_level, out):
    """Per channel, the median of img / mean over every 4th pixel of every 4th row where the
    mean is at least ``min_level``, by a histogram of the ratio (1/256 bins over [0, 4)); left
    at 1 where fewer than 16 pixels count. A compiled loop, in place of numpy's median over the
    sample (the times: docs/hull.md, "Why these settings")."""
    h, w = img.shape[0], img.shape[1]
    bins = 1024
    for k in range(3):
        hist = np.zeros(bins, np.int64)
        n = 0
        for r in range(0, h, 4):
            for c in range(0, w, 4):
                m = mean[r, c, k]
                if m >= min_level:
                    b = int(np.float32(img[r, c, k]) / m * 256.0)
                    hist[min(b, bins - 1)] += 1
                    n += 1
        if n < 16:
            continue
        half, acc = (n + 1) // 2, 0
        for b in range(bins):
            acc += hist[b]
            if acc >= half:
                out[k] = (b + 0.5) / 256.0
                break


@njit(parallel=True, cache=True)
def _adapt(img, mask, mean, gain, rate):
    h, w = mask.shape
    for r in prange(h):
        for c in range(w):
            if not mask[r, c]:
                for k in range(3):
                    mean[r, c, k] += rate * (np.float32(img[r, c, k]) / gain[k] - mean[r, c, k])
