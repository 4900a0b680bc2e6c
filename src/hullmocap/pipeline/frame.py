"""The per-frame composition of every stage, on frames already in memory: silhouettes, visual
hull, initialization and tracking, skeleton fit.

One function, :func:`process_frames`, streams frames through the stages (nothing but the
per-frame results is kept), so that the offline runner, the live runner, the benchmarks and
the end-to-end tests share it. The first frame must be the initialization pose.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields
from typing import Iterable, Sequence

import numpy as np

from hullmocap.camera.model import Rig
from hullmocap.fileio import check_state_fields
from hullmocap.fit.fitter import FitConfig, FrameFit, SkeletonFitter
from hullmocap.fit.flags import tracking_flags
from hullmocap.hull.carve import HullCarver, intersect_partial_hulls
from hullmocap.hull.grid import VoxelGrid
from hullmocap.silhouette.model import BackgroundModel, SilhouetteConfig, fit_rig, segment_frame
from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.body_estimate import estimate_body
from hullmocap.tracking import backends
from hullmocap.tracking.start import InitPoseRecovery, start_tracking
from hullmocap.tracking.tracker import FrameFeatures, TrackingConfig

STAGES = ("silhouettes", "hull", "tracking", "fit")
#: the default camera groups of the partial hulls (:func:`camera_groups`; ``[run] hull_groups``)
HULL_GROUPS = "pairs"
#: initialization frames held back to estimate the body (``[run] body_frames``)
BODY_FRAMES = 5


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
                   silhouette: SilhouetteConfig | None = None, body_frames: int = BODY_FRAMES,
                   keep=None, fps: float = 30.0, hull_groups=HULL_GROUPS) -> PipelineResult:
    """Run every stage over ``frames`` (an iterable of one (H, W, 3) uint8 BGR image per
    camera of ``rig``), the first being the initialization pose (:class:`FramePipeline`).

    ``keep``: optional callable ``keep(index, masks, hull)`` called per frame (to save
    volumes) before they are dropped."""
    pipe = FramePipeline(rig, backgrounds, grid, front, dims, fit, tracking, silhouette, body_frames,
                         hull_groups=hull_groups, fps=fps)
    for images in frames:
        pipe.push(images, keep)
    return pipe.finish()


class FramePipeline:
    """The stages' state from frame to frame, fed one frame at a time with :meth:`push`.

    ``backgrounds``: per camera, frames of the empty scene ((N, H, W, 3) or a list);
    ``grid``: the capture volume; ``front``: the front pair's camera names; ``dims``: the
    body, or None to estimate it (:func:`hullmocap.skeleton.body_estimate.estimate_body`) from the
    median of the tracked features over frames 1 .. ``body_frames`` (the person still in the
    initialization pose: the trackers have settled on the skin regions by then, while frame
    0's features are the GVD regions' centroids) and the highest hull of those frames; those
    frames are held back until the body is known. ``fps``: the capture's frame rate (the fit's
    feature filter works in time). ``hull_groups``: see :func:`camera_groups`. ``models``: the
    background models already fitted to ``backgrounds`` (:func:`fit_rig`), if the caller has
    them; else they are fitted here.

    Between the stages: the trackers restart where the init pose recurs
    (:class:`hullmocap.tracking.start.InitPoseRecovery`), and what the fit knows is passed back to
    the trackers (:meth:`_guide_trackers`).

    :meth:`checkpoint_state` is what carries from frame to frame (background models, body,
    trackers, init-pose recovery, fitter), as plain data, and :meth:`from_checkpoint_state`
    builds the pipeline again from it: how the runner checkpoints a run for ``--resume``
    (:mod:`hullmocap.pipeline.checkpoint`; it saves the per-frame results ``fits``,
    ``features``, ``hull_voxels`` beside it, in chunks). ``tracker_backend``: the tracker's
    implementation (:func:`hullmocap.tracking.start.start_tracking`).
    """

    #: attributes :meth:`checkpoint_state` writes (under these or derived names)
    CARRIED = ("dims", "seconds", "models", "tracker", "recovery", "fitter", "held", "held_masks")
    #: attributes rebuilt from the run's configuration and the capture, or saved by the runner
    REBUILT = ("rig", "grid", "front", "fit_config", "tracking", "tracker_backend", "body_frames",
               "fps", "centre", "groups", "_carver", "_partials", "fits", "features", "hull_voxels")

    def __init__(self, rig: Rig, backgrounds: Sequence, grid: VoxelGrid, front: tuple[str, str],
                 dims: BodyDims | None = None, fit: FitConfig = FitConfig(),
                 tracking: TrackingConfig | None = None, silhouette: SilhouetteConfig | None = None,
                 body_frames: int = BODY_FRAMES, hull_groups=HULL_GROUPS, fps: float = 30.0,
                 models=None, *, tracker_backend: str = "camshift"):
        if isinstance(body_frames, bool) or not isinstance(body_frames, int) or body_frames < 1:
            raise ValueError(f"body_frames: expected an integer >= 1, got {body_frames!r}")
        self.rig, self.grid, self.front, self.dims = rig, grid, tuple(front), dims
        self.fit_config, self.tracking, self.body_frames = fit, tracking, body_frames
        self.fps = float(fps)
        self.tracker_backend = tracker_backend
        self.models = fit_rig(rig, backgrounds, silhouette) if models is None else list(models)
        lo, hi = grid.bounds
        self.centre = (lo + hi) / 2
        self.seconds = dict.fromkeys(STAGES, 0.0)
        self.tracker = self.fitter = self.recovery = None
        self.fits: list[FrameFit] = []
        self.features: list[FrameFeatures] = []
        self.hull_voxels: list[int] = []
        self.held: list = []
        self.held_masks: list = []      # the held frames' silhouettes: the body's limbs are measured there
        self.groups = camera_groups(rig, hull_groups)
        self._carver = self._partials = None

    def checkpoint_state(self) -> dict[str, dict]:
        """What carries from frame to frame, per stage: ``pipeline`` (frames done, the body's
        body.toml dict or None, seconds per stage, the background models' ``mean``/``sigma``
        (H, W, 3) float32 per camera, the frames held back for the body and their silhouettes),
        and, once started, ``tracker``, ``recovery``, ``fitter`` (their ``checkpoint_state``).
        Values are plain data: numbers, strings, None, arrays, lists, tuples and dicts."""
        check_state_fields(self, self.CARRIED, self.REBUILT)
        out = {"pipeline": {
            "frames_done": self.frames_done,
            "dims": self.dims.to_toml_dict() if self.dims is not None else None,
            "seconds": dict(self.seconds),
            "background_mean": [m.mean for m in self.models],
            "background_sigma": [m.sigma for m in self.models],
            "held": [({f.name: getattr(ff, f.name) for f in fields(ff)}, hull) for ff, hull in self.held],
            "held_masks": list(self.held_masks)}}
        if self.tracker is not None:
            out["tracker"] = {"backend": backends.backend_name(self.tracker),
                              **self.tracker.checkpoint_state()}
            out["recovery"] = self.recovery.checkpoint_state()
        if self.fitter is not None:
            out["fitter"] = self.fitter.checkpoint_state()
        return out

    @classmethod
    def from_checkpoint_state(cls, state: dict[str, dict], rig: Rig, grid: VoxelGrid,
                              front: tuple[str, str], fit: FitConfig = FitConfig(),
                              tracking: TrackingConfig | None = None,
                              silhouette: SilhouetteConfig | None = None,
                              body_frames: int = BODY_FRAMES, hull_groups=HULL_GROUPS,
                              fps: float = 30.0) -> "FramePipeline":
        """The pipeline of :meth:`checkpoint_state`'s ``state``, with the configuration and rig
        it was made with; the per-frame results (``fits``, ``features``, ``hull_voxels``) are
        the caller's to put back."""
        p = state["pipeline"]
        config = silhouette or SilhouetteConfig()
        models = [BackgroundModel(m, s, config) for m, s in zip(p["background_mean"], p["background_sigma"])]
        if len(models) != len(rig):
            raise ValueError(f"checkpoint: {len(models)} background models for {len(rig)} cameras")
        dims = BodyDims.from_toml_dict(p["dims"], source="checkpoint") if p["dims"] is not None else None
        pipe = cls(rig, None, grid, front, dims, fit, tracking, silhouette, body_frames, hull_groups,
                   fps, models=models)
        pipe.seconds = dict(p["seconds"])
        pipe.held = [(FrameFeatures(**ff), hull) for ff, hull in p["held"]]
        pipe.held_masks = list(p["held_masks"])
        if "tracker" in state:
            t = dict(state["tracker"])
            pipe.tracker_backend = t.pop("backend")
            pipe.tracker = backends.tracker_backend(pipe.tracker_backend).from_checkpoint_state(
                t, rig, tracking or TrackingConfig())
            pipe.recovery = InitPoseRecovery.from_checkpoint_state(state["recovery"], pipe.tracker, rig, front)
        if "fitter" in state:
            pipe.fitter = SkeletonFitter(pipe.dims, grid, fit, rate=pipe.fps)
            pipe.fitter.load_checkpoint_state(state["fitter"])
        return pipe

    @property
    def frames_done(self) -> int:
        """Frames pushed so far."""
        return len(self.features)

    def share_carvers(self, other: "FramePipeline") -> None:
        """Carve with ``other``'s hull carvers (a pipeline of the same rig, grid and camera
        groups), whose projection tables are then built once for both."""
        if other.rig is not self.rig or other.grid != self.grid or other.groups != self.groups:
            raise ValueError("share_carvers: the pipelines differ in rig, grid or camera groups")
        self._carver, self._partials = other._carver, other._partials

    @property
    def carver(self) -> HullCarver:
        if self._carver is None:
            self._carver = HullCarver(self.rig, self.grid)
        return self._carver

    def carve(self, masks) -> np.ndarray:
        """The frame's visual hull: one carve of every camera, or (paper section 2) a partial
        hull per camera group, intersected; the same voxels either way (tested). In one process
        the partial hulls are intersected as they are; a camera node would send them
        run-length encoded (:mod:`hullmocap.hull.rle`, whose round trip is exact)."""
        if self.groups is None:
            return self.carver.carve(masks)
        if self._partials is None:
            index = {c.name: i for i, c in enumerate(self.rig)}
            self._partials = [(HullCarver(self.rig.subset(g), self.grid, min_views=0), [index[n] for n in g])
                              for g in self.groups]
        partials = [carver.carve([masks[i] for i in idx]) for carver, idx in self._partials]
        return intersect_partial_hulls(partials, self.carver.in_view)

    def push(self, images: Sequence[np.ndarray], keep=None) -> None:
        """Process the next frame (one image per camera)."""
        i = len(self.features)
        t0 = time.perf_counter()
        masks = segment_frame(self.models, images, frame=i)
        t1 = time.perf_counter()
        hull = self.carve(masks)
        t2 = time.perf_counter()
        if self.tracker is None:
            self.tracker = start_tracking(self.rig, self.front, self.centre, images, masks, self.tracking,
                                          backend=self.tracker_backend)
            self.recovery = InitPoseRecovery(self.tracker, self.rig, self.front, self.centre, masks)
            ff = FrameFeatures(self.tracker.xyz.copy(), np.full((len(self.rig), 5, 2), np.nan),
                               np.zeros(5), np.zeros(5, bool), np.zeros(5, bool))
        else:
            ff = self.recovery.check(images, masks, self.tracker.update(images, masks))
        t3 = time.perf_counter()
        for k, dt in zip(STAGES, (t1 - t0, t2 - t1, t3 - t2)):
            self.seconds[k] += dt
        if keep is not None:
            keep(i, masks, hull)
        self.features.append(ff)
        self.hull_voxels.append(int(hull.sum()))
        if self.fitter is None and self.dims is None and i <= self.body_frames:
            self.held.append((ff, hull))
            self.held_masks.append(masks)
            if i < self.body_frames:
                return
        if self.fitter is None:
            self._start_fitter()
            pending, self.held = self.held or [(ff, hull)], []
        else:
            pending = [(ff, hull)]
        for f_, h_ in pending:
            self._fit(f_, h_)
        self._guide_trackers()

    def _guide_trackers(self) -> None:
        """What the fit knows that the trackers do not is passed back, so that they follow
        the right blob from the next frame on: features the fit put elsewhere (feet from the
        hull, ``feet_from_hull``; hands out of reach carried with their shoulders,
        ``hands_in_reach``) and, with ``guide_trackers``, the fitted body (shoulders, hips)."""
        for k, point in enumerate(self.fitter.relocated):
            if np.isfinite(point).all():
                self.tracker.relocate(k, point)
        if self.fit_config.uses("guide_trackers"):
            self.tracker.follow_body(self.fits[-1].positions)

    def finish(self) -> PipelineResult:
        """The results so far (fits every frame still held back for the body)."""
        if not self.features:
            raise ValueError("frames: no frame given")
        if self.fitter is None:                      # fewer frames than body_frames
            self._start_fitter()
            pending, self.held = self.held, []
            for f_, h_ in pending:
                self._fit(f_, h_)
        return PipelineResult(self.fits, self.features, self.hull_voxels, self.dims, self.seconds)

    def _start_fitter(self) -> None:
        if self.dims is None:
            masks = self.held_masks
            self.dims = _body_from(self.held, self.grid, self.rig, masks if len(masks) == len(self.held) else None)
        self.held_masks = []
        self.fitter = SkeletonFitter(self.dims, self.grid, self.fit_config, rate=self.fps)

    def _fit(self, ff: FrameFeatures, hull: np.ndarray) -> None:
        t = time.perf_counter()
        frame_fit = self.fitter.fit(ff.xyz, hull) if self.fits else self.fitter.start(ff.xyz, hull)
        frame_fit.flags |= tracking_flags(ff.reinitialized, ff.predicted)
        self.seconds["fit"] += time.perf_counter() - t
        self.fits.append(frame_fit)


