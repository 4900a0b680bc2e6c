"""The offline runner behind ``hullmocap run CAPTURE OUT``: every stage over a capture folder,
the results folder written atomically (docs/run.md).

Frames are streamed (one frame of every camera in memory at a time, plus the few init frames
held back for the body). The results folder is built in ``.OUT.partial`` beside OUT and
replaces OUT only when complete, so an interrupted run (Ctrl-C, a kill, an error) leaves the
previous complete results as they were; with checkpoints there, ``--resume`` continues.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from hullmocap.capture.folder import Capture
from hullmocap.export.writer import write_results
from hullmocap.fileio import atomic_write_bytes, atomic_write_text, replace_folder, write_toml
from hullmocap.hull import rle
from hullmocap.hull.grid import VoxelGrid
from hullmocap.silhouette.model import fit_rig
from hullmocap.skeleton.anthropometry import body_findings
from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.joints import FEATURE_NAMES
from hullmocap.tracking.start import find_init_frame, init_pose_doubts
from hullmocap.tracking.summary import tracking_warnings

from .checkpoint import (
    CHECKPOINT,
    OLD_CHECKPOINT,
    CheckpointError,
    read_checkpoint,
    remove_checkpoint,
    write_checkpoint,
)
from .config import RunConfig
from .frame import FramePipeline

log = logging.getLogger(__name__)
RESULTS_FORMAT_VERSION = 1


@dataclass
class RunSummary:
    """What a run did: ``frames`` fitted (capture frame indices ``first .. stop-1``),
    ``init_frame``, ``seconds`` per stage (STAGES) and ``wall`` in all, ``warnings`` (text),
    ``reinitialized`` tracker re-initializations, ``empty_hull`` frames, ``out`` folder,
    ``capture`` the capture folder's absolute path (``hullmocap fit`` redraws the report from it)."""

    out: Path
    first: int
    stop: int
    init_frame: int
    seconds: dict[str, float]
    wall: float
    reinitialized: int = 0
    empty_hull: int = 0
    warnings: list[str] = field(default_factory=list)
    capture: str = ""

    @property
    def frames(self) -> int:
        return self.stop - self.first

    def to_dict(self) -> dict:
        return {"format_version": RESULTS_FORMAT_VERSION, "frames": self.frames,
                "first_frame": self.first, "stop_frame": self.stop, "init_frame": self.init_frame,
                "seconds": {**{k: round(v, 4) for k, v in self.seconds.items()},
                            "wall": round(self.wall, 4)},
                "fps": round(self.frames / self.wall, 3) if self.wall > 0 else 0.0,
                "reinitialized": self.reinitialized, "empty_hull_frames": self.empty_hull,
                "warnings": list(self.warnings), "capture": self.capture}


def capture_grid(capture: Capture, voxels: int | None = None) -> VoxelGrid:
    c = capture.config
    return VoxelGrid.from_bounds(c.volume_min, c.volume_max, voxels or c.voxels)


