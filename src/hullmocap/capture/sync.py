"""Temporal synchronization of unsynchronized cameras from their silhouettes (docs/sync.md).

Each camera's video is segmented into silhouettes (:mod:`hullmocap.silhouette.model`), then
offsets are estimated in two stages: (1) **motion energy**, no calibration needed: per camera
the share of the silhouette that changes over :attr:`SyncConfig.gap` frames, every pair of
cameras compared by normalized cross-correlation of its log at every lag within
+-``max_lag``; (2) **silhouette consistency**, with calibration.toml (the default): a
configuration of offsets is scored on frames of strong motion by how much of the silhouettes
the visual hull fails to explain (a bounded loss from ``error_floor`` to ``error_cap``, with a
small ``tail`` past it); cameras are placed jointly and one at a time, placed again, moved a
motion period in groups and polished by +-1 frame, the motion energies added with
``energy_weight``. Each camera's confidence in [0, 1] is a bootstrap over held-out frames,
capped for motions that repeat; below :data:`LOW_CONFIDENCE` an offset is unreliable.

Sign convention (capture.toml ``[sync] offsets``): capture frame ``k`` is video frame
``k + offset`` of each camera; the reference camera (the first in rig order) gets 0. Memory
stays flat: stage 1 reads each video once, frame by frame; stage 2 re-reads only the frames it
scores. The stages and the confidence in full: docs/sync.md, "How it works" and "Reading the
confidence"; why the settings: its "Why these settings".
"""

from __future__ import annotations

import itertools
import logging
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import cv2
import numpy as np

from hullmocap.camera.model import Rig
from hullmocap.fileio import read_toml, write_toml
from hullmocap.hull.grid import VoxelGrid
from hullmocap.silhouette.model import BackgroundModel, SilhouetteConfig

from .folder import Capture, CaptureConfig, raise_problems
from .sources import (
    IMAGE_EXTENSIONS,
    VIDEO_EXTENSIONS,
    FrameSource,
    VideoFileSource,
    is_integer,
    open_source,
)

log = logging.getLogger(__name__)

DEFAULT_MAX_LAG = 30       # frames searched either side of the reference
LOW_CONFIDENCE = 0.7       # below this an offset is reported as unreliable (docs/sync.md)


