"""Write a complete synthetic capture folder with its ground truth (docs/formats.md).

``generate_capture(out, config)`` builds the body, the motion (built-in or BVH), the ring rig
and the room, renders every frame, and writes::

    OUT/calibration.toml  capture.toml  videos/<cam>/  background/<cam>/
    OUT/truth/joints.npz  features.npz  masks/<cam>/  shadow/<cam>/  body.toml  synth.toml

The folder is built under a temporary name beside OUT and renamed into place when complete, so
an interrupted run never leaves a half-written capture (an existing OUT is replaced only with
``overwrite=True``).
"""

from __future__ import annotations

import io
import logging
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from hullmocap.camera.model import Rig
from hullmocap.fileio import atomic_folder, atomic_write_bytes, write_toml
from hullmocap.skeleton.body import BodyDims
from hullmocap.skeleton.joints import FEATURE_NAMES, JOINT_NAMES

from .bodyshape import BodyShape, body_primitives, lowest_point
from .bones import SYNTH_JOINTS, B, MotionFrames, init_pose_dirs, positions
from .cameras import ring_rig
from .config import SynthConfig
from .motions import MOTIONS, procedural_motion
from .render import VISIBLE_FRACTION, Renderer
from .retarget import clip_motion, load_clip, resample, slerp_dirs
from .scene import Room

log = logging.getLogger(__name__)
TOES = [B["l_toe"], B["r_toe"]]


@dataclass(frozen=True)
class SynthScene:
    """Everything a capture is rendered from: body, motion, joint positions, rig, room."""

    config: SynthConfig
    dims: BodyDims
    shape: BodyShape
    motion: MotionFrames
    joints: np.ndarray        # (F, len(SYNTH_JOINTS), 3) metres
    init_frames: np.ndarray   # (n_init,) frame indices of the held initialization pose
    rig: Rig
    room: Room

    def primitives(self, frame: int):
        return body_primitives(self.joints[frame], self.motion.dirs[frame, TOES], self.dims,
                               self.shape)


def synthetic_body(height: float, body: dict | None = None,
                   leg_splay: float = np.radians(6.0)) -> tuple[BodyDims, BodyShape]:
    """The synthetic person's dimensions and shape.

    ``body``: a ``body.toml`` dict giving the proportions (its own height is recomputed from
    the geometry); else the default proportions scaled to ``height`` (floor to top of head in
    the initialization pose, legs ``leg_splay`` radians from the vertical).
    """
    if body:
        dims = BodyDims.from_toml_dict(body, source="synth body")
        shape = BodyShape.for_body(dims)
        top = _standing_top(dims, shape, leg_splay)
        if "height" in body and abs(top - dims.height) > 0.01:
            log.warning("synth body: its height %.3f m is replaced by %.3f m, the height its "
                        "segments give the synthetic person", dims.height, top)
    else:
        dims, shape = BodyDims(), BodyShape()
        k = height / _standing_top(dims, shape, leg_splay)
        dims, shape = dims.scaled(k), shape.scaled(k)
    return replace(dims, height=_standing_top(dims, shape, leg_splay)), shape


def _standing_top(dims: BodyDims, shape: BodyShape, splay: float) -> float:
    m = MotionFrames(np.zeros((1, 3)), init_pose_dirs(splay)[None])
    p = positions(dims, m)
    prims = body_primitives(p[0], m.dirs[0, TOES], dims, shape)
    head = prims[0][0]
    top = head.centre[2] + np.sqrt(np.sum((head.semi * head.axes[2, :]) ** 2))
    return float(top - lowest_point(prims))


def _ground(motion: MotionFrames, dims, shape, frames) -> float:
    """Vertical offset that puts the feet on the floor (median lowest point over ``frames``)."""
    p = positions(dims, motion[frames])
    lows = [lowest_point(body_primitives(p[i], motion.dirs[frames][i, TOES], dims, shape))
            for i in range(len(p))]
    return -float(np.median(lows))


