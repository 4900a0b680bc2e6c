"""The capture folder: calibrated cameras, their synchronized videos and empty-scene frames.

A capture folder (the input of every run; ``docs/formats.md``)::

    capture/
      calibration.toml     the cameras (hullmocap.camera.model.Rig); camera order = file order
      videos/<cam>.mp4     or .avi/.mov/.mkv, or an image folder videos/<cam>/000000.png, ...
      background/<cam>.*   frames of the empty scene, same forms as videos/ (or one image)
      capture.toml         optional: CaptureConfig (fps, front cameras, volume, sync offsets)
      body.toml            optional: measured body dimensions (path exposed, not parsed here)
      truth/               synthetic captures only (path exposed)

``<cam>`` is the camera's ``name`` in calibration.toml. :meth:`Capture.open` checks all of it
before any work and reports every problem in one error; frames are then read lazily.

Frame indices. Capture frame ``k`` of camera ``c`` is video frame ``k + offset[c]``
(``[sync] offsets`` in capture.toml, 0 when absent). The capture's frames are those every
camera has: ``k`` in ``[first, stop)`` with ``first = max(0, max_c(-offset[c]))`` and
``stop = min_c(n_frames[c] - offset[c])``. Without offsets (all zero) every camera must have
the same number of frames, so ``k`` is simply the video frame index, from 0.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from hullmocap.camera.model import Rig
from hullmocap.fileio import read_toml, write_toml

from .sources import FrameSource, is_integer, open_source

DEFAULT_VOLUME_MIN = (-1.25, -1.25, 0.0)  # metres, world frame (Z up)
DEFAULT_VOLUME_MAX = (1.25, 1.25, 2.2)
DEFAULT_VOXELS = 64  # voxels along the longest side of the volume
IMAGE_FOLDER_FPS = 30.0  # frame rate of image-folder captures when capture.toml gives none

_TOML_KEYS = {"fps": "fps", "front_cameras": "front_cameras", "volume.min": "volume_min",
              "volume.max": "volume_max", "volume.voxels": "voxels",
              "sync.offsets": "sync_offsets"}  # capture.toml key -> CaptureConfig field


@dataclass(frozen=True)
class CaptureConfig:
    """The capture's settings (capture.toml); every field has a default. Validated on creation.

    Attributes
    ----------
    fps : float or None
        Frames per second; None: the videos' (30 for image folders).
    front_cameras : (str, str) or None
        The pair for initialization and paper-mode tracking; None: the first two cameras.
    volume_min, volume_max : (3,) tuple of float
        Corners of the capture volume, world metres; min < max on each axis.
    voxels : int
        Voxels along the longest side of the volume, >= 2.
    sync_offsets : read-only mapping str -> int
        Capture frame k is video frame ``k + offset`` of that camera; absent cameras: 0.
    """

    fps: float | None = None
    front_cameras: tuple[str, str] | None = None
    volume_min: tuple[float, float, float] = DEFAULT_VOLUME_MIN
    volume_max: tuple[float, float, float] = DEFAULT_VOLUME_MAX
    voxels: int = DEFAULT_VOXELS
    sync_offsets: Mapping[str, int] = field(default_factory=dict)

    def __post_init__(self):
        problems: list[str] = []

        def check(name: str, key: str, ok, convert, expected: str) -> bool:
            value = getattr(self, name)
            if ok(value):
                object.__setattr__(self, name, convert(value))
                return True
            problems.append(f"{key}: expected {expected}, got {value!r}")
            return False

        if self.fps is not None:
            check("fps", "fps", lambda v: _finite(v) and v > 0, float,
                  "a positive number (frames per second)")
        if self.front_cameras is not None:
            check("front_cameras", "front_cameras", lambda v: _seq(v, 2, str) and v[0] != v[1],
                  tuple, "two distinct camera names")
        corners = [check(name, f"volume.{name[7:]}", lambda v: _seq(v, 3, _finite),
                         lambda v: tuple(map(float, v)), "3 finite numbers (metres)")
                   for name in ("volume_min", "volume_max")]
        if all(corners) and not all(a < b for a, b in zip(self.volume_min, self.volume_max)):
            problems.append(f"volume: expected min < max on each axis, got min "
                            f"{list(self.volume_min)} and max {list(self.volume_max)}")
        check("voxels", "volume.voxels", lambda v: is_integer(v) and v >= 2, int, "an integer >= 2")
        check("sync_offsets", "sync.offsets", lambda v: isinstance(v, Mapping) and all(
              isinstance(k, str) and is_integer(n) for k, n in v.items()),
              lambda v: MappingProxyType({k: int(n) for k, n in v.items()}),
              "a table of integer frame offsets (camera = frames)")
        if problems:
            raise ValueError("; ".join(problems))

    @classmethod
    def load(cls, path: str | os.PathLike,
             camera_names: Sequence[str] | None = None) -> "CaptureConfig":
        """Read capture.toml; with ``camera_names``, also check the camera names it uses.

        Unknown keys: UserWarning naming file and key, then ignored. Raises FileNotFoundError /
        ValueError naming the file and every offending key."""
        return cls.from_dict(read_toml(path), source=str(path), camera_names=camera_names)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "capture.toml",
                  camera_names: Sequence[str] | None = None) -> "CaptureConfig":
        """Build from the TOML structure (see :meth:`load`); ``source`` names it in messages."""
        problems: list[str] = []
        kwargs: dict[str, Any] = {}  # CaptureConfig field -> value
        tables = {key.split(".")[0] for key in _TOML_KEYS if "." in key}
        for key, value in data.items():
            if key in tables and not isinstance(value, Mapping):
                problems.append(f"{key}: expected a table, got {value!r}")
                continue
            items = [(f"{key}.{k}", v) for k, v in value.items()] if key in tables else \
                [(key, value)]
            for k, v in items:
                if k in _TOML_KEYS:
                    kwargs[_TOML_KEYS[k]] = v
                else:
                    warnings.warn(f"{source}: unknown key '{k}' ignored", stacklevel=3)
        try:
            config = cls(**kwargs)
            problems += [] if camera_names is None else config.camera_problems(camera_names)
        except ValueError as exc:
            problems.append(str(exc))
        if problems:
            raise ValueError(f"{source}: " + "; ".join(problems))
        return config

    def camera_problems(self, camera_names: Sequence[str]) -> list[str]:
        """Messages for camera names (front cameras, offsets) not among ``camera_names``."""
        known, out = list(camera_names), []
        if self.front_cameras is not None and not set(self.front_cameras) <= set(known):
            out.append(f"front_cameras: expected names of calibrated cameras {known}, "
                       f"got {list(self.front_cameras)}")
        unknown = [k for k in self.sync_offsets if k not in known]
        if unknown:
            out.append(f"sync.offsets: unknown cameras {unknown}; calibrated cameras: {known}")
        return out

    def to_dict(self) -> dict[str, Any]:
        """The TOML structure of :meth:`load` (None fields left out)."""
        out: dict[str, Any] = {}
        for key, name in _TOML_KEYS.items():
            if (v := getattr(self, name)) is not None:
                table, _, sub = key.rpartition(".")
                (out.setdefault(table, {}) if table else out)[sub] = \
                    dict(v) if isinstance(v, Mapping) else list(v) if isinstance(v, tuple) else v
        return out

    def dump(self, path: str | os.PathLike) -> None:
        """Write capture.toml (atomically)."""
        write_toml(path, self.to_dict(), header="hullmocap capture settings (docs/formats.md)")


class Capture:
    """An opened, validated capture folder; get one from :meth:`Capture.open`.

    Attributes: ``path``; ``rig`` (its camera order is that of every per-camera tuple);
    ``config`` (CaptureConfig); ``camera_names``; ``fps`` (capture.toml's, else the videos',
    else 30.0); ``front_cameras`` (capture.toml's, else the first two cameras); ``offsets``
    (per camera: video frame = capture frame + offset); ``frame_range`` ``(first, stop)`` of
    the capture frame indices k and ``n_frames``; ``body_path``, ``truth_path`` (None unless
    ``body.toml`` / ``truth/`` exist).
    """

    def __init__(self, path: Path, rig: Rig, config: CaptureConfig,
                 videos: dict[str, FrameSource], backgrounds: dict[str, FrameSource]):
        self.path, self.rig, self.config = path, rig, config
        self.camera_names = tuple(c.name for c in rig.cameras)
        self._videos, self._backgrounds = videos, backgrounds
        self.offsets = {c: config.sync_offsets.get(c, 0) for c in self.camera_names}
        self.frame_range = _overlap({c: v.n_frames for c, v in videos.items()}, self.offsets)
        self.n_frames = self.frame_range[1] - self.frame_range[0]
        self.front_cameras = config.front_cameras or tuple(self.camera_names[:2])
        rates = {c: v.fps for c, v in videos.items() if v.fps is not None}
        if len({round(r, 3) for r in rates.values()}) > 1 and config.fps is None:
            warnings.warn(f"{path}: the videos' frame rates differ: {rates}; using "
                          f"{next(iter(rates.values()))}", stacklevel=3)
        self.fps = config.fps or next(iter(rates.values()), IMAGE_FOLDER_FPS)
        self.body_path = path / "body.toml" if (path / "body.toml").is_file() else None
        self.truth_path = path / "truth" if (path / "truth").is_dir() else None

    @classmethod
    def open(cls, path: str | os.PathLike, config: CaptureConfig | None = None) -> "Capture":
        """Open and validate a capture folder; ``config`` replaces capture.toml if given.

        Raises FileNotFoundError when the folder or calibration.toml is missing or the only
        problems are missing videos / backgrounds, else ValueError (a file that will not decode,
        a frame size unlike the calibration's, differing frame counts, bad capture.toml); the
        message lists every problem, naming camera, file, expected and received values."""
        path = Path(path)
        if not path.is_dir():
            raise FileNotFoundError(f"{path}: no such capture folder")
        if not (path / "calibration.toml").is_file():
            raise FileNotFoundError(f"{path}: no calibration.toml (the cameras) in the capture")
        rig = Rig.load(path / "calibration.toml")
        names = list(rig.names)
        problems, missing = [], []
        if config is None and (path / "capture.toml").is_file():
            try:
                config = CaptureConfig.load(path / "capture.toml", camera_names=names)
            except ValueError as exc:
                problems.append(str(exc))
        elif config is not None:
            problems += [f"config: {p}" for p in config.camera_problems(names)]
        offsets_known, config = not problems, config or CaptureConfig()
        sources: dict[str, dict[str, FrameSource]] = {"videos": {}, "background": {}}
        for folder, opened in sources.items():
            for cam in rig.cameras:
                try:
                    src = opened[cam.name] = open_source(path / folder / cam.name)
                except FileNotFoundError as exc:
                    missing.append(f"camera {cam.name}: {exc}{_holds(path / folder)}")
                    continue
                except ValueError as exc:
                    problems.append(f"camera {cam.name}: {exc}")
                    continue
                if tuple(src.size) != tuple(int(s) for s in cam.size):
                    problems.append(
                        f"camera {cam.name}: {src.path}: frame size {src.size[0]}x{src.size[1]}"
                        f", expected {cam.size[0]}x{cam.size[1]} as in calibration.toml")
        videos = sources["videos"]
        if offsets_known and len(videos) == len(names):
            counts = {c: videos[c].n_frames for c in names}
            offsets = {c: config.sync_offsets.get(c, 0) for c in names}
            first, stop = _overlap(counts, offsets)
            listing = ", ".join(f"{c}: {n}" for c, n in counts.items())
            if not any(offsets.values()) and len(set(counts.values())) > 1:
                problems.append(f"the cameras' frame counts differ ({listing} frames) and "
                                "capture.toml gives no [sync] offsets")
            elif stop <= first:
                problems.append(f"no frame common to all cameras: counts {listing}, offsets "
                                f"{offsets} give capture frames [{first}, {stop})")
        if problems or missing:
            raise_problems(path, problems, missing, sources)
        return cls(path, rig, config, videos, sources["background"])

    def frames(self, start: int | None = None, stop: int | None = None
               ) -> Iterator[tuple[int, tuple[np.ndarray, ...]]]:
        """Generator of ``(k, images)`` for capture frames k in ``[start, stop)`` (default: all):
        ``images`` holds one ``(H, W, 3)`` uint8 BGR frame per camera, in rig order, read in
        lockstep from one sequential reader per camera."""
        first, last = self.frame_range
        start, stop = first if start is None else start, last if stop is None else stop
        if not (is_integer(start) and is_integer(stop) and first <= start <= stop <= last):
            raise ValueError(f"{self.path}: frames [{start}, {stop}) not in [{first}, {last})")
        return self._frames(int(start), int(stop))

    def _frames(self, start: int, stop: int):
        readers = [self._videos[c].iter_frames(start + self.offsets[c], stop + self.offsets[c])
                   for c in self.camera_names]
        try:
            yield from zip(range(start, stop), zip(*readers))  # range first: no read past stop
        finally:
            for r in readers:
                r.close()

    def frame(self, k: int) -> tuple[np.ndarray, ...]:
        """Capture frame ``k`` (random access): one ``(H, W, 3)`` uint8 image per camera."""
        first, stop = self.frame_range
        if not is_integer(k) or not first <= k < stop:
            raise ValueError(f"{self.path}: frame {k!r} not in the frame range [{first}, {stop})")
        return tuple(self._videos[c].read(int(k) + self.offsets[c]) for c in self.camera_names)

    def video_source(self, cam: str | int) -> FrameSource:
        """Camera ``cam``'s (name or index) video or image folder; video frame indices."""
        return self._videos[self._name(cam)]

    def background_source(self, cam: str | int) -> FrameSource:
        """The background source of camera ``cam`` (name or index)."""
        return self._backgrounds[self._name(cam)]

    def background(self, cam: str | int) -> Iterator[np.ndarray]:
        """Generator of camera ``cam``'s empty-scene frames, ``(H, W, 3)`` uint8 BGR."""
        return self.background_source(cam).iter_frames()

    def background_frames(self, cam: str | int, max_frames: int | None = None) -> np.ndarray:
        """Camera ``cam``'s background frames, ``(N, H, W, 3)`` uint8; ``max_frames`` (None:
        all) picks that many evenly spread over the background, first and last included."""
        src = self.background_source(cam)
        if max_frames is not None and (not is_integer(max_frames) or max_frames < 1):
            raise ValueError(f"max_frames: expected a positive integer, got {max_frames!r}")
        n = src.n_frames if max_frames is None else min(src.n_frames, int(max_frames))
        keep = set(np.round(np.linspace(0, src.n_frames - 1, n)).astype(int).tolist())
        return np.stack([img for i, img in enumerate(src.iter_frames(0, max(keep) + 1))
                         if i in keep])

    def _name(self, cam: str | int) -> str:
        try:
            return self.rig[cam].name
        except (KeyError, IndexError, TypeError):
            raise ValueError(f"camera: expected a name or index of {list(self.camera_names)}, "
                             f"got {cam!r}") from None

    def close(self) -> None:
        """Release the open readers (the capture stays usable)."""
        for src in (*self._videos.values(), *self._backgrounds.values()):
            src.close()

    def __enter__(self) -> "Capture":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Capture('{self.path}', {list(self.camera_names)}, frames {self.frame_range})"


def raise_problems(path: Path, problems: list[str], missing: list[str],
                   sources: dict[str, dict[str, FrameSource]]) -> None:
    """Close the ``sources`` opened so far and raise one error listing every problem of the
    folder ``path``: ValueError, or FileNotFoundError when only files are ``missing``."""
    for src in (s for d in sources.values() for s in d.values()):
        src.close()
    lines = problems + missing
    text = lines[0] if len(lines) == 1 else f"{len(lines)} problems:\n" + "\n".join(
        f"  - {p}" for p in lines)
    raise (ValueError if problems else FileNotFoundError)(f"{path}: {text}")


def _overlap(counts: Mapping[str, int], offsets: Mapping[str, int]) -> tuple[int, int]:
    first = max(0, max(-offsets[c] for c in counts))
    return first, min(n - offsets[c] for c, n in counts.items())


def _holds(folder: Path) -> str:  # what the folder holds, for a misnamed video
    if not folder.is_dir():
        return f" (there is no folder {folder})"
    names = sorted(p.name for p in folder.iterdir() if not p.name.startswith("."))
    return f" ({folder} holds: {', '.join(names[:12]) or 'nothing'}{' ...' * (len(names) > 12)})"


def _seq(v: Any, n: int, kind) -> bool:
    ok = isinstance(v, (Sequence, np.ndarray)) and not isinstance(v, str) and len(v) == n
    return ok and all(isinstance(x, kind) if isinstance(kind, type) else kind(x) for x in v)


def _finite(x: Any) -> bool:
    return is_integer(x) or isinstance(x, (float, np.floating)) and math.isfinite(x)

