"""Synthetic captures drawn at random, for measuring what the pipeline does on people, clothes,
rooms and cameras it was not tuned to (docs/synth.md, "Randomized captures").

:func:`random_config` draws, from one seed: the body (height 1.5-2.0 m, each segment's share of
the height and each limb radius around the default body's, within the usual range of
:mod:`hullmocap.skeleton.anthropometry`), the skin tone and the shirt's and trousers' colours
(never skin-like), the init pose's leg splay (legs next to each other to apart), the cameras
(4-8, 320x240 to 640x480, 3-5 m away, heights 1.0-2.5 m, the ring's azimuths jittered), the
light's direction, shadow, sensor noise and illumination drift. Feet are bare (the generator
has no shoe material).
"""

from __future__ import annotations

import colorsys
import math

import numpy as np

from hullmocap.skeleton.body import BodyDims

from .config import SynthConfig

__all__ = ["SKIN_TONES", "random_config"]

#: skin tones, BGR 0-255 under full light, light to dark
SKIN_TONES = ((120.0, 160.0, 225.0), (105.0, 140.0, 205.0), (90.0, 125.0, 190.0),
              (70.0, 100.0, 160.0), (55.0, 80.0, 125.0), (40.0, 58.0, 92.0))
#: each segment's share of the height, drawn within this factor of the default body's
_SEGMENT_SPREAD = {"head_neck": 0.12, "neck_shoulder": 0.2, "neck_pelvis": 0.1, "pelvis_hip": 0.25,
                   "upper_arm": 0.12, "forearm": 0.12, "thigh": 0.1, "shank": 0.1}
_CAMERAS = (4, 5, 6, 8)
_SIZES = ((320, 240), (480, 360), (640, 480))


def random_config(seed: int, motion: str = "wave", frames: int = 90) -> SynthConfig:
    """A capture of ``motion`` (``frames`` frames) whose body, clothes, cameras and light are
    drawn from ``seed`` (module docstring); the same seed gives the same capture."""
    rng = np.random.default_rng([seed, 2026])
    height = float(rng.uniform(1.5, 2.0))
    cameras = int(rng.choice(_CAMERAS))
    size = _SIZES[int(rng.integers(len(_SIZES)))]
    elevation, azimuth = np.radians(rng.uniform(40, 80)), rng.uniform(0, 2 * np.pi)
    light = (math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth),
             math.sin(elevation))
    return SynthConfig(
        motion=motion, frames=frames, seed=int(seed), cameras=cameras, size=size,
        body=random_body(rng, height),
        leg_splay_deg=float(rng.uniform(0.0, 6.0)),
        skin_colour=SKIN_TONES[int(rng.integers(len(SKIN_TONES)))],
        shirt_colour=_cloth(rng), trousers_colour=_cloth(rng),
        camera_distance=float(rng.uniform(3.0, 5.0)),
        camera_height=float(rng.uniform(1.4, 2.1)), camera_height_spread=float(rng.uniform(0.0, 0.4)),
        camera_azimuth_jitter_deg=float(rng.uniform(0.0, 20.0)),
        camera_layout=str(rng.choice(["axes", "ring"])),
        noise_sigma=float(rng.uniform(1.0, 4.0)),
        illumination_drift=float(rng.uniform(0.0, 0.2)),
        shadow_strength=float(rng.uniform(0.2, 0.6)), light=light)


def random_body(rng: np.random.Generator, height: float) -> dict:
    """A ``body.toml`` dict of a person about ``height`` metres tall: the default body's
    segment shares and radii, each drawn around it (``_SEGMENT_SPREAD``; radii 0.8-1.3)."""
    base = BodyDims()
    k = height / base.height
    segments = {name: float(getattr(base.segments, name) * k * rng.uniform(1 - s, 1 + s))
                for name, s in _SEGMENT_SPREAD.items()}
    radii = {name: float(v * k * rng.uniform(0.8, 1.3)) for name, v in vars(base.radii).items()}
    forward, down = base.ankle.foot_forward * k, base.ankle.foot_down * k
    knee_ankle = math.sqrt(segments["shank"] ** 2 - forward ** 2) - down
    return {"format_version": 1, "segments": segments, "radii": radii,
            "ankle": {"knee_ankle": knee_ankle, "foot_forward": forward, "foot_down": down}}


def _cloth(rng: np.random.Generator) -> tuple[float, float, float]:
    """A clothing colour, BGR 0-255: any hue but skin's (reds to oranges), or grey."""
    if rng.uniform() < 0.2:
        v = float(rng.uniform(40, 200))
        return (v, v, v)
    hue = rng.uniform(0.15, 0.92)                 # yellow-green round to violet (not 0-0.15, skin)
    r, g, b = colorsys.hsv_to_rgb(hue, rng.uniform(0.35, 0.9), rng.uniform(0.25, 0.85))
    return (float(b * 255), float(g * 255), float(r * 255))