def build_motion(config: SynthConfig, dims: BodyDims, shape: BodyShape) -> tuple[MotionFrames, np.ndarray]:
    """The capture's motion, grounded, and its init-pose frame indices."""
    splay = np.radians(config.leg_splay_deg)
    n_init = config.init_frames
    init = MotionFrames(np.zeros((1, 3)), init_pose_dirs(splay)[None])
    init = MotionFrames(init.pelvis + [0.0, 0.0, _ground(init, dims, shape, [0])], init.dirs)
    if config.motion in MOTIONS:
        m = procedural_motion(config.motion, dims, config.frames, config.fps, n_init, splay)
        m = MotionFrames(m.pelvis + init.pelvis[0], m.dirs)
        return m, np.arange(n_init)
    path = Path(config.motion)
    if path.suffix.lower() != ".bvh":
        raise ValueError(f"motion: {config.motion!r} is neither a built-in motion "
                         f"({', '.join(sorted(MOTIONS))}) nor a .bvh file")
    clip = resample(load_clip(path, config.joint_map, config.bvh_up_axis), config.fps)
    m = clip_motion(clip, dims, keep_translation=config.keep_translation, spine=config.spine,
                    clavicles=config.clavicles)
    sample = np.linspace(0, len(m) - 1, min(len(m), 60)).astype(int)
    m = MotionFrames(m.pelvis + [0.0, 0.0, _ground(m, dims, shape, sample)], m.dirs)
    n_clip = config.frames - n_init - config.blend_frames
    if n_clip < 1:
        raise ValueError(f"frames: {config.frames} leaves no frame of the clip after "
                         f"{n_init} init and {config.blend_frames} blend frames")
    if n_clip > len(m):
        log.warning("%s holds %d frames at %g fps; the capture gets %d frames, not %d",
                    path, len(m), config.fps, n_init + config.blend_frames + len(m), config.frames)
        n_clip = len(m)
    m = m[:n_clip]
    w = (np.arange(1, config.blend_frames + 1) / (config.blend_frames + 1))
    w = w * w * (3 - 2 * w)
    blend = MotionFrames(init.pelvis + w[:, None] * (m.pelvis[:1] - init.pelvis),
                         slerp_dirs(init.dirs[0], m.dirs[0], w))
    held = MotionFrames(np.repeat(init.pelvis, n_init, 0), np.repeat(init.dirs, n_init, 0))
    full = MotionFrames.concat([held, blend, m])
    if config.keep_translation:
        full = _inside_volume(full, dims, config)
    return full, np.arange(n_init)


def _inside_volume(m: MotionFrames, dims: BodyDims, config: SynthConfig) -> MotionFrames:
    """The motion up to the first frame whose body leaves the capture volume (margin 0.15 m)."""
    p = positions(dims, m)
    lo, hi = np.array(config.volume_min) + 0.15, np.array(config.volume_max) - 0.15
    inside = np.all((p[..., :2] >= lo[:2]) & (p[..., :2] <= hi[:2]), axis=(1, 2))
    if inside.all():
        return m
    stop = int(np.argmin(inside))
    if stop <= config.init_frames:
        raise ValueError("keep_translation: the body leaves the capture volume before the "
                         "motion starts; enlarge volume_min/volume_max")
    log.warning("keep_translation: the body leaves the capture volume at frame %d; "
                "dropping the %d frames from there on", stop, len(m) - stop)
    return m[:stop]


def illumination_gain(config: SynthConfig, frame: int) -> float:
    """The scene's global gain in ``frame`` (``illumination_drift``: a slow sinusoid of that
    relative amplitude and ``drift_period_s``; 1 without drift). Shared by the capture writer
    and the in-memory renderer, so that the tests see the drift the written captures have."""
    return 1.0 + config.illumination_drift * float(np.sin(2 * np.pi * frame / (config.fps * config.drift_period_s)))


