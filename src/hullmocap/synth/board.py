"""Synthetic calibration captures: a planar checkerboard moving through the capture volume,
seen by the ring rig in the synthetic room, with the true rig and board poses.

The board (``corners`` = inner corners COLS x ROWS, OpenCV's checkerboard convention; squares of
``square`` metres; a white ``margin`` around the outer squares; a plain grey back) is drawn into
each camera's room background (:class:`~hullmocap.synth.scene.Background`) by intersecting every
pixel's ray (``Background.rays``, lens distortion included) with the board plane. Each pixel is
the average of ``supersample`` x ``supersample`` samples spread over its square footprint, from
the local affine map pixel -> board plane (finite differences of the pixel-centre
intersections), so that corners and edges are area-sampled and land where the geometry puts
them to a small fraction of a pixel. The frame then goes through the same optics and sensor
as the other synthetic frames (``Renderer``: lens blur, Gaussian noise, 8-bit).

Board frame (as OpenCV's ``object_points``): corner ``j * COLS + i`` at ``(i * square,
j * square, 0)``; x along the rows of corners, y down the columns, z = x cross y points *into*
the board, away from the printed side. The square touching corner 0 diagonally on the outside
(the top-left square) is black.

Poses: each frame the board faces the bisector of two cameras that are neighbours around the
ring (cycling over the pairs, cam0 and cam1 first), from a random position in the volume, with
random tilt and roll, so that every pair of neighbouring cameras sees it at once and the camera
graph is a ring. In the first ``floor_frames`` frames it lies flat on the floor, printed side
up, ``floor_distance`` from the volume's axis toward a pair of cameras and upright as they see
it: those frames define the world of a calibration (``hullmocap.calibrate.rig``, ``floor_frame``):
the floor plane, and from frame 0 the origin (its corner 0) and the x axis.

:func:`render_board_capture` renders into memory (tests); :func:`generate_board_capture` writes::

    OUT/videos/<cam>/000000.png ...       one image folder per camera (``calibrate rig OUT/videos``)
    OUT/truth/calibration.toml             the true rig, in the generator's world (ring centred
                                           on the origin, Z up, floor z = 0)
    OUT/truth/board.npz                    world_from_board (F, 4, 4), uv (C, F, N, 2) true
                                           corners, in_view (C, F) bool, object_points (N, 3),
                                           floor_frames (K,), names (C,)
    OUT/truth/board_synth.toml             every parameter (BoardSynthConfig)
"""

from __future__ import annotations

import io
import os
from dataclasses import asdict, dataclass, fields

import numpy as np

from hullmocap.camera.model import Rig
from hullmocap.fileio import atomic_folder, atomic_write_bytes, read_toml, write_toml

from .cameras import ring_rig
from .config import check_field_type
from .generate import write_png
from .render import AMBIENT, DIFFUSE, Renderer
from .scene import Background, Room

WHITE, BLACK, BACK = 225.0, 28.0, 110.0   # albedo of the paper, the ink and the board's back
IN_VIEW_ANGLE_DEG = 80.0                  # BoardCapture.in_view: the board faces the camera


