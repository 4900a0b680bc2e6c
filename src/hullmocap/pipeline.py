"""The per-frame composition of every stage, on frames already in memory: silhouettes, visual
hull, initialization and tracking, skeleton fit.

One function, :func:`process_frames`, streams frames through the stages (nothing but the
per-frame results is kept), so that the offline runner, the live runner, the benchmarks and
the end-to-end tests share it. The first frame must be the initialization pose.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

from .body import BodyDims
from .body_estimate import estimate_body
from .camera import Rig
from .features import start_tracking
from .fit import FitConfig, FrameFit, SkeletonFitter
from .flags import FLAG_FEATURE_MISSING, FLAG_REINITIALIZED
from .grid import VoxelGrid
from .hull import HullCarver
from .silhouette import SilhouetteConfig, fit_rig, segment_frame
from .tracking import FrameFeatures, TrackingConfig

STAGES = ("silhouettes", "hull", "tracking", "fit")


@dataclass
class PipelineResult:
    """Per frame: ``fits`` (FrameFit), ``features`` (FrameFeatures; the first frame's is the
    initialization), ``hull_voxels`` (occupied voxel count); ``dims`` the body used;
    ``seconds`` total time per stage (STAGES)."""

    fits: list[FrameFit]
    features: list[FrameFeatures]
    hull_voxels: list[int]
    dims: BodyDims
    seconds: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))


def process_frames(rig: Rig, backgrounds: Sequence, frames: Iterable[Sequence[np.ndarray]],
                   grid: VoxelGrid, front: tuple[str, str], dims: BodyDims | None = None,
                   fit: FitConfig = FitConfig(), tracking: TrackingConfig | None = None,
                   silhouette: SilhouetteConfig | None = None, body_frames: int = 5,
                   keep=None) -> PipelineResult:
    """Run every stage over ``frames`` (an iterable of one (H, W, 3) uint8 BGR image per
    camera of ``rig``), the first being the initialization pose.

    ``backgrounds``: per camera, frames of the empty scene ((N, H, W, 3) or a list);
    ``grid``: the capture volume; ``front``: the front pair's camera names; ``dims``: the
    body, or None to estimate it (:func:`hullmocap.body_estimate.estimate_body`) from the
    median of the tracked features over frames 1 .. ``body_frames`` (the person still in the
    initialization pose: the trackers have settled on the skin regions by then, while frame
    0's features are the GVD regions' centroids) and the highest hull of those frames;
    those frames are held back until the body is known. ``keep``: optional callable
    ``keep(index, masks, hull)`` called per frame (to save volumes) before they are dropped.
    """
    if isinstance(body_frames, bool) or not isinstance(body_frames, int) or body_frames < 1:
        raise ValueError(f"body_frames: expected an integer >= 1, got {body_frames!r}")
    seconds = dict.fromkeys(STAGES, 0.0)
    measured = _measure(rig, backgrounds, frames, grid, front, tracking, silhouette, seconds, keep)
    fits, feats, voxels = [], [], []
    fitter = None
    held: list = []
    for i, (ff, hull) in enumerate(measured):
        feats.append(ff)
        voxels.append(int(hull.sum()))
        if fitter is None and dims is None and i <= body_frames:
            held.append((ff, hull))
            if i < body_frames:
                continue
        if fitter is None:
            if dims is None:
                dims = _body_from(held, grid)
            fitter = SkeletonFitter(dims, grid, fit)
            pending = held or [(ff, hull)]
            held = []
        else:
            pending = [(ff, hull)]
        for f_, h_ in pending:
            t = time.perf_counter()
            frame_fit = fitter.fit(f_.xyz, h_) if fits else fitter.start(f_.xyz, h_)
            if f_.reinitialized.any():
                frame_fit.flags |= FLAG_REINITIALIZED
            if f_.predicted.any():
                frame_fit.flags |= FLAG_FEATURE_MISSING
            seconds["fit"] += time.perf_counter() - t
            fits.append(frame_fit)
    if not feats:
        raise ValueError("frames: no frame given")
    if fitter is None:                      # fewer frames than body_frames
        dims = _body_from(held, grid)
        fitter = SkeletonFitter(dims, grid, fit)
        for f_, h_ in held:
            fits.append(fitter.fit(f_.xyz, h_) if fits else fitter.start(f_.xyz, h_))
    return PipelineResult(fits, feats, voxels, dims, seconds)


def _body_from(held, grid: VoxelGrid) -> BodyDims:
    """Body dimensions from the held initialization frames (see :func:`process_frames`)."""
    settled = held[1:] or held
    xyz = np.nanmedian(np.stack([ff.xyz for ff, _ in settled]), axis=0)
    tallest = max((h for _, h in settled), key=lambda h: np.flatnonzero(h.any(axis=(0, 1))).max(initial=-1))
    return estimate_body(xyz, tallest, grid)


def _measure(rig, backgrounds, frames, grid, front, tracking, silhouette, seconds, keep):
    """Per frame: (FrameFeatures, hull): silhouettes, hull, trackers."""
    models = fit_rig(rig, backgrounds, silhouette)
    carver = HullCarver(rig, grid)
    lo, hi = grid.bounds
    centre = (lo + hi) / 2
    tracker = None
    for i, images in enumerate(frames):
        t0 = time.perf_counter()
        masks = segment_frame(models, images, frame=i)
        t1 = time.perf_counter()
        hull = carver.carve(masks)
        t2 = time.perf_counter()
        if tracker is None:
            tracker = start_tracking(rig, front, centre, images, masks, tracking)
            ff = FrameFeatures(tracker.xyz.copy(), np.full((len(rig), 5, 2), np.nan),
                               np.zeros(5), np.zeros(5, bool), np.zeros(5, bool))
        else:
            ff = tracker.update(images, masks)
        t3 = time.perf_counter()
        for k, dt in zip(STAGES, (t1 - t0, t2 - t1, t3 - t2)):
            seconds[k] += dt
        if keep is not None:
            keep(i, masks, hull)
        yield ff, hull