def run_capture(capture_path: str | os.PathLike, out: str | os.PathLike,
                config: RunConfig = RunConfig(), overwrite: bool = False,
                progress: Callable[[int, int], None] | None = None,
                resume: bool = False) -> RunSummary:
    """Run every stage on the capture folder and write the results folder ``out``.

    The results are built in ``.OUT.partial`` beside ``out``, which replaces ``out`` only when
    complete. Every ``config.checkpoint_every`` frames the state of every stage is saved there
    (``checkpoint.toml`` and npz files, :mod:`hullmocap.pipeline.checkpoint`); an interrupted
    run keeps that folder, and ``resume=True`` continues from its last checkpoint, giving the
    same results (bitwise) as an uninterrupted run. A checkpoint that cannot be resumed from
    (one of an older hullmocap, ``checkpoint.pkl``, is never opened) is a
    :class:`~hullmocap.pipeline.checkpoint.CheckpointError` (a ValueError) saying to run again
    without ``resume``.

    ``progress(done, total)`` is called after each frame. Raises FileExistsError when ``out``
    exists and not ``overwrite``, FileNotFoundError / ValueError for a bad capture (naming the
    file, camera and frame), before any work where it can be checked up front."""
    t_wall = time.perf_counter()
    out = Path(out)
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out}: already exists (--overwrite replaces it)")
    partial = out.parent / f".{out.name}.partial"
    checkpoint = partial / CHECKPOINT
    capture = Capture.open(capture_path)
    with capture:
        if resume and (checkpoint.is_file() or (partial / OLD_CHECKPOINT).exists()):
            effective, pipe, warnings_, chunks = _resume(partial, capture)
            if config.frames is not None and config.frames != effective.frames or \
                    config.init_frame is not None and config.init_frame != effective.init_frame:
                raise ValueError(f"{partial}: the checkpoint is of frames {effective.frames} from "
                                 f"init frame {effective.init_frame}; run without --resume to start over")
            log.info("resuming %s after %d frames", out, pipe.frames_done)
        else:
            if resume:
                log.warning("%s: no checkpoint to resume from; starting from the beginning", partial)
            effective, pipe, warnings_ = _start(capture, config)
            chunks = []
            if partial.exists():
                shutil.rmtree(partial)
            partial.mkdir(parents=True)
            effective.dump(partial / "config.toml")
        init, stop = effective.init_frame, effective.frames[1]
        grid = pipe.grid
        saver = _VolumeSaver(partial / "volumes", capture.camera_names, grid, init) if effective.volumes else None
        total = stop - init

        def keep(i, masks, hull):
            if saver is not None:
                saver.save(i, masks, hull)
            if progress is not None:
                progress(i + 1, total)

        try:
            for k, images in capture.frames(init + pipe.frames_done, stop):
                pipe.push(images, keep)
                every = effective.checkpoint_every
                if every and pipe.frames_done % every == 0 and k + 1 < stop:
                    chunks = write_checkpoint(partial, effective, pipe, warnings_, chunks)
            result = pipe.finish()
            frame_ids = np.arange(init, init + len(result.fits))
            write_results(partial, result.fits, result.dims, capture.fps, extra={"frames": frame_ids})
            _write_features(partial, result.features, capture.camera_names, frame_ids)
            reinit = int(sum(int(f.reinitialized.sum()) for f in result.features))
            empty = int(sum(1 for v in result.hull_voxels if v == 0))
            if empty:
                warnings_.append(f"{empty} frames have an empty visual hull")
            if not capture.body_path and result.dims is not None:     # estimated: say if doubtful
                errors, notes = body_findings(result.dims, "the body estimated from the init hold")
                warnings_ += [f"{e}: the fit is doubtful; measure the person and give body.toml "
                              "(docs/formats.md section 6)" for e in errors] + notes
            warnings_ += tracking_warnings(np.array([f.reinitialized for f in result.features]),
                                           np.array([f.predicted for f in result.features]), frame_ids)
            summary = RunSummary(out, init, init + len(result.fits), init, dict(result.seconds),
                                 time.perf_counter() - t_wall, reinit, empty, warnings_,
                                 str(Path(capture_path).resolve()))
            atomic_write_text(partial / "run.json", json.dumps(summary.to_dict(), indent=2) + "\n")
            remove_checkpoint(partial)
        except BaseException:
            if not checkpoint.is_file():
                shutil.rmtree(partial, ignore_errors=True)
            raise
        replace_folder(partial, out)
        summary.wall = time.perf_counter() - t_wall
        return summary


def _start(capture: Capture, config: RunConfig):
    """(effective config, a new FramePipeline, warnings) of a run from the beginning."""
    first, stop = capture.frame_range
    if config.frames is not None:
        a, b = config.frames
        if not first <= a < b <= stop:
            raise ValueError(f"frames {a}:{b}: outside the capture's frames [{first}, {stop})")
        first, stop = a, b
    dims = BodyDims.load(capture.body_path) if capture.body_path else None
    body_notes: list[str] = []
    if dims is not None:
        errors, body_notes = body_findings(dims, str(capture.body_path))
        if errors:
            raise ValueError("; ".join(errors))
    grid = capture_grid(capture, config.voxels)
    backgrounds = [capture.background_frames(c, config.background_frames) for c in capture.camera_names]
    models = fit_rig(capture.rig, backgrounds, config.silhouette)
    doubts: list[str] = []
    if config.init_frame is None:
        init = find_init_frame(capture, models, first, stop, config.init_search, config.tracking.init)
    else:
        init = config.init_frame
        if not first <= init < stop:
            raise ValueError(f"init frame {init}: outside the frames [{first}, {stop})")
        doubts = init_pose_doubts(capture, models, init, config.tracking.init)
    effective = replace(config, frames=(first, stop), init_frame=init,
                        voxels=config.voxels or capture.config.voxels)
    warnings_: list[str] = [f"{d} (forced with --init-frame)" for d in doubts] + body_notes
    if init > first:
        warnings_.append(f"frames {first}..{init - 1} come before the initialization pose "
                         f"(frame {init}) and are not fitted")
    pipe = FramePipeline(capture.rig, backgrounds, grid, capture.front_cameras, dims=dims,
                         fit=config.fit, tracking=config.tracking, silhouette=config.silhouette,
                         body_frames=config.body_frames, hull_groups=config.hull_groups,
                         fps=capture.fps, models=models)
    return effective, pipe, warnings_