@dataclass(frozen=True)
class BoardSynthConfig:
    """Every parameter of a synthetic board capture, with its default (metres, pixels)."""

    cameras: int = 4                    # ring cameras (synth/cameras.py)
    size: tuple[int, int] = (320, 240)  # width, height in pixels
    seed: int = 0                       # poses, textures and noise
    frames: int = 24                    # board poses, the floor frames included
    corners: tuple[int, int] = (8, 5)   # inner corners COLS x ROWS (COLS + ROWS odd: no 180-degree ambiguity)
    square: float = 0.12                # metres
    margin: float = 0.06                # white border beyond the outer squares, metres
    floor_frames: int = 4               # the first frames: the board lies on the floor (0: never)
    floor_distance: float = 0.8         # metres from the volume's axis to a floor board's centre
    max_view_angle_deg: float = 55.0    # poses face two cameras within this angle of the normal
    tilt_deg: float = 20.0              # random tilt of the facing direction (up to)
    roll_deg: float = 25.0              # random in-plane rotation (up to)
    height_range: tuple[float, float] = (0.6, 1.8)  # board centre height, metres
    camera_distance: float = 4.5        # as SynthConfig
    camera_height: float = 2.2          # higher than SynthConfig's 1.6, to see the floor boards
    front_half_angle_deg: float = 30.0
    distortion_k1: float = 0.0
    volume_min: tuple[float, float, float] = (-1.0, -1.0, 0.0)
    volume_max: tuple[float, float, float] = (1.0, 1.0, 2.1)
    noise_sigma: float = 2.0            # grey levels
    blur_sigma_px: float = 0.6          # lens blur before the noise
    supersample: int = 4                # samples per pixel side on the board

    def __post_init__(self):
        for f in fields(self):
            check_field_type(f.name, f.type, getattr(self, f.name))

        def need(ok, key, expected):
            if not ok:
                raise ValueError(f"board synth {key}: expected {expected}, got {getattr(self, key)!r}")
        need(self.cameras >= 2, "cameras", "an integer >= 2")
        need(all(v >= 16 for v in self.size), "size", "two integers >= 16 (width, height)")
        need(self.frames >= 1, "frames", "an integer >= 1")
        need(all(v >= 2 for v in self.corners), "corners", "two integers >= 2 (inner corners)")
        need(self.square > 0, "square", "a positive number of metres")
        need(self.margin >= 0, "margin", "a number of metres >= 0")
        need(0 <= self.floor_frames <= self.frames, "floor_frames", f"an integer in [0, frames={self.frames}]")
        need(0 < self.max_view_angle_deg < 85, "max_view_angle_deg", "degrees in (0, 85)")
        need(0 <= self.height_range[0] < self.height_range[1], "height_range", "0 <= low < high")
        need(self.noise_sigma >= 0, "noise_sigma", "a number >= 0")
        need(0 <= self.blur_sigma_px <= 5, "blur_sigma_px", "pixels in [0, 5]")
        need(1 <= self.supersample <= 16, "supersample", "an integer in [1, 16]")
        need(self.camera_distance > 0 and self.camera_height > 0, "camera_distance",
             "positive camera_distance and camera_height")

    @property
    def board(self) -> str:
        """The board string, ``checkerboard:COLSxROWS:SQUARE_M``."""
        return f"checkerboard:{self.corners[0]}x{self.corners[1]}:{self.square:g}"

    @property
    def object_points(self) -> np.ndarray:
        """(N, 3) inner corners in the board frame, metres, row by row (OpenCV's order)."""
        return board_object_points(self.corners, self.square)

    def rig(self) -> Rig:
        """The true ring rig."""
        distortion = None
        if self.distortion_k1:
            distortion = np.array([self.distortion_k1, 0.0, 0.0, 0.0, 0.0])
        return ring_rig(self.cameras, tuple(self.size), self.volume_min, self.volume_max,
                        distance=self.camera_distance, height=self.camera_height,
                        front_half_angle=np.radians(self.front_half_angle_deg),
                        distortion=distortion, layout="ring")   # the board faces neighbouring pairs

    def to_toml_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def load(cls, path: str | os.PathLike) -> "BoardSynthConfig":
        """The configuration in a ``board_synth.toml`` (as :func:`generate_board_capture` writes
        it); unknown keys and bad values raise ValueError naming the file."""
        data = read_toml(path)
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"{path}: unknown keys {unknown} (not a board_synth.toml?)")
        try:
            return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path}: {exc}") from None


def board_object_points(corners: tuple[int, int], square: float) -> np.ndarray:
    """(COLS * ROWS, 3) inner-corner positions ``(i * square, j * square, 0)``, index j * COLS + i."""
    cols, rows = corners
    j, i = np.mgrid[0:rows, 0:cols]
    return np.column_stack([i.ravel() * square, j.ravel() * square, np.zeros(cols * rows)])