@dataclass(frozen=True)
class SyncConfig:
    """Settings of :func:`estimate_offsets` (docs/sync.md); every field has a default."""

    gap: int = 3                  # frames between the silhouettes compared for motion energy
    energy_floor: float = 0.01    # added to the motion energy before the log (stage 1)
    min_overlap: int = 30         # frames two cameras must share for a lag to count
    min_separation: int = 3       # frames from the offset found to a "different" alternative
    background_frames: int = 30   # empty-scene frames (evenly spread) for each background model
    refine: bool = True           # stage 2 (silhouette consistency); needs calibration.toml
    refine_frames: int = 16       # frames of strong motion scored (as many again held out)
    polish_frames: int = 48       # ... for the +-1 polish and the confidence
    refine_radius: int = 2        # R: fine search +-R around coarse candidates (grid step 2R+1)
    candidate_peaks: int = 3      # stage-1 peaks per camera among the coarse candidates
    energy_weight: float = 1.0    # stage 1's mean pair correlation, weighed into the polish
    error_floor: float = 0.0005   # unexplained share of a frame's silhouettes taken as noise
    error_cap: float = 0.002      # unexplained share of a frame's silhouettes that counts fully
    tail: float = 0.01            # ... beyond it the loss still grows, by up to this much at
    #                               tail_span x error_cap, so that frames that all exceed the cap
    tail_span: float = 50.0       # (thin limbs at low resolution) still rank the offsets
    voxels: int = 64              # stage-2 hull resolution, voxels along the longest side
    bootstrap: int = 200          # frame resamples for the confidence
    low_confidence: float = LOW_CONFIDENCE  # threshold below which an offset is unreliable
    periodic: float = 0.9         # self-correlation from which a motion counts as repeating
    min_motion: float = 0.03      # motion energy (95th percentile - median) below: "no motion"
    period_moves: float = 0.5     # self-correlation from which groups of cameras are also tried
    #                               a whole period (of any camera's motion) away, together

    def __post_init__(self):
        ints = {"gap": 1, "min_overlap": 5, "min_separation": 1, "background_frames": 1,
                "refine_frames": 2, "polish_frames": 2, "refine_radius": 0, "candidate_peaks": 1, "voxels": 8,
                "bootstrap": 10}
        for key, low in ints.items():
            v = getattr(self, key)
            if not is_integer(v) or v < low:
                raise ValueError(f"sync {key}: expected an integer >= {low}, got {v!r}")
        if not (isinstance(self.error_floor, (int, float)) and isinstance(
                self.error_cap, (int, float)) and 0 <= self.error_floor < self.error_cap < 1):
            raise ValueError(f"sync error_floor, error_cap: expected 0 <= error_floor < "
                             f"error_cap < 1, got {self.error_floor!r} and {self.error_cap!r}")
        if not (isinstance(self.energy_floor, (int, float)) and 0 < self.energy_floor < 1):
            raise ValueError(f"sync energy_floor: expected a number in (0, 1), got "
                             f"{self.energy_floor!r}")
        if not isinstance(self.refine, bool):
            raise ValueError(f"sync refine: expected true or false, got {self.refine!r}")
        if not (isinstance(self.tail_span, (int, float)) and not isinstance(self.tail_span, bool)
                and self.tail_span > 1):
            raise ValueError(f"sync tail_span: expected a number > 1, got {self.tail_span!r}")
        for key in ("low_confidence", "periodic", "min_motion", "energy_weight", "period_moves",
                    "tail"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v <= 1:
                raise ValueError(f"sync {key}: expected a number in [0, 1], got {v!r}")


@dataclass(frozen=True)
class SyncResult:
    """What :func:`estimate_offsets` found.

    Attributes
    ----------
    cameras : tuple of str
        Camera names, rig order; ``reference`` is the first.
    offsets : dict str -> int
        Capture frame k is video frame ``k + offsets[cam]``; the reference has 0.
    confidence : dict str -> float
        In [0, 1]; 1.0 for the reference. Below ``threshold``: unreliable. With stage 2 the
        bootstrap support of the offset (module docstring), else stage 1's
        ``energy_confidence``; capped at ``1 - periodicity`` for a repeating motion.
    threshold : float
        :attr:`SyncConfig.low_confidence`.
    refined : bool
        Whether stage 2 (silhouette consistency) decided the offsets; if not, ``offsets`` and
        ``confidence`` are stage 1's.
    frame_confidence, peak_confidence : dict str -> float
        Stage 2 (empty without it): the same bootstrap support among the +-1 frame
        configurations only (is it this frame?) and against the alternatives at least
        ``min_separation`` frames away only (is it this peak?).
    explained : float or None
        Stage 2: the share of the scored frames whose silhouettes the visual hull explains at
        the offsets found (None without stage 2).
    periodicity, period : dict str -> float, dict str -> int or None
        How nearly each camera's motion repeats: the highest self-correlation of its motion
        energy past the central lobe, and at which lag (frames; None if none). From
        ``SyncConfig.periodic`` on, a camera's confidence is capped at ``1 - p``, p the larger
        of its own and the reference camera's.
    energy_offsets, energy_confidence : dict
        Stage 1's offsets and confidence (peak minus the highest other peak of the combined
        correlation curve, in correlation units).
    pair_lags, pair_scores : dict (str, str) -> int / float
        For each pair ``(a, b)`` (a before b in rig order): the lag ``L = offset[b] - offset[a]``
        at which their motion energies correlate best on their own, and that correlation.
    signals : dict str -> (F_c,) float array
        Motion energy per video frame of each camera (NaN for the first ``gap`` frames).
    n_frames : dict str -> int
        Video frames used per camera.
    notes : tuple of str
        Why a confidence is low (no motion, no silhouette, ...), for people.
    """

    cameras: tuple[str, ...]
    offsets: dict[str, int]
    confidence: dict[str, float]
    threshold: float
    refined: bool
    frame_confidence: dict[str, float]
    peak_confidence: dict[str, float]
    explained: float | None
    periodicity: dict[str, float]
    period: dict[str, int | None]
    energy_offsets: dict[str, int]
    energy_confidence: dict[str, float]
    pair_lags: dict[tuple[str, str], int]
    pair_scores: dict[tuple[str, str], float]
    signals: dict[str, np.ndarray] = field(repr=False)
    n_frames: dict[str, int] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def reference(self) -> str:
        return self.cameras[0]

    @property
    def low_confidence(self) -> list[str]:
        """Cameras whose confidence is below ``threshold``, rig order."""
        return [c for c in self.cameras if self.confidence[c] < self.threshold]


# --------------------------------------------------------------------------------------------
# sources


class _Sources:
    """The frame sources of a capture folder opened for synchronization: unlike
    :meth:`Capture.open`, the videos may differ in length and calibration.toml is optional."""

    def __init__(self, path: Path, names: tuple[str, ...], rig: Rig | None,
                 config: CaptureConfig, videos: dict[str, FrameSource],
                 backgrounds: dict[str, FrameSource], owned: bool):
        self.path, self.names, self.rig, self.config = path, names, rig, config
        self.videos, self.backgrounds, self._owned = videos, backgrounds, owned

    def close(self) -> None:
        if self._owned:
            for src in (*self.videos.values(), *self.backgrounds.values()):
                src.close()


def open_for_sync(capture: str | os.PathLike | Capture) -> _Sources:
    """Open a capture folder's videos and backgrounds per camera, whatever their frame counts.

    Camera names and order come from calibration.toml, or without one from ``videos/`` (every
    video or image folder, sorted by name). Every camera needs a background. Raises
    FileNotFoundError / ValueError listing every problem (camera, file, expected, found)."""
    if isinstance(capture, Capture):
        names = capture.camera_names
        return _Sources(capture.path, names, capture.rig, capture.config,
                        {c: capture.video_source(c) for c in names},
                        {c: capture.background_source(c) for c in names}, owned=False)
    if not isinstance(capture, (str, os.PathLike)):
        raise ValueError(f"capture: expected a capture folder or a Capture, got {capture!r}")
    path = Path(capture)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such capture folder")
    rig = Rig.load(path / "calibration.toml") if (path / "calibration.toml").is_file() else None
    names = rig.names if rig is not None else _names_in(path / "videos")
    if not names:
        raise FileNotFoundError(f"{path}: no calibration.toml and no videos in {path / 'videos'}")
    config = CaptureConfig()
    if (path / "capture.toml").is_file():
        config = CaptureConfig.load(path / "capture.toml", camera_names=names)
    problems, missing = [], []
    opened: dict[str, dict[str, FrameSource]] = {"videos": {}, "background": {}}
    for folder, sources in opened.items():
        for i, cam in enumerate(names):
            try:
                src = sources[cam] = open_source(path / folder / cam)
            except FileNotFoundError as exc:
                missing.append(f"camera {cam}: {exc}")
                continue
            except ValueError as exc:
                problems.append(f"camera {cam}: {exc}")
                continue
            want = tuple(int(s) for s in rig[i].size) if rig is not None else \
                opened["videos"][cam].size if folder == "background" and cam in opened["videos"] \
                else None
            if want is not None and tuple(src.size) != want:
                problems.append(f"camera {cam}: {src.path}: frame size {src.size[0]}x"
                                f"{src.size[1]}, expected {want[0]}x{want[1]}"
                                + (" as in calibration.toml" if rig is not None else
                                   " as the camera's video"))
    if problems or missing:
        raise_problems(path, problems, missing, opened)
    return _Sources(path, tuple(names), rig, config, opened["videos"], opened["background"],
                    owned=True)


def _names_in(folder: Path) -> tuple[str, ...]:
    if not folder.is_dir():
        return ()
    exts = VIDEO_EXTENSIONS + IMAGE_EXTENSIONS
    names = {p.stem if p.is_file() else p.name for p in folder.iterdir()
             if not p.name.startswith(".") and (p.is_dir() or p.suffix.lower() in exts)}
    return tuple(sorted(names))


def _frame_range(frames, n: int, cam: str) -> tuple[int, int]:
    """Video frames [start, stop) of a camera with ``n`` frames for the ``frames`` argument."""
    if frames is None:
        return 0, n
    if is_integer(frames):
        if frames < 1:
            raise ValueError(f"frames: expected a positive number of frames, got {frames!r}")
        return 0, min(int(frames), n)
    if (isinstance(frames, Sequence) and not isinstance(frames, str) and len(frames) == 2
            and all(is_integer(v) for v in frames) and 0 <= frames[0] < frames[1]):
        if frames[0] >= n:
            raise ValueError(f"frames: start {frames[0]} is past the end of camera {cam}'s "
                             f"video ({n} frames)")
        return int(frames[0]), min(int(frames[1]), n)
    raise ValueError(f"frames: expected None, a number of frames or (start, stop) video "
                     f"frames with 0 <= start < stop, got {frames!r}")


def _spread(src: FrameSource, n: int) -> list[np.ndarray]:
    """Up to ``n`` frames of ``src`` evenly spread, first and last included."""
    keep = set(np.round(np.linspace(0, src.n_frames - 1, min(n, src.n_frames))).astype(int))
    return [img for i, img in enumerate(src.iter_frames(0, max(keep) + 1)) if i in keep]


# --------------------------------------------------------------------------------------------
# stage 1: motion energy


def motion_energy(masks, gap: int = 3) -> tuple[np.ndarray, float]:
    """Motion energy of a sequence of silhouettes (an iterable of (H, W) bool, read lazily).

    Returns ``(e, area)``: ``e`` (F,) float, ``e[j] = |S[j] xor S[j - gap]| / area`` (NaN for
    ``j < gap``), and ``area`` the median silhouette area in pixels over the frames that have a
    silhouette (0.0 if none has: then ``e`` is all NaN)."""
    if not is_integer(gap) or gap < 1:
        raise ValueError(f"gap: expected an integer >= 1, got {gap!r}")
    history: list[np.ndarray] = []
    changed, areas = [], []
    for m in masks:
        m = np.asarray(m, bool)
        areas.append(int(np.count_nonzero(m)))
        changed.append(np.count_nonzero(m ^ history[0]) if len(history) == gap else np.nan)
        history = (history + [m])[-gap:]
    areas_a = np.array(areas, float)
    present = areas_a[areas_a > 0]
    area = float(np.median(present)) if len(present) else 0.0
    e = np.array(changed, float) / area if area > 0 else np.full(len(changed), np.nan)
    return e, area


def _transform(e: np.ndarray, floor: float) -> np.ndarray:
    return np.log(e + floor)


def ncc_curve(a: np.ndarray, b: np.ndarray, lags: np.ndarray, min_overlap: int) -> np.ndarray:
    """Pearson correlation of ``a[k]`` and ``b[k + L]`` over the k both have (finite), for each
    lag L of ``lags``; NaN where fewer than ``min_overlap`` frames overlap or one is constant.
    A peak at L means ``offset_b - offset_a = L``."""
    out = np.full(len(lags), np.nan)
    for i, L in enumerate(np.asarray(lags, int)):
        k0, k1 = max(0, -L), min(len(a), len(b) - L)
        if k1 - k0 < min_overlap:
            continue
        x, y = a[k0:k1], b[k0 + L:k1 + L]
        ok = np.isfinite(x) & np.isfinite(y)
        if np.count_nonzero(ok) < min_overlap:
            continue
        x, y = x[ok] - x[ok].mean(), y[ok] - y[ok].mean()
        d = math.sqrt(float(x @ x) * float(y @ y))
        if d > 1e-12 * len(x):
            out[i] = float(x @ y) / d
    return out


def peak_margin(curve: np.ndarray) -> tuple[int, float, float]:
    """``(index, peak, margin)`` of a correlation curve: its highest value and how far it stands
    above the highest value outside the peak's own lobe (the run of values falling away from it
    on both sides). A curve with one lobe has margin peak - max(its two ends' lobe minima)."""
    c = np.where(np.isfinite(curve), curve, -np.inf)
    if not np.isfinite(c).any():
        return 0, float("nan"), 0.0
    i = int(np.argmax(c))
    lo = i
    while lo > 0 and c[lo - 1] <= c[lo]:
        lo -= 1
    hi = i
    while hi < len(c) - 1 and c[hi + 1] <= c[hi]:
        hi += 1
    rest = np.concatenate([c[:lo], c[hi + 1:]])
    rest = rest[np.isfinite(rest)]
    second = rest.max() if len(rest) else max(c[lo], c[hi])
    return i, float(c[i]), float(c[i] - second) if np.isfinite(second) else float(c[i] + 1)


def _local_maxima(curve: np.ndarray, k: int) -> list[int]:
    c = np.where(np.isfinite(curve), curve, -np.inf)
    idx = [i for i in range(len(c)) if np.isfinite(c[i])
           and (i == 0 or c[i] >= c[i - 1]) and (i == len(c) - 1 or c[i] >= c[i + 1])]
    return sorted(idx, key=lambda i: -c[i])[:k]


class _PairCurves:
    """Stage-1 correlation curves of every ordered camera pair over lags [-2M, 2M]."""

    def __init__(self, names, series: Mapping[str, np.ndarray], max_lag: int, min_overlap: int):
        self.names, self.M = list(names), max_lag
        self.lags = np.arange(-2 * max_lag, 2 * max_lag + 1)
        self.curves: dict[tuple[str, str], np.ndarray] = {}
        for i, a in enumerate(self.names):
            for b in self.names[i + 1:]:
                r = ncc_curve(series[a], series[b], self.lags, min_overlap)
                self.curves[a, b], self.curves[b, a] = r, r[::-1]

    def joint(self, cam: str, offsets: Mapping[str, int], others: Sequence[str]) -> np.ndarray:
        """Mean over ``others`` j of r(j, cam, o - offsets[j]) for o in [-M, M] (NaN: none)."""
        o = np.arange(-self.M, self.M + 1)
        rows = [self.curves[j, cam][o - offsets[j] + 2 * self.M] for j in others if j != cam]
        if not rows:
            return np.full(len(o), np.nan)
        stack = np.array(rows)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # all-NaN columns stay NaN
            return np.nanmean(stack, axis=0)


def _stage1(curves: _PairCurves, names: Sequence[str]) -> tuple[dict[str, int], dict[str, float]]:
    """Offsets maximizing the summed pair correlations (coordinate ascent from the reference's
    own pairs), and each camera's margin on its combined curve."""
    ref, M = names[0], curves.M
    offsets = {c: 0 for c in names}
    for c in names[1:]:
        i, _, _ = peak_margin(curves.joint(c, offsets, [ref]))
        offsets[c] = i - M
    for _ in range(10):
        changed = False
        for c in names[1:]:
            i, _, _ = peak_margin(curves.joint(c, offsets, names))
            changed |= offsets[c] != i - M
            offsets[c] = i - M
        if not changed:
            break
    margins = {ref: 1.0}
    for c in names[1:]:
        _, peak, margin = peak_margin(curves.joint(c, offsets, names))
        margins[c] = float(margin) if np.isfinite(peak) else 0.0
    return offsets, margins


# --------------------------------------------------------------------------------------------
# stage 2: silhouette consistency


class _Consistency:
    """Silhouette consistency of a calibrated rig on a voxel grid of the capture volume.

    Works at a reduced resolution (images at most ``max_width`` pixels wide, masks reduced by
    area) on voxels seen by every camera; each voxel's centre is tested, as
    :class:`~hullmocap.hull.carve.HullCarver` with footprint 2, against the 2x2 pixels around it. A
    camera's *cone* is the set of voxels whose pixels meet its silhouette; the hull of a set of
    cameras is the intersection of their cones; a silhouette pixel is *explained* when an
    occupied voxel's pixels include it."""

    def __init__(self, rig: Rig, volume_min, volume_max, voxels: int, max_width: int = 320):
        self.names = rig.names
        self.axes = [cam.R_cam_world[2] for cam in rig]   # optical axes in the world
        self.scale = [max(1, math.ceil(cam.size[0] / max_width)) for cam in rig]
        self.shapes = [(math.ceil(cam.size[1] / s), math.ceil(cam.size[0] / s))
                       for cam, s in zip(rig, self.scale)]
        grid = VoxelGrid.from_bounds(volume_min, volume_max, voxels)
        centres = grid.centres()
        rows, cols, seen = [], [], np.ones(len(centres), bool)
        for cam, s, (h, w) in zip(rig, self.scale, self.shapes):
            uv = (cam.project(centres) + 0.5) / s - 0.5       # pixels of the reduced image
            with np.errstate(invalid="ignore"):
                top_left = np.floor(uv)
                seen &= np.isfinite(uv).all(axis=1) & (uv[:, 0] >= -0.5) & \
                    (uv[:, 0] < w - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] < h - 0.5)
            cols.append(top_left[:, 0])
            rows.append(top_left[:, 1])
        # flat indices into masks padded by one pixel on each side (a top-left may be -1)
        self.flat = []
        for r, c, (h, w) in zip(rows, cols, self.shapes):
            self.flat.append(((r[seen] + 1) * (w + 2) + c[seen] + 1).astype(np.int64))
        self.n_voxels = int(np.count_nonzero(seen))
        if self.n_voxels == 0:
            raise ValueError("sync: no voxel of the capture volume is seen by every camera "
                             "(check [volume] in capture.toml and the calibration)")

    def reduce(self, i: int, mask: np.ndarray) -> np.ndarray:
        """Camera ``i``'s (H, W) bool silhouette at the working resolution."""
        if self.scale[i] == 1:
            return mask
        h, w = self.shapes[i]
        return cv2.resize(mask.view(np.uint8) * np.uint8(255), (w, h),
                          interpolation=cv2.INTER_AREA) >= 128

    def cone(self, i: int, mask: np.ndarray) -> np.ndarray:
        """(V,) bool: voxels whose 2x2 pixels meet the reduced silhouette ``mask`` of camera i."""
        h, w = mask.shape
        pad = np.zeros((h + 3, w + 3), bool)        # one pixel before, two after
        pad[1:h + 1, 1:w + 1] = mask
        any4 = pad[:-1, :-1] | pad[1:, :-1] | pad[:-1, 1:] | pad[1:, 1:]   # the 2x2 from (r, c)
        return any4.ravel()[self.flat[i]]

    def unexplained(self, cams: Sequence[int], masks: Sequence[np.ndarray],
                    cones: Sequence[np.ndarray]) -> tuple[int, int]:
        """(silhouette pixels no hull voxel explains, silhouette pixels), summed over cameras
        ``cams`` (indices) given their reduced ``masks`` and ``cones``."""
        hull = cones[0].copy()
        for cone in cones[1:]:
            hull &= cone
        occupied = np.flatnonzero(hull)
        missed = total = 0
        for i, m in zip(cams, masks):
            h, w = m.shape
            corner = np.zeros((h + 2) * (w + 2), bool)
            corner[self.flat[i][occupied]] = True      # top-left pixels of occupied voxels
            corner = corner.reshape(h + 2, w + 2)
            cover = corner[1:-1, 1:-1] | corner[:-2, 1:-1] | corner[1:-1, :-2] | corner[:-2, :-2]
            missed += int(np.count_nonzero(m & ~cover))
            total += int(np.count_nonzero(m))
        return missed, total