def build_scene(config: SynthConfig) -> SynthScene:
    dims, shape = synthetic_body(config.body_height, config.body, np.radians(config.leg_splay_deg))
    motion, init_frames = build_motion(config, dims, shape)
    distortion = None
    if config.distortion_k1:
        distortion = np.array([config.distortion_k1, 0.0, 0.0, 0.0, 0.0])
    height, jitter = config.camera_height, None
    if config.camera_height_spread or config.camera_azimuth_jitter_deg:
        rng = np.random.default_rng([config.seed, 11])
        spread, turn = config.camera_height_spread, np.radians(config.camera_azimuth_jitter_deg)
        height = config.camera_height + rng.uniform(-spread, spread, config.cameras)
        jitter = np.r_[0.0, 0.0, rng.uniform(-turn, turn, config.cameras - 2)]
    rig = ring_rig(config.cameras, tuple(config.size), config.volume_min, config.volume_max,
                   distance=config.camera_distance, height=height,
                   front_half_angle=np.radians(config.front_half_angle_deg), distortion=distortion,
                   layout=config.camera_layout, azimuth_jitter=jitter)
    room = Room(light=tuple(config.light), shadow_strength=config.shadow_strength,
                skin=tuple(config.skin_colour), shirt=tuple(config.shirt_colour),
                trousers=tuple(config.trousers_colour))
    return SynthScene(config, dims, shape, motion, positions(dims, motion), init_frames, rig, room)


class _FrameWriter:
    """Writes frames of one camera as an image folder or an MP4 video; PNGs are encoded and
    written on ``pool`` (OpenCV releases the GIL), while the next frame renders."""

    def __init__(self, folder: Path, cam: str, fmt: str, fps: float, size, pool=None):
        self.fmt, self.count, self.pool, self.pending = fmt, 0, pool, []
        if fmt == "png":
            self.dir = folder / cam
            self.dir.mkdir(parents=True, exist_ok=True)
        else:
            folder.mkdir(parents=True, exist_ok=True)
            self.path = folder / f"{cam}.mp4"
            self.video = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), fps, tuple(size))
            if not self.video.isOpened():
                raise RuntimeError(f"{self.path}: OpenCV cannot open an MP4 writer (mp4v)")

    def write(self, image: np.ndarray) -> None:
        if self.fmt == "png":
            path = self.dir / f"{self.count:06d}.png"
            if self.pool is None:
                write_png(path, image)
            else:
                self.pending.append(self.pool.submit(write_png, path, image))
        else:
            self.video.write(image)
        self.count += 1

    def close(self) -> None:
        for job in self.pending:
            job.result()            # re-raises a failed write
        self.pending.clear()
        if self.fmt != "png":
            self.video.release()


def write_png(path: Path, image: np.ndarray) -> None:
    ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise RuntimeError(f"{path}: PNG encoding failed")
    with open(path, "wb") as fh:   # inside the temporary capture folder: renamed as a whole
        fh.write(buf.tobytes())


def generate_capture(out: str | os.PathLike, config: SynthConfig, overwrite: bool = False,
                     progress: Callable[[int, int], None] | None = None) -> dict:
    """Render ``config`` into the capture folder ``out``; returns a summary dict.

    Summary keys: ``frames``, ``cameras``, ``render_s`` (rendering only), ``total_s``,
    ``bytes`` (size on disk).
    """
    out = Path(out)
    t0 = time.perf_counter()
    with atomic_folder(out, overwrite) as tmp:      # refuses an existing out before any work
        scene = build_scene(config)
        rig, F = scene.rig, len(scene.motion)
        render_s = _write_all(tmp, scene, progress)
    size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    return {"frames": F, "cameras": len(rig), "render_s": render_s,
            "total_s": time.perf_counter() - t0, "bytes": size}


