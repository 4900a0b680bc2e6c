"""Every parameter of the synthetic generator, with its default, in one place.

Written to ``truth/synth.toml`` so that a capture can be regenerated exactly
(``hullmocap synth OUT --config truth/synth.toml``).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field, fields

from hullmocap.fileio import check_format_version, read_toml

#: 2: with ``clavicles``, default "rest"; a version-1 file without it means "file" (docs/synth.md)
SYNTH_FORMAT_VERSION = 2


@dataclass(frozen=True)
class SynthConfig:
    motion: str = "wave"               # built-in motion name, or a path to a .bvh file
    frames: int = 90                   # frames in the capture (BVH: at most what the clip holds)
    fps: float = 30.0                  # frames per second
    seed: int = 0                      # fixes textures and noise: same seed, same bytes
    cameras: int = 4                   # ring cameras; cam0 and cam1 are the front pair
    size: tuple[int, int] = (320, 240)  # width, height in pixels
    format: str = "png"                # "png" (image folders) or "mp4" (videos)
    init_frames: int = 10              # frames held in the initialization pose at the start
    blend_frames: int = 15             # BVH: frames blending the init pose into the clip
    keep_translation: bool = False     # BVH: keep the root's horizontal path (else treadmill)
    joint_map: dict = field(default_factory=dict)  # BVH: keypoint -> joint name overrides
    bvh_up_axis: str = "y"             # BVH: the file's up axis, "y" (the convention) or "z"
    spine: str = "rigid"               # BVH: "rigid" (one straight bone, pelvis to neck) or
    #                                    "bent" (bends at the chest as the file's spine does)
    clavicles: str = "rest"            # BVH: "rest" (the clavicles' motion from the file's rest
    #                                    pose) or "file" (the file's neck-to-shoulder directions)
    body_height: float = 1.74          # metres, floor to the top of the head
    body: dict = field(default_factory=dict)  # body.toml tables giving the proportions (then
    #                                           body_height is ignored: the geometry decides)
    leg_splay_deg: float = 6.0         # init pose: each leg's angle from the vertical
    camera_distance: float = 4.5       # metres from the volume's vertical axis
    camera_height: float = 1.6         # metres above the floor
    front_half_angle_deg: float = 30.0  # front pair at 90 deg -+ this azimuth
    camera_layout: str = "axes"        # the other cameras: "axes" (viewing axes spread) or
    #                                    "ring" (evenly spread azimuths; docs/synth.md)
    distortion_k1: float = 0.0         # radial distortion of every camera (e.g. -0.1 barrel)
    noise_sigma: float = 2.0           # sensor noise, grey levels (0-255)
    blur_sigma_px: float = 0.6         # lens blur (Gaussian sigma, pixels) before the noise
    illumination_drift: float = 0.0    # relative amplitude of a slow global gain change
    drift_period_s: float = 8.0        # seconds per illumination cycle
    background_frames: int = 20        # frames of the empty scene per camera
    volume_min: tuple[float, float, float] = (-1.0, -1.0, 0.0)  # capture volume, metres
    volume_max: tuple[float, float, float] = (1.0, 1.0, 2.1)
    voxels: int = 64                   # voxels along the longest side, for capture.toml
    shadow_strength: float = 0.45      # darkening of fully shadowed floor
    light: tuple[float, float, float] = (0.35, -0.45, 0.82)  # direction toward the light
    skin_colour: tuple[float, float, float] = (105.0, 140.0, 205.0)   # BGR 0-255, full light
    shirt_colour: tuple[float, float, float] = (70.0, 150.0, 45.0)
    trousers_colour: tuple[float, float, float] = (135.0, 60.0, 45.0)
    camera_height_spread: float = 0.0  # metres: each camera's height camera_height +- up to this
    camera_azimuth_jitter_deg: float = 0.0  # degrees: the cameras after the front pair moved
    #                                   round the ring by up to this (both drawn from the seed)

    def __post_init__(self):
        for f in fields(self):
            check_field_type(f.name, f.type, getattr(self, f.name))

        def need(ok, key, expected):
            if not ok:
                raise ValueError(f"synth {key}: expected {expected}, got {getattr(self, key)!r}")
        need(isinstance(self.frames, int) and self.frames >= 1, "frames", "an integer >= 1")
        need(self.fps > 0, "fps", "a positive number")
        need(self.camera_layout in ("axes", "ring"), "camera_layout", '"axes" or "ring"')
        need(self.seed >= 0, "seed", "an integer >= 0")
        need(isinstance(self.cameras, int) and self.cameras >= 2, "cameras", "an integer >= 2")
        need(len(self.size) == 2 and all(isinstance(v, int) and v >= 16 for v in self.size),
             "size", "two integers >= 16 (width, height)")
        need(self.format in ("png", "mp4"), "format", "'png' or 'mp4'")
        need(isinstance(self.init_frames, int) and 1 <= self.init_frames <= self.frames,
             "init_frames", f"an integer in [1, frames={self.frames}]")
        need(isinstance(self.blend_frames, int) and self.blend_frames >= 0, "blend_frames", "an integer >= 0")
        need(0.5 < self.body_height < 2.6, "body_height", "metres between 0.5 and 2.6")
        need(self.noise_sigma >= 0, "noise_sigma", "a number >= 0")
        need(0 <= self.blur_sigma_px <= 5, "blur_sigma_px", "pixels in [0, 5]")
        need(0 <= self.illumination_drift < 0.5, "illumination_drift", "a number in [0, 0.5)")
        need(isinstance(self.background_frames, int) and self.background_frames >= 1,
             "background_frames", "an integer >= 1")
        need(all(a < b for a, b in zip(self.volume_min, self.volume_max)), "volume_max",
             f"larger than volume_min={self.volume_min} on every axis")
        need(self.camera_distance > 0, "camera_distance", "a positive number of metres")
        need(0 <= self.shadow_strength < 1, "shadow_strength", "a number in [0, 1)")
        need(self.bvh_up_axis in ("y", "z"), "bvh_up_axis", "'y' or 'z'")
        need(self.spine in ("rigid", "bent"), "spine", "'rigid' or 'bent'")
        need(self.clavicles in ("rest", "file"), "clavicles", "'rest' or 'file'")
        need(self.drift_period_s > 0, "drift_period_s", "a positive number of seconds")
        need(len(self.light) == 3 and self.light[2] > 0, "light",
             "a direction toward a light above the floor (3 numbers, z > 0)")
        need(self.voxels >= 2, "voxels", "an integer >= 2")
        need(self.camera_height > 0, "camera_height", "a positive number of metres")

    def to_toml_dict(self) -> dict:
        d = {"format_version": SYNTH_FORMAT_VERSION}
        d.update({k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()})
        return d

    @classmethod
    def from_toml_dict(cls, data: dict, source: str = "synth.toml") -> "SynthConfig":
        check_format_version(data, SYNTH_FORMAT_VERSION, source)
        names = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(names) - {"format_version"})
        if unknown:
            raise ValueError(f"{source}: unknown keys {unknown}")
        kwargs = {}
        for k, v in data.items():
            if k == "format_version":
                continue
            kwargs[k] = tuple(v) if isinstance(v, list) else v
        if data.get("format_version") == 1:
            kwargs.setdefault("clavicles", "file")     # what a version-1 generator did
        try:
            return cls(**kwargs)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: {exc}") from None

    @classmethod
    def load(cls, path: str | os.PathLike) -> "SynthConfig":
        return cls.from_toml_dict(read_toml(path), str(path))


_WORDS = {"int": "an integer", "float": "a finite number", "str": "a string",
          "bool": "true or false", "dict": "a table"}


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_field_type(key: str, annotation: str, value) -> None:
    """ValueError unless ``value`` fits the field's annotation (int, float, str, bool, dict,
    tuple[int, ...] or tuple[float, ...] of fixed length)."""
    ok = {"int": lambda v: isinstance(v, int) and not isinstance(v, bool),
          "float": _is_number, "str": lambda v: isinstance(v, str),
          "bool": lambda v: isinstance(v, bool), "dict": lambda v: isinstance(v, dict)}
    if annotation in ok:
        if not ok[annotation](value):
            raise ValueError(f"synth {key}: expected {_WORDS[annotation]}, got {value!r}")
        return
    inner = annotation[len("tuple["):-1].split(", ")
    if not (isinstance(value, tuple) and len(value) == len(inner)
            and all(ok[t](v) for t, v in zip(inner, value))):
        raise ValueError(f"synth {key}: expected {len(inner)} {'integers' if inner[0] == 'int' else 'numbers'}, got {value!r}")