class _Masks:
    """Reduced silhouettes and cones of chosen video frames of one camera, segmented on demand
    and kept packed (bounded by the frames stage 2 scores, not by the video's length)."""

    def __init__(self, src: FrameSource, model: BackgroundModel, start: int, n: int,
                 consistency: _Consistency, index: int):
        self.src, self.model, self.start, self.n = src, model, start, n   # frames [start, start+n)
        self.consistency, self.index = consistency, index
        self.cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _store(self, j: int, img: np.ndarray) -> None:
        c, i = self.consistency, self.index
        mask = c.reduce(i, self.model.segment(img, name=f"{self.src.path} frame {self.start + j}"))
        self.cache[j] = (np.packbits(mask), np.packbits(c.cone(i, mask)))

    def load(self, frames) -> None:
        want = sorted({int(j) for j in frames if 0 <= j < self.n and j not in self.cache})
        if not isinstance(self.src, VideoFileSource):
            for j in want:
                self._store(j, self.src.read(self.start + j))
            return
        runs: list[list[int]] = []                 # videos: one seek per run of close frames
        for j in want:
            if runs and j - runs[-1][-1] <= 8:
                runs[-1].append(j)
            else:
                runs.append([j])
        for run in runs:
            needed = set(run)
            a, b = run[0], run[-1] + 1
            for j, img in zip(range(a, b), self.src.iter_frames(self.start + a, self.start + b)):
                if j in needed:
                    self._store(j, img)

    def get(self, j: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(reduced mask, cone) of video frame ``j``; None outside the video."""
        if not 0 <= j < self.n:
            return None
        if j not in self.cache:
            self.load([j])
        packed_mask, packed_cone = self.cache[j]
        h, w = self.consistency.shapes[self.index]
        mask = np.unpackbits(packed_mask, count=h * w).reshape(h, w).view(bool)
        return mask, np.unpackbits(packed_cone, count=self.consistency.n_voxels).view(bool)

    def keep(self, frames) -> None:
        keep = set(int(j) for j in frames)
        self.cache = {j: v for j, v in self.cache.items() if j in keep}


def _select_frames(e_ref: np.ndarray, offsets: Mapping[str, int], n_frames: Mapping[str, int],
                   count: int, spacing: int = 2) -> list[int]:
    """Up to ``count`` reference frames of strongest motion, at least ``spacing`` apart, that
    every camera has at ``offsets``."""
    order = np.argsort(-np.nan_to_num(e_ref, nan=-1.0), kind="stable")
    chosen: list[int] = []
    for k in order:
        if not np.isfinite(e_ref[k]) or len(chosen) >= count:
            break
        if all(0 <= k + offsets[c] < n_frames[c] for c in offsets) and \
                all(abs(int(k) - j) >= spacing for j in chosen):
            chosen.append(int(k))
    return sorted(chosen)


def _stage2(names, consistency: _Consistency, masks: dict[str, _Masks], curves: _PairCurves,
            e_ref: np.ndarray, offsets1: dict[str, int], conf1: dict[str, float],
            n_frames: dict[str, int], max_lag: int, cfg: SyncConfig,
            periods: Mapping[str, tuple[float, int | None]] | None = None):
    """Offsets and confidences by silhouette consistency (module docstring and docs/sync.md).
    ``periods``: each camera's (periodicity, period) for the period moves.

    Returns (offsets, confidence, frame_conf, peak_conf, explained)."""
    ref, M, R, sep = names[0], max_lag, cfg.refine_radius, cfg.min_separation
    index = {c: i for i, c in enumerate(names)}
    inside = lambda o: -M <= o <= M  # noqa: E731
    step = 2 * R + 1
    grid = sorted(set(range(0, M + 1, step)) | {-o for o in range(0, M + 1, step)})
    state: dict[str, Any] = {}

    def prior(configs: Sequence[Mapping[str, int]]) -> np.ndarray:
        """Stage 1's say on each configuration: ``-energy_weight`` times the mean pair
        correlation of the motion energies at its offsets (added to the scores, so that where
        the silhouettes cannot tell offsets apart, the motion energies decide)."""
        pairs = list(itertools.combinations(names, 2))
        out = np.zeros(len(configs))
        for i, offs in enumerate(configs):
            r = [curves.curves[a, b][offs[b] - offs[a] + 2 * M] for a, b in pairs]
            r = [v for v in r if np.isfinite(v)]
            out[i] = -cfg.energy_weight * (float(np.mean(r)) if r else 0.0)
        return out

    def use_frames(offs: Mapping[str, int], count: int, spacing: int = 2) -> bool:
        """Score the frames of strongest motion that every camera has at ``offs``: twice
        ``count`` of them, alternately for choosing the offsets and, held out, for the
        confidence. Returns whether they changed."""
        both = _select_frames(e_ref, offs, n_frames, 2 * count, spacing)
        frames, held = both[::2], both[1::2]
        changed = frames != state.get("frames")
        state.update(frames=frames, held=held, need=max(2, len(frames) // 2))
        masks[ref].load(both)
        return changed

    def losses(cams: Sequence[str], configs: Sequence[Mapping[str, int]],
               held: bool = False) -> np.ndarray:
        """(frames, configs): each frame's loss (see _scores) for configurations of offsets of
        ``cams``; NaN where a camera lacks the frame. ``held``: on the held-out frames."""
        frames = state["held" if held else "frames"]
        L = np.full((len(frames), len(configs)), np.nan)
        for c in cams:
            masks[c].load({k + offs[c] for k in frames for offs in configs})
        ids = [index[c] for c in cams]
        for col, offs in enumerate(configs):
            for r, k in enumerate(frames):
                got = [masks[c].get(k + offs[c]) for c in cams]
                if all(g is not None for g in got):
                    u, t = consistency.unexplained(ids, [g[0] for g in got], [g[1] for g in got])
                    L[r, col] = _frame_loss(u / t, cfg) if t > 0 else np.nan
        return L

    def evaluate(cams: Sequence[str], configs: Sequence[Mapping[str, int]]) -> list[float]:
        return _scores(losses(cams, configs), state["need"])

    def keep_near(offs: Mapping[str, int]) -> None:
        for c, o in offs.items():
            masks[c].keep(k + o + d for k in state["frames"] + state["held"]
                          for d in (-1, 0, 1))

    def candidates(cam: str, fixed: Mapping[str, int], against: Sequence[str]) -> list[int]:
        """Coarse candidates of ``cam``: the stage-1 peaks of its correlation with the cameras
        ``against``, its stage-1 offset and every 2R+1 frames of the range, so that every
        offset is within R of one."""
        curve = curves.joint(cam, fixed, against)
        peaks = {i - M for i in _local_maxima(curve, cfg.candidate_peaks)} | {offsets1[cam]}
        return sorted(peaks | set(grid))

    def place(cams: Sequence[str], fixed: Mapping[str, int], coarse: Mapping[str, list[int]],
              starts: int = 1) -> tuple[dict[str, int], float]:
        """Best offsets of ``cams`` (jointly) against the cameras in ``fixed``: every
        combination of their coarse candidates, then every combination within +-R of the best
        ``starts`` of them. Returns (offsets, contrast: 1 - best / next best score)."""
        combos = [dict(zip(cams, c)) for c in itertools.product(*(coarse[c] for c in cams))]
        group = list(fixed) + list(cams)
        found = evaluate(group, [{**fixed, **c} for c in combos])
        fine: list[dict[str, int]] = []
        for i in sorted(range(len(combos)), key=lambda i: found[i])[:starts]:
            for c in itertools.product(*(range(combos[i][x] - R, combos[i][x] + R + 1)
                                         for x in cams)):
                if all(inside(o) for o in c) and dict(zip(cams, c)) not in fine:
                    fine.append(dict(zip(cams, c)))
        found = evaluate(group, [{**fixed, **c} for c in fine])
        best = min(range(len(fine)), key=lambda i: (found[i], sum(
            abs(fine[i][c] - offsets1[c]) for c in cams)))
        near = min((v for i, v in enumerate(found) if i != best), default=math.inf)
        log.debug("sync stage 2: %s against %s: %s (score %.4f, next %.4f)", list(cams),
                  list(fixed), fine[best], found[best], near)
        return fine[best], _gain(found[best], near)

    def replace_each(offsets: dict[str, int]) -> dict[str, int]:
        """Each camera placed again against all the others, until none moves."""
        for _ in range(2 if len(names) > 2 else 0):
            moved = False
            for cam in names[1:]:
                others = {c: o for c, o in offsets.items() if c != cam}
                found, _ = place((cam,), others, {cam: candidates(cam, others, list(others))},
                                 starts=2)
                if found[cam] != offsets[cam]:
                    log.info("sync: %s re-placed from %+d to %+d", cam, offsets[cam], found[cam])
                    offsets[cam], moved = found[cam], True
                keep_near(offsets)
            if not moved:
                break
        return offsets

    # 1. placement: first the two cameras that, with the reference, see the scene from the
    #    most different directions (two views alone cannot see motion along their epipolar
    #    lines, and a camera facing another sees a mirror image), jointly; then one by one the
    #    camera whose best offset stands out most; then each again against all others. The
    #    scored frames are chosen for the stage-1 offsets and chosen again (then the cameras
    #    placed again) for the offsets found.
    use_frames(offsets1, cfg.refine_frames)
    offsets, left = {ref: 0}, list(names[1:])
    if len(left) >= 2:
        axes = {c: consistency.axes[index[c]] for c in names}
        spread = lambda a, b: min(  # noqa: E731
            np.linalg.norm(np.cross(axes[x], axes[y])) for x, y in ((ref, a), (ref, b), (a, b)))
        first = max(itertools.combinations(left, 2), key=lambda ab: spread(*ab))
    else:
        first = (left[0],)
    if len(first) == 2:   # the first camera's few best offsets against the reference alone
        a, b = first          # (two views: weak), then both together over the whole range
        coarse = candidates(a, offsets, [ref])
        pair = evaluate([ref, a], [{ref: 0, a: o} for o in coarse])
        coarse_a = [coarse[i] for i in sorted(range(len(coarse)), key=lambda i: pair[i])[:3]]
        found, _ = place(first, offsets, {a: coarse_a, b: candidates(b, offsets, [ref])})
    else:
        found, _ = place(first, offsets, {first[0]: candidates(first[0], offsets, [ref])})
    offsets.update(found)
    left = [c for c in left if c not in first]
    keep_near(offsets)
    while left:
        rounds = {c: place((c,), offsets, {c: candidates(c, offsets, list(offsets))}, starts=2)
                  for c in left}
        cam = max(left, key=lambda c: (rounds[c][1], conf1[c]))
        offsets.update(rounds[cam][0])
        left.remove(cam)
        keep_near(offsets)          # the others' candidates stay cached for the next round
    offsets = replace_each(offsets)
    if use_frames(offsets, cfg.refine_frames):
        offsets = replace_each(offsets)
        keep_near(offsets)
    # 1b. period moves: in a motion that nearly repeats (a walk), several cameras can end up a
    #     whole cycle off together, where none can move back alone (the others hold it); every
    #     group of cameras is tried a period (any camera's) earlier and later, together
    shifts = sorted({s * p for c, (r, p) in (periods or {}).items()
                     if p is not None and r >= cfg.period_moves and p >= 2 * sep for s in (-1, 1)})

    def period_configs(offs: Mapping[str, int]) -> list[dict[str, int]]:
        others = names[1:]
        groups = [g for k in range(1, len(others) + 1) for g in itertools.combinations(others, k)] \
            if len(others) <= 4 else [(c,) for c in others] + [tuple(others)]
        out = []
        for d in shifts:
            for g in groups:
                cfg_ = {**offs, **{c: offs[c] + d for c in g}}
                if all(inside(o) for o in cfg_.values()) and cfg_ not in out:
                    out.append(cfg_)
        return out

    def versus(a: Mapping[str, int], b: Mapping[str, int]) -> tuple[float, float]:
        """Scores (with the prior) of configurations a and b on frames both have (the frames
        chosen for a alone may be missing from b's videos)."""
        both_n = {(c, i): n_frames[c] for c in names for i in (0, 1)}
        both_o = {**{(c, 0): a[c] for c in names}, **{(c, 1): b[c] for c in names}}
        frames = _select_frames(e_ref, both_o, both_n, cfg.refine_frames)
        if len(frames) < max(4, cfg.refine_frames // 2):
            return 0.0, math.inf
        saved = state["frames"]
        state["frames"] = frames
        try:
            sa, sb = _scores(losses(names, [a, b]), max(2, len(frames) // 2))
        finally:
            state["frames"] = saved
        pa, pb = prior([a, b])
        return sa + pa, sb + pb

    for _ in range(2):
        scored = [(versus(offsets, m), m) for m in period_configs(offsets)]
        scored = [(sb - sa, m) for (sa, sb), m in scored if sb < sa - 1e-9]
        if not scored:
            break
        move = min(scored, key=lambda x: x[0])[1]
        log.info("sync: period move %s", {c: move[c] - offsets[c] for c in names
                                          if move[c] != offsets[c]})
        offsets = replace_each(dict(move))
        use_frames(offsets, cfg.refine_frames)
        keep_near(offsets)
    # 2. polish: every camera (the reference too, by moving all others) by +-1 frame; jointly
    #    (all 3^(C-1) combinations) up to 5 cameras, else one camera at a time; on more
    #    frames (`polish_frames`), since +-1 frame is a small difference among segmentation
    #    errors (a limb missing in one camera for a few frames)
    use_frames(offsets, cfg.polish_frames, spacing=1)
    for _ in range(4):
        if len(names) <= 5:
            configs = [{ref: 0, **{c: offsets[c] + d for c, d in zip(names[1:], move)}}
                       for move in itertools.product((-1, 0, 1), repeat=len(names) - 1)]
        else:
            configs = [dict(offsets)] + [{**offsets, c: offsets[c] + d} for c in names[1:]
                                         for d in (-1, 1)] + \
                [{ref: 0, **{c: offsets[c] + d for c in names[1:]}} for d in (-1, 1)]
        configs = [c for c in configs if all(inside(o) for o in c.values())]
        L = losses(names, configs)
        found = list(np.array(_scores(L, state["need"])) + prior(configs))
        best = min(range(len(configs)), key=lambda i: (found[i], configs[i] != offsets))
        if configs[best] == offsets:
            break
        log.info("sync: final pass moved %s", {c: configs[best][c] - offsets[c] for c in names
                                               if configs[best][c] != offsets[c]})
        offsets = dict(configs[best])
        keep_near(offsets)
    final = configs.index(offsets)
    score = _scores(L[:, [final]], state["need"])[0]
    explained = max(0.0, 1.0 - score) if math.isfinite(score) else 0.0
    # 3. confidence: bootstrap support on the held-out frames, silhouettes only (no prior).
    #    The frames are resampled; each time, the configuration that explains the silhouettes
    #    best is found among the polish's (+-1 frame) and, per camera, its alternatives at
    #    least `sep` frames away. A camera's confidence is the share of resamples whose winner,
    #    alone, gives it the offset found (relative to the reference); frame_conf and peak_conf
    #    are the same among the +-1 configurations only and against the alternatives only.
    rng = np.random.default_rng(0)
    held = state["held"]
    need = max(2, len(held) // 2)
    resamples = rng.integers(0, len(held), size=(cfg.bootstrap, len(held)))
    L = losses(names, configs, held=True)
    frame_conf, peak_conf, confidence = {ref: 1.0}, {ref: 1.0}, {ref: 1.0}
    for cam in names[1:]:
        now = offsets[cam]
        curve = curves.joint(cam, offsets, names)
        alts = {i - M for i in _local_maxima(curve, cfg.candidate_peaks + 1)} | set(grid) | \
            set(range(now - sep - 2 * R, now + sep + 2 * R + 1))
        alts = sorted(o for o in alts if inside(o) and abs(o - now) >= sep)
        alt_configs = [{**offsets, cam: o} for o in alts] + [
            c for c in period_configs(offsets) if abs(c[cam] - now) >= sep]
        L_alt = losses(names, alt_configs, held=True)
        mine = [c[cam] == now for c in configs]
        frame_conf[cam] = _support(L, mine, resamples, need)
        peak_conf[cam] = _support(np.column_stack([L[:, final], L_alt]),
                                  [True] + [False] * len(alt_configs), resamples, need)
        confidence[cam] = _support(np.column_stack([L, L_alt]), mine + [False] * len(alt_configs),
                                   resamples, need)
        # both doubts must be settled: with other cameras moved by a frame, the camera's
        # offset can beat its alternatives more often than at the offsets found (a walk: the
        # others a frame off), so the combined support must not exceed either part
        confidence[cam] = min(confidence[cam], frame_conf[cam], peak_conf[cam])
        keep_near(offsets)
    return offsets, confidence, frame_conf, peak_conf, explained


def _frame_loss(f: float, cfg: SyncConfig) -> float:
    """A frame's loss from ``f``, the share of its silhouette pixels that the hull leaves
    unexplained: 0 up to ``error_floor``, 1 at ``error_cap``, then up to ``1 + tail`` at
    ``tail_span * error_cap`` (see _scores)."""
    core = min(1.0, max(0.0, f - cfg.error_floor) / (cfg.error_cap - cfg.error_floor))
    over = min(1.0, max(0.0, f - cfg.error_cap) / ((cfg.tail_span - 1) * cfg.error_cap))
    return core + cfg.tail * over


def _support(L: np.ndarray, mine: Sequence[bool], resamples: np.ndarray, need: int) -> float:
    """Share of the frame resamples (rows of ``resamples``) whose best configuration (lowest
    mean loss, columns of ``L``) is one of ``mine``; a tie with any other is no vote."""
    mine_a = np.asarray(mine, bool)
    votes = 0
    for rows in resamples:
        s = np.array(_scores(L[rows], need))
        if np.isfinite(s).any():
            winners = s <= s.min() + 1e-12
            votes += bool((winners <= mine_a).all())
    return float(votes / len(resamples))


def _gain(best: float, other: float) -> float:
    """1 - best / other in [0, 1]: how much better ``best`` explains the silhouettes."""
    if not (math.isfinite(best) and math.isfinite(other)) or other <= 0:
        return 0.0 if not math.isfinite(best) or math.isfinite(other) else 1.0
    return float(max(0.0, 1.0 - best / other))


def _scores(L: np.ndarray, need: int) -> list[float]:
    """Mean loss per configuration (column) over the frames (rows) it has; ``inf`` with fewer
    than ``need`` frames. A frame's loss is ``(f - error_floor) / (error_cap - error_floor)``
    clipped to [0, 1], ``f`` the share of the silhouette pixels (all cameras) that the hull
    leaves unexplained: pixel noise costs nothing, and a frame counts fully once ``error_cap``
    is reached, so that a few frames with large errors whatever the offset (segmentation
    errors, thin limbs between voxel centres) cannot outvote the many that agree. Beyond the
    cap a small tail (``tail``, reached at ``tail_span * error_cap``) keeps ranking the offsets
    where every frame exceeds the cap (thin arms at 160x120: otherwise all offsets tie at 1)."""
    ok = np.isfinite(L)
    n = ok.sum(axis=0)
    total = np.where(ok, L, 0.0).sum(axis=0)
    return [float(t / k) if k >= need else math.inf for t, k in zip(total, n)]


# --------------------------------------------------------------------------------------------


def estimate_offsets(capture: str | os.PathLike | Capture, max_lag: int = DEFAULT_MAX_LAG,
                     frames: int | tuple[int, int] | None = None,
                     config: SyncConfig | None = None,
                     silhouette: SilhouetteConfig | None = None,
                     progress: Callable[[int, int], None] | None = None) -> SyncResult:
    """Estimate each camera's frame offset from the silhouettes (module docstring).

    Parameters
    ----------
    capture : path or Capture
        A capture folder (opened with :func:`open_for_sync`: the videos may differ in length;
        existing ``[sync] offsets`` are ignored) or an opened :class:`Capture` (its raw video
        frames are used, not its offsets).
    max_lag : int
        Offsets searched: [-max_lag, max_lag] frames from the reference camera.
    frames : int or (start, stop), optional
        Video frames of each camera to use: the first ``frames``, or ``[start, stop)``
        (clipped to each video); default all.
    config : SyncConfig, optional
    silhouette : SilhouetteConfig, optional
        Background-model settings (default :class:`SilhouetteConfig`).
    progress : callable(done, total), optional
        Called after each stage-1 frame (all cameras counted together).

    Returns
    -------
    SyncResult

    Raises ValueError when ``max_lag`` leaves fewer than ``config.min_overlap`` shared frames
    (videos too short for it), naming the cameras and their frame counts."""
    cfg = config or SyncConfig()
    if not is_integer(max_lag) or max_lag < 0:
        raise ValueError(f"max_lag: expected an integer >= 0 (frames), got {max_lag!r}")
    max_lag = int(max_lag)
    src = open_for_sync(capture)
    try:
        return _estimate(src, max_lag, frames, cfg, silhouette, progress)
    finally:
        src.close()


def _estimate(src: _Sources, max_lag, frames, cfg: SyncConfig, silhouette, progress):
    names = list(src.names)
    if len(names) < 2:
        raise ValueError(f"{src.path}: synchronization needs at least 2 cameras, got {names}")
    ranges = {c: _frame_range(frames, src.videos[c].n_frames, c) for c in names}
    n_frames = {c: b - a for c, (a, b) in ranges.items()}
    shortest = min(n_frames, key=n_frames.get)
    if n_frames[shortest] < max_lag + cfg.min_overlap:
        counts = ", ".join(f"{c}: {n}" for c, n in n_frames.items())
        raise ValueError(
            f"{src.path}: max_lag {max_lag} is too large for the videos ({counts} frames): "
            f"camera {shortest} would share fewer than {cfg.min_overlap} frames with the "
            f"others; use max_lag <= {max(0, n_frames[shortest] - cfg.min_overlap)} or longer "
            f"videos")
    total, done = sum(n_frames.values()), 0
    models, signals, notes = {}, {}, []
    for c in names:
        models[c] = BackgroundModel.fit(_spread(src.backgrounds[c], cfg.background_frames),
                                        silhouette, name=f"background of {c}")

        def masks(c=c):
            nonlocal done
            a, b = ranges[c]
            for j, img in enumerate(src.videos[c].iter_frames(a, b)):
                yield models[c].segment(img, name=f"camera {c} frame {a + j}")
                done += 1
                if progress is not None:
                    progress(done, total)
        signals[c], area = motion_energy(masks(), cfg.gap)
        e = signals[c][np.isfinite(signals[c])]
        if area == 0:
            notes.append(f"camera {c}: no silhouette in any frame (is the person in view, and "
                         f"the background the empty scene?)")
        elif len(e) and np.percentile(e, 95) - np.median(e) < cfg.min_motion:
            notes.append(f"camera {c}: almost no motion (the silhouette changes by "
                         f"{100 * np.median(e):.1f} % in {cfg.gap} frames, no more than its "
                         f"noise); sync needs the person moving")
    series = {c: _transform(signals[c], cfg.energy_floor) for c in names}
    curves = _PairCurves(names, series, max_lag, cfg.min_overlap)
    off1, conf1 = _stage1(curves, names)
    M = max_lag
    pair_lags, pair_scores = {}, {}
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            r = curves.curves[a, b]
            j, peak, _ = peak_margin(r)
            pair_lags[a, b], pair_scores[a, b] = int(curves.lags[j]), peak
    # how nearly each camera's motion repeats (stage 2's period moves, the confidence cap)
    periods = {c: _periodicity(series[c], 2 * max_lag, cfg.min_overlap) for c in names}
    refined = cfg.refine and src.rig is not None
    if cfg.refine and src.rig is None:
        notes.append("no calibration.toml: offsets from motion energy alone (stage 1), which "
                     "can be a frame or two off")
    offsets, confidence = dict(off1), dict(conf1)
    frame_conf, peak_conf, explained = {}, {}, None
    if refined:
        # images reduced so that a voxel covers about a pixel (160 px wide at 64 voxels):
        # finer images leave every frame's silhouettes partly unexplained by the coarse hull
        consistency = _Consistency(src.rig, src.config.volume_min, src.config.volume_max,
                                   cfg.voxels, max_width=round(2.5 * cfg.voxels))
        masks = {c: _Masks(src.videos[c], models[c], ranges[c][0], n_frames[c], consistency, i)
                 for i, c in enumerate(names)}
        offsets, confidence, frame_conf, peak_conf, explained = _stage2(
            names, consistency, masks, curves, signals[names[0]], off1, conf1, n_frames, M, cfg,
            periods)
    # how nearly each camera's motion repeats (computed above); a repeating motion caps the
    # confidence of the camera's offset relative to the reference (so the reference's own
    # repetition caps all)
    ref = names[0]
    for c in names[1:]:
        p = max(periods[ref][0], periods[c][0])
        if p >= cfg.periodic:
            confidence[c] = min(confidence[c], 1.0 - p)
    repeating = [c for c in names if periods[c][0] >= cfg.periodic]
    if repeating:
        notes.append("the motion repeats (" + ", ".join(
            f"{c} every {periods[c][1]} frames, self-correlation {periods[c][0]:.2f}"
            for c in repeating) + "): silhouettes cannot tell one cycle from the next, and "
            "segmentation errors that repeat with the motion can move an offset by a frame; "
            "the confidence of these cameras (all, if the reference is among them) is capped "
            "at 1 - self-correlation")
    for c in names[1:]:
        if confidence[c] < cfg.low_confidence:
            why = [f"{what} {v[c]:.2f}" for what, v in (("frame", frame_conf), ("peak", peak_conf))
                   if c in v]
            log.info("sync: camera %s: low confidence %.2f (%s)", c, confidence[c],
                     ", ".join(why) or "motion energy")
    return SyncResult(
        cameras=tuple(names), offsets={c: int(offsets[c]) for c in names},
        confidence={c: float(confidence[c]) for c in names},
        threshold=float(cfg.low_confidence), refined=refined,
        frame_confidence={c: float(v) for c, v in frame_conf.items()},
        peak_confidence={c: float(v) for c, v in peak_conf.items()},
        explained=explained, periodicity={c: v[0] for c, v in periods.items()},
        period={c: v[1] for c, v in periods.items()},
        energy_offsets={c: int(v) for c, v in off1.items()},
        energy_confidence={c: float(v) for c, v in conf1.items()},
        pair_lags=pair_lags, pair_scores=pair_scores, signals=signals, n_frames=n_frames,
        notes=tuple(notes))


def _periodicity(series: np.ndarray, max_lag: int, min_overlap: int) -> tuple[float, int | None]:
    """How nearly a camera's motion repeats: the highest self-correlation of its stage-1
    series at a lag in [1, max_lag] past the central lobe (once the correlation has fallen
    below 0.5), and the first lag where it comes within 0.02 of that (the period rather than a
    multiple); (0.0, None) if it never falls so low (slow motion)."""
    lags = np.arange(1, max_lag + 1)
    r = ncc_curve(series, series, lags, min_overlap)
    below = np.flatnonzero(np.nan_to_num(r, nan=1.0) < 0.5)
    if not len(below):
        return 0.0, None
    rest = r[below[0]:]
    if not np.isfinite(rest).any():
        return 0.0, None
    best = float(np.nanmax(rest))
    i = int(np.flatnonzero(np.nan_to_num(rest, nan=-1.0) >= best - 0.02)[0])  # the first
    return float(max(0.0, best)), int(lags[below[0] + i])                       # such peak


# --------------------------------------------------------------------------------------------


def write_offsets(capture: str | os.PathLike, offsets: Mapping[str, int]) -> Path:
    """Set ``[sync] offsets`` in ``capture/capture.toml`` (created if absent), atomically.

    Every other key of the file is kept as it was read (including keys this version does not
    know); comments are not. The result is checked as a :class:`CaptureConfig` (against the
    calibrated cameras when calibration.toml exists) before anything is written. Returns the
    path written."""
    path = Path(capture)
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such capture folder")
    file = path / "capture.toml"
    data: dict[str, Any] = read_toml(file) if file.is_file() else {}
    sync = data.get("sync", {})
    if not isinstance(sync, dict):
        raise ValueError(f"{file}: sync: expected a table, got {sync!r}")
    bad = {c: v for c, v in offsets.items() if not isinstance(c, str) or not is_integer(v)}
    if bad:
        raise ValueError(f"offsets: expected camera name = integer frames, got {bad}")
    data["sync"] = {**sync, "offsets": {c: int(v) for c, v in offsets.items()}}
    names = Rig.load(path / "calibration.toml").names \
        if (path / "calibration.toml").is_file() else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # unknown keys: kept, not ours to judge
        CaptureConfig.from_dict(data, source=str(file), camera_names=names)
    write_toml(file, data, header="hullmocap capture settings (docs/formats.md); [sync] offsets "
                                  "from `hullmocap sync` (docs/sync.md)")
    return file