@dataclass
class BoardCapture:
    """A rendered board capture in memory.

    ``images[c][f]``: (H, W, 3) uint8 BGR of camera ``c`` in frame ``f``; ``rig``: the true rig;
    ``world_from_board``: (F, 4, 4); ``uv``: (C, F, N, 2) true corner pixels (NaN behind a
    camera); ``in_view``: (C, F) bool, every inner corner is inside the image and the printed
    side faces the camera at under ``IN_VIEW_ANGLE_DEG`` from its normal (geometry, not a
    promise that a detector finds it); ``floor_frames``: the frames with the board on the
    floor (the first defines the origin).
    """

    config: BoardSynthConfig
    rig: Rig
    object_points: np.ndarray
    world_from_board: np.ndarray
    uv: np.ndarray
    in_view: np.ndarray
    floor_frames: tuple[int, ...]
    images: list[list[np.ndarray]]


def board_poses(config: BoardSynthConfig, rig: Rig) -> np.ndarray:
    """(F, 4, 4) world_from_board of every frame (see the module docstring)."""
    rng = np.random.default_rng([config.seed, 11])
    cols, rows = config.corners
    centre_b = np.array([(cols - 1) * config.square / 2, (rows - 1) * config.square / 2, 0.0])
    centres = rig.centers
    pairs = neighbour_pairs(rig)
    lo = np.array(config.volume_min) + 0.3
    hi = np.array(config.volume_max) - 0.3
    axis = (np.array(config.volume_min) + np.array(config.volume_max)) / 2
    up = np.array([0.0, 0.0, 1.0])
    max_angle = np.radians(config.max_view_angle_deg)
    out = np.zeros((config.frames, 4, 4))
    for f in range(config.frames):
        T = np.eye(4)
        a, b = pairs[f % len(pairs)]
        if f < config.floor_frames:
            # on the floor toward the pair, printed side up, upright as the pair sees it
            toward = centres[[a, b]].mean(axis=0)[:2] - axis[:2]
            toward /= np.linalg.norm(toward)
            y = np.r_[toward, 0.0]
            z = -up
            R = np.column_stack([np.cross(y, z), y, z])
            T[:3, :3] = R
            T[:3, 3] = np.r_[axis[:2] + config.floor_distance * toward, 0.0] - R @ centre_b
            out[f] = T
            continue
        for _ in range(200):
            c = np.r_[rng.uniform(lo[:2], hi[:2]), rng.uniform(*config.height_range)]
            to = centres[[a, b]] - c
            to /= np.linalg.norm(to, axis=1, keepdims=True)
            n = to.sum(axis=0)
            n /= np.linalg.norm(n)
            n = _tilt(n, rng, np.radians(config.tilt_deg))
            if np.all(np.arccos(np.clip(to @ n, -1, 1)) < max_angle):
                break
        z = -n                                         # into the board
        y = -(up - (up @ z) * z)
        y /= np.linalg.norm(y)
        x = np.cross(y, z)
        roll = rng.uniform(-1, 1) * np.radians(config.roll_deg)
        cr, sr = np.cos(roll), np.sin(roll)
        x, y = cr * x + sr * y, -sr * x + cr * y
        R = np.column_stack([x, y, z])
        T[:3, :3] = R
        T[:3, 3] = c - R @ centre_b
        out[f] = T
    return out


def neighbour_pairs(rig: Rig) -> list[tuple[int, int]]:
    """Pairs of cameras that are neighbours by azimuth around the vertical axis through the
    origin, starting with camera 0 and the next one counter-clockwise (cam0, cam1 on the ring)."""
    c = rig.centers
    order = list(np.argsort(np.arctan2(c[:, 1], c[:, 0])))
    k = order.index(0)
    order = order[k:] + order[:k]
    pairs = [(int(order[i]), int(order[(i + 1) % len(order)])) for i in range(len(order))]
    return pairs[:1] if len(order) == 2 else pairs