def camera_groups(rig: Rig, groups) -> list[tuple[str, ...]] | None:
    """The camera groups of the partial hulls: ``"all"`` (None: one carve of every camera),
    ``"pairs"`` (consecutive pairs in rig order, as the paper's two cameras per PC; an odd last
    camera alone) or a list of lists of camera names covering every camera once."""
    names = [c.name for c in rig]
    if groups == "all":
        return None
    if groups == "pairs":
        return [tuple(names[i:i + 2]) for i in range(0, len(names), 2)]
    if isinstance(groups, str) or not all(isinstance(g, (list, tuple)) for g in groups):
        raise ValueError(f"hull_groups: expected \"all\", \"pairs\" or a list of lists of camera "
                         f"names, got {groups!r}")
    flat = [n for g in groups for n in g]
    if sorted(flat) != sorted(names):
        raise ValueError(f"hull_groups: the groups {groups!r} must hold every camera ({names}) once")
    return [tuple(g) for g in groups]


def _body_from(held, grid: VoxelGrid, rig: Rig | None = None, masks=None) -> BodyDims:
    """Body dimensions from the held initialization frames (see :func:`process_frames`) and,
    given, their silhouettes ``masks`` (per held frame, one per camera of ``rig``): the limbs'
    thickness and the hip width are measured there (:mod:`hullmocap.skeleton.body_measure`)."""
    settled = held[1:] or held
    xyz = np.nanmedian(np.stack([ff.xyz for ff, _ in settled]), axis=0)
    tallest = max((h for _, h in settled), key=lambda h: np.flatnonzero(h.any(axis=(0, 1))).max(initial=-1))
    if masks is None:
        return estimate_body(xyz, tallest, grid)
    return estimate_body(xyz, tallest, grid, rig, masks[1:] if len(held) > 1 else masks)