def _resume(partial: Path, capture: Capture):
    """(effective config, the FramePipeline, warnings, result chunks) of the checkpoint in
    ``partial`` (:func:`hullmocap.pipeline.checkpoint.read_checkpoint`), the pipeline built
    again on the capture's rig with the checkpoint's configuration."""
    config, stages, warnings_, chunks, (fits, features, voxels) = read_checkpoint(partial)
    rig = capture.rig
    if len(stages["pipeline"]["background_mean"]) != len(rig):
        raise CheckpointError(f"{partial}: the checkpoint is of {len(stages['pipeline']['background_mean'])} "
                              f"cameras, the capture has {len(rig)}; run again without --resume to start over")
    pipe = FramePipeline.from_checkpoint_state(
        stages, rig, capture_grid(capture, config.voxels), capture.front_cameras, fit=config.fit,
        tracking=config.tracking, silhouette=config.silhouette, body_frames=config.body_frames,
        hull_groups=config.hull_groups, fps=capture.fps)
    pipe.fits, pipe.features, pipe.hull_voxels = fits, features, voxels
    return config, pipe, warnings_, chunks


class _VolumeSaver:
    """volumes/: per frame the hull and each camera's silhouette, HMRL-encoded (docs/formats.md
    section 11; the folder: section 13): ``hull/NNNNNN.rle``, ``masks/<cam>/NNNNNN.rle``, and
    ``grid.toml``."""

    def __init__(self, root: Path, cameras, grid: VoxelGrid, first: int):
        self.root, self.cameras, self.first = root, tuple(cameras), first
        (root / "hull").mkdir(parents=True, exist_ok=True)
        for c in self.cameras:
            (root / "masks" / c).mkdir(parents=True, exist_ok=True)
        write_toml(root / "grid.toml", {"format_version": 1, "origin": list(map(float, grid.origin)),
                                        "voxel_size": float(grid.voxel_size),
                                        "shape": list(map(int, grid.shape))},
                   header="the voxel grid of volumes/hull (docs/formats.md section 13)")

    def save(self, i: int, masks, hull) -> None:
        # plain writes: the whole results folder is swapped in atomically once complete, so
        # per-file renames and fsyncs (a few ms each) would buy nothing
        name = f"{self.first + i:06d}.rle"
        (self.root / "hull" / name).write_bytes(rle.encode(hull))
        for c, m in zip(self.cameras, masks):
            (self.root / "masks" / c / name).write_bytes(rle.encode(m))


def _write_features(out: Path, features, cameras, frames: np.ndarray) -> None:
    """features.npz (xyz, uv, tracked, confidence, reinitialized, predicted, names, cameras,
    frames) and features.csv beside it."""
    import io

    xyz = np.stack([f.xyz for f in features])
    uv = np.stack([f.uv for f in features], axis=1)
    arrays = {"format_version": np.int64(1), "xyz": xyz, "uv": uv,
              "tracked": np.all(np.isfinite(uv), axis=-1),
              "confidence": np.stack([f.confidence for f in features]),
              "reinitialized": np.stack([f.reinitialized for f in features]),
              "predicted": np.stack([f.predicted for f in features]),
              "names": np.array(FEATURE_NAMES), "cameras": np.array(cameras), "frames": frames}
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(out / "features.npz", buf.getvalue())
    lines = ["frame,feature,x_m,y_m,z_m,rms_px,reinitialized,predicted"]
    for i, k in enumerate(frames):
        for j, n in enumerate(FEATURE_NAMES):
            x, y, z = xyz[i, j]
            lines.append(f"{k},{n},{x:.5f},{y:.5f},{z:.5f},{arrays['confidence'][i, j]:.3f},"
                         f"{int(arrays['reinitialized'][i, j])},{int(arrays['predicted'][i, j])}")
    atomic_write_text(out / "features.csv", "\n".join(lines) + "\n")


@dataclass
class Refit:
    """What :func:`refit` did: ``config`` written; ``capture`` the capture folder the results
    were made from, where known (for the report's overlays and the scores); ``report``
    (report.html redrawn, or None) and ``notes`` (what was left out or removed, and why), filled
    by :func:`hullmocap.viz.refresh.refresh_after_refit`."""

    config: RunConfig
    capture: Path | None = None
    report: Path | None = None
    notes: list[str] = field(default_factory=list)