def _tilt(n: np.ndarray, rng: np.random.Generator, max_angle: float) -> np.ndarray:
    """``n`` turned by a random angle up to ``max_angle`` about a random perpendicular axis."""
    axis = np.cross(n, rng.normal(size=3))
    axis /= np.linalg.norm(axis)
    ang = rng.uniform(0, max_angle)
    return (n * np.cos(ang) + np.cross(axis, n) * np.sin(ang)
            + axis * (axis @ n) * (1 - np.cos(ang)))


def render_board(camera, background: Background, world_from_board: np.ndarray,
                 config: BoardSynthConfig, light: np.ndarray) -> np.ndarray:
    """The room background of ``camera`` with the board drawn in: (H, W, 3) float32 BGR in
    [0, 255], before optics and noise. Only the pixels inside the board's image window are
    ray-cast (the window is found from points along the board's outline, so lens distortion
    bending the outline is covered)."""
    img = background.image.copy()
    s, m = config.square, config.margin
    cols, rows = config.corners
    x0, x1 = -s - m, cols * s + m
    y0, y1 = -s - m, rows * s + m
    window = _board_window(camera, world_from_board, (x0, x1, y0, y1))
    if window is None:
        return img
    u0, u1, v0, v1 = window
    rays = background.rays[v0:v1, u0:u1]
    o = camera.center
    R, p0 = world_from_board[:3, :3], world_from_board[:3, 3]
    nz = R[:, 2]
    denom = rays @ nz
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((p0 - o) @ nz) / denom
        q = o + t[..., None] * rays
    b = ((q - p0) @ R)[..., :2]                                  # (h, w, 2) board x, y
    if b.shape[0] < 2 or b.shape[1] < 2:
        return img
    Ju = np.gradient(b, axis=1)                                  # d(board xy)/du
    Jv = np.gradient(b, axis=0)
    foot = np.abs(Ju).sum(-1) + np.abs(Jv).sum(-1)              # footprint size on the board
    foot = np.where(np.isfinite(foot), foot, np.inf)
    near = ((t > 0) & np.isfinite(b).all(-1) & (foot < 4 * s)
            & (b[..., 0] > x0 - foot) & (b[..., 0] < x1 + foot)
            & (b[..., 1] > y0 - foot) & (b[..., 1] < y1 + foot))
    if not near.any():
        return img
    n_s = config.supersample
    off = (np.arange(n_s) + 0.5) / n_s - 0.5
    du, dv = (a.ravel() for a in np.meshgrid(off, off))
    bs = (b[near][:, None, :] + du[None, :, None] * Ju[near][:, None, :]
          + dv[None, :, None] * Jv[near][:, None, :])           # (P, S, 2)
    bx, by = bs[..., 0], bs[..., 1]
    inside = (bx >= x0) & (bx < x1) & (by >= y0) & (by < y1)
    squares = (bx >= -s) & (bx < cols * s) & (by >= -s) & (by < rows * s)
    black = squares & ((np.floor(bx / s) + np.floor(by / s)) % 2 == 0)
    cover = inside.mean(axis=1)
    ink = np.where(black, BLACK, WHITE)
    refl = np.where(inside, ink, 0.0).sum(axis=1) / np.maximum(inside.sum(axis=1), 1)
    front = denom[near] > 0
    refl = np.where(front, refl, BACK)
    normal = np.where(front[:, None], -nz, nz)                  # the surface the camera sees
    shade = AMBIENT + DIFFUSE * np.clip(normal @ light, 0.0, None)
    colour = (refl * shade)[:, None]
    sub = img[v0:v1, u0:u1]
    sub[near] = (1 - cover[:, None]) * sub[near] + cover[:, None] * colour
    return img