def _write_all(root: Path, scene: SynthScene, progress) -> float:
    config, rig = scene.config, scene.rig
    rig.dump(root / "calibration.toml")
    write_toml(root / "capture.toml", {
        "fps": float(config.fps), "front_cameras": list(rig.names[:2]),
        "volume": {"min": list(config.volume_min), "max": list(config.volume_max),
                   "voxels": config.voxels}},
        header="synthetic capture made by `hullmocap synth` (docs/formats.md, capture.toml)")
    truth = root / "truth"
    truth.mkdir()
    scene.dims.dump(truth / "body.toml")
    write_toml(truth / "synth.toml", config.to_toml_dict(),
               header="every parameter of the synthetic generator (`hullmocap synth --config`)")
    renderer = Renderer(rig, scene.room, config.seed, config.noise_sigma, config.blur_sigma_px)
    with ThreadPoolExecutor(max_workers=2) as pool:
        return _render_all(root, truth, scene, renderer, pool, progress)


def _render_all(root: Path, truth: Path, scene: SynthScene, renderer: Renderer, pool, progress) -> float:
    config, rig = scene.config, scene.rig
    F, C = len(scene.motion), len(rig)
    bg = [_FrameWriter(root / "background", cam, config.format, config.fps, config.size, pool)
          for cam in rig.names]
    for i in range(config.background_frames):
        for writer, image in zip(bg, renderer.render_background(i)):
            writer.write(image)
    for writer in bg:
        writer.close()
    videos = [_FrameWriter(root / "videos", cam, config.format, config.fps, config.size, pool)
              for cam in rig.names]
    masks = [_FrameWriter(truth / "masks", cam, "png", config.fps, config.size, pool) for cam in rig.names]
    shadows = [_FrameWriter(truth / "shadow", cam, "png", config.fps, config.size, pool) for cam in rig.names]
    vis_frac = np.zeros((C, F, len(FEATURE_NAMES)))
    render_s = 0.0
    for f in range(F):
        t = time.perf_counter()
        frames = renderer.render(scene.primitives(f), f, gain=illumination_gain(config, f))
        render_s += time.perf_counter() - t
        for c, cf in enumerate(frames):
            videos[c].write(cf.image)
            masks[c].write(cf.mask.astype(np.uint8) * 255)
            shadows[c].write(cf.shadow.astype(np.uint8) * 255)
            vis_frac[c, f] = cf.visible_fraction
        if progress:
            progress(f + 1, F)
    for w in videos + masks + shadows:
        w.close()
    _write_truth(truth, scene, vis_frac)
    return render_s


def _write_truth(truth: Path, scene: SynthScene, vis_frac: np.ndarray) -> None:
    config, rig = scene.config, scene.rig
    joints = scene.joints[:, :len(JOINT_NAMES)]
    _save_npz(truth / "joints.npz", positions=joints, names=np.array(JOINT_NAMES),
              fps=np.float64(config.fps), init_frames=scene.init_frames.astype(np.int64),
              synth_positions=scene.joints, synth_names=np.array(SYNTH_JOINTS),
              toe_dirs=scene.motion.dirs[:, TOES])
    feat = [JOINT_NAMES.index(n) for n in FEATURE_NAMES]
    xyz = joints[:, feat]
    F = len(xyz)
    uv = rig.project(xyz.reshape(-1, 3)).reshape(len(rig), F, len(FEATURE_NAMES), 2)
    w, h = config.size
    inside = (uv[..., 0] >= -0.5) & (uv[..., 0] < w - 0.5) & (uv[..., 1] >= -0.5) & (uv[..., 1] < h - 0.5)
    visible = inside & (vis_frac >= VISIBLE_FRACTION)
    _save_npz(truth / "features.npz", xyz=xyz, uv=uv, visible=visible, names=np.array(FEATURE_NAMES),
              visible_fraction=vis_frac)


def _save_npz(path: Path, **arrays) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())