def refit(out: str | os.PathLike, fit=None, capture: str | os.PathLike | None = None) -> Refit:
    """Fit the skeleton again from a results folder's saved features and volumes, with
    ``fit`` (a FitConfig; None: the folder's config.toml's), and rewrite joints.npz,
    motion.bvh, joints.trc, body.toml and config.toml. The other stages are not recomputed:
    the results are those ``hullmocap run`` would give with that fit configuration (tested
    bitwise).

    The new files are written beside the old ones first and moved into place together once
    all are complete, so an error or an interruption while fitting or writing leaves the
    folder as it was. ``capture``: the capture folder the results were made from (it must
    exist), else the one run.json names where it is still there, else None; returned in the
    :class:`Refit`. report.html and eval.json still show the previous fit:
    :func:`hullmocap.viz.refresh.refit_results` refits and brings them in step."""
    from hullmocap.fileio import read_toml
    from hullmocap.fit.fitter import SkeletonFitter
    from hullmocap.fit.flags import tracking_flags

    out = Path(out)
    for need in ("config.toml", "features.npz", "body.toml", "volumes/grid.toml"):
        if not (out / need).is_file():
            raise FileNotFoundError(f"{out}: no {need} (hullmocap fit needs a results folder "
                                    "written by hullmocap run with its volumes)")
    config = RunConfig.load(out / "config.toml")
    if fit is not None:
        config = replace(config, fit=fit)
    capture = _refit_capture(out, capture)
    dims = BodyDims.load(out / "body.toml")
    g = read_toml(out / "volumes" / "grid.toml")
    grid = VoxelGrid(tuple(g["origin"]), float(g["voxel_size"]), tuple(g["shape"]))
    with np.load(out / "features.npz") as f:
        xyz, frames = f["xyz"], f["frames"]
        reinit, predicted = f["reinitialized"], f["predicted"]
    with np.load(out / "joints.npz") as j:
        fps = float(j["fps"])
    fitter = SkeletonFitter(dims, grid, config.fit, rate=fps)
    fits = []
    t0 = time.perf_counter()
    for i, k in enumerate(frames):
        path = out / "volumes" / "hull" / f"{int(k):06d}.rle"
        if not path.is_file():
            raise FileNotFoundError(f"{path}: missing (frame {int(k)}); was the run made with --no-volumes?")
        hull = rle.decode(path.read_bytes())
        if hull.shape != grid.shape:
            raise ValueError(f"{path}: a hull of shape {hull.shape}, expected {grid.shape} (volumes/grid.toml)")
        fr = fitter.start(xyz[i], hull) if i == 0 else fitter.fit(xyz[i], hull)
        fr.flags |= tracking_flags(reinit[i], predicted[i])
        fits.append(fr)
    seconds = time.perf_counter() - t0
    stage = Path(tempfile.mkdtemp(prefix=".refit.", suffix=".tmp", dir=out))
    try:
        write_results(stage, fits, dims, fps, extra={"frames": np.asarray(frames)})
        config.dump(stage / "config.toml")
        _record_refit(out / "run.json", stage / "run.json", config.fit.mode, seconds)
        for new in sorted(stage.iterdir()):
            os.replace(new, out / new.name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return Refit(config, capture)


def _record_refit(run_json: Path, staged: Path, mode: str, seconds: float) -> None:
    """Stage ``run_json`` with a ``refit`` entry: the fit mode and the seconds the refit's
    fitting took (``seconds.fit`` stays the run's own, measured with the other stages). A
    run.json that is missing or unreadable is left as it is."""
    try:
        summary = json.loads(run_json.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    if not isinstance(summary, dict):
        return
    summary["refit"] = {"fit_mode": mode, "fit_seconds": round(seconds, 4)}
    staged.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")


def _refit_capture(out: Path, capture) -> Path | None:
    """The capture folder of a refit's report: ``capture`` (which must exist), else the one
    run.json names if it is still there, else None."""
    if capture is not None:
        capture = Path(capture)
        if not (capture / "capture.toml").is_file():
            raise FileNotFoundError(f"{capture}: no capture.toml (--capture names the capture folder "
                                    f"{out} was made from)")
        return capture
    try:
        named = json.loads((out / "run.json").read_text(encoding="utf-8")).get("capture") or ""
    except (OSError, ValueError, AttributeError):
        return None
    return Path(named) if named and (Path(named) / "capture.toml").is_file() else None