def _board_window(camera, world_from_board: np.ndarray, rect) -> tuple[int, int, int, int] | None:
    """Pixel window (u0, u1, v0, v1) holding the board rectangle ``rect`` = (x0, x1, y0, y1)
    (board metres), the whole image when part of it is behind the camera, None when it is
    outside the image."""
    x0, x1, y0, y1 = rect
    w, h = camera.size
    e = np.linspace(0.0, 1.0, 17)
    outline = np.concatenate([np.column_stack([x0 + e * (x1 - x0), np.full(17, y)]) for y in (y0, y1)]
                             + [np.column_stack([np.full(17, x), y0 + e * (y1 - y0)]) for x in (x0, x1)])
    X = np.column_stack([outline, np.zeros(len(outline))]) @ world_from_board[:3, :3].T + world_from_board[:3, 3]
    if np.any(camera.to_camera(X)[:, 2] <= 0.05):
        return 0, w, 0, h
    uv = camera.project(X)
    if not np.isfinite(uv).all():
        return 0, w, 0, h
    u0, v0 = np.floor(uv.min(axis=0)).astype(int) - 3
    u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + 4
    u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, w), min(v1, h)
    if u0 >= u1 or v0 >= v1:
        return None
    return int(u0), int(u1), int(v0), int(v1)


def render_board_capture(config: BoardSynthConfig = BoardSynthConfig(),
                         progress=None) -> BoardCapture:
    """Render every frame of ``config`` for every camera into memory (see :class:`BoardCapture`).
    ``progress(done, total)``, if given, is called after each frame."""
    rig = config.rig()
    room = Room()
    renderer = Renderer(rig, room, config.seed, config.noise_sigma, config.blur_sigma_px)
    poses = board_poses(config, rig)
    obj = config.object_points
    F, C = config.frames, len(rig)
    uv = np.full((C, F, len(obj), 2), np.nan)
    in_view = np.zeros((C, F), bool)
    images: list[list[np.ndarray]] = [[] for _ in range(C)]
    max_angle = np.radians(IN_VIEW_ANGLE_DEG)
    for f in range(F):
        T = poses[f]
        X = obj @ T[:3, :3].T + T[:3, 3]
        for c, (cam, bg) in enumerate(zip(rig, renderer.backgrounds)):
            img = render_board(cam, bg, T, config, room.light_dir)
            images[c].append(renderer.sensor(img, 1.0, f, c, True))
            p = cam.project(X)
            uv[c, f] = p
            w, h = cam.size
            to_cam = cam.center - X.mean(axis=0)
            cosang = (-T[:3, 2]) @ to_cam / np.linalg.norm(to_cam)
            in_view[c, f] = bool(np.isfinite(p).all() and (p >= 1).all()
                                 and (p[:, 0] <= w - 2).all() and (p[:, 1] <= h - 2).all()
                                 and cosang > np.cos(max_angle))
        if progress is not None:
            progress(f + 1, F)
    floors = tuple(range(config.floor_frames))
    return BoardCapture(config, rig, obj, poses, uv, in_view, floors, images)


def generate_board_capture(out: str | os.PathLike, config: BoardSynthConfig = BoardSynthConfig(),
                           overwrite: bool = False, progress=None) -> BoardCapture:
    """Render ``config`` and write it to the folder ``out`` (layout in the module docstring).

    Built under a temporary name beside ``out`` and renamed into place when complete; an
    existing ``out`` is replaced only with ``overwrite=True``. ``progress(done, total)`` is
    called after each rendered frame. Returns the capture.
    """
    with atomic_folder(out, overwrite) as tmp:      # refuses an existing out before any work
        cap = render_board_capture(config, progress)
        for name, frames in zip(cap.rig.names, cap.images):
            folder = tmp / "videos" / name
            folder.mkdir(parents=True)
            for f, image in enumerate(frames):
                write_png(folder / f"{f:06d}.png", image)
        truth = tmp / "truth"
        cap.rig.dump(truth / "calibration.toml")
        buf = io.BytesIO()
        np.savez_compressed(buf, world_from_board=cap.world_from_board, uv=cap.uv,
                            in_view=cap.in_view, object_points=cap.object_points,
                            floor_frames=np.array(cap.floor_frames, dtype=np.int64),
                            names=np.array(cap.rig.names))
        atomic_write_bytes(truth / "board.npz", buf.getvalue())
        write_toml(truth / "board_synth.toml", config.to_toml_dict(),
                   header=f"synthetic board capture (hullmocap.synth.board); board {config.board}")
    return cap
