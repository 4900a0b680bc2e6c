"""Body dimensions: segment lengths and limb radii of the person, and their ``body.toml`` file.

The schema is ``body.toml``'s (docs/formats.md section 6, "body.toml"): lengths
between the standard joints in metres, limb radii for the cylinder samples, and an ``[ankle]``
table that places the tracked foot centre relative to the ankle (the foot centre lies ahead of
and below the ankle, so knee-to-foot-centre changes with ankle flexion).

The synthetic generator writes its true body in this schema; the fitter reads it (or estimates
it at initialization).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, fields, replace

from hullmocap.fileio import check_format_version, read_toml, write_toml
from hullmocap.validate import positive

BODY_FORMAT_VERSION = 1
#: largest allowed disagreement between ``segments.shank`` and the ``[ankle]`` table, metres
SHANK_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Segments:
    """Lengths between standard joints, metres (see docs/formats.md)."""

    head_neck: float = 0.21      # head centre to neck (base of the neck)
    neck_shoulder: float = 0.18  # neck to each shoulder joint
    neck_pelvis: float = 0.50    # neck to pelvis (midpoint of the hips)
    pelvis_hip: float = 0.09     # pelvis to each hip joint
    upper_arm: float = 0.29      # shoulder to elbow
    forearm: float = 0.33        # elbow to hand centre
    thigh: float = 0.43          # hip to knee
    shank: float = math.hypot(0.42 + 0.035, 0.05)  # knee to foot centre, neutral ankle (Ankle)


@dataclass(frozen=True)
class Radii:
    """Limb radii for the volumes around the segments, metres."""

    upper_arm: float = 0.05
    forearm: float = 0.04
    thigh: float = 0.075
    shank: float = 0.055
    torso: float = 0.14


@dataclass(frozen=True)
class Ankle:
    """Where the tracked foot centre lies relative to the ankle joint, metres.

    In the foot's own frame: with ``f`` the unit heel-to-toe direction and ``n`` the unit
    knee-to-ankle direction made orthogonal to ``f`` (the foot's "down"),
    ``foot = ankle + foot_forward * f + foot_down * n``. In the neutral pose (foot at a right
    angle to the shank) ``shank = hypot(knee_ankle + foot_down, foot_forward)``.
    """

    knee_ankle: float = 0.42
    foot_forward: float = 0.05
    foot_down: float = 0.035

    @property
    def neutral_shank(self) -> float:
        """Knee to foot centre with the foot at a right angle to the shank, metres."""
        return math.hypot(self.knee_ankle + self.foot_down, self.foot_forward)

    @classmethod
    def for_shank(cls, shank: float) -> "Ankle":
        """The default foot offsets, with ``knee_ankle`` chosen to give ``shank``."""
        ff, fd = cls.foot_forward, cls.foot_down
        if shank <= ff + fd:
            raise ValueError(f"segments.shank = {shank} m is too short for the ankle model")
        return cls(knee_ankle=math.sqrt(shank**2 - ff**2) - fd)


@dataclass(frozen=True)
class BodyDims:
    """All body dimensions. ``height``: standing height, floor to the top of the head, metres."""

    height: float = 1.745
    segments: Segments = Segments()
    radii: Radii = Radii()
    ankle: Ankle = Ankle()

    def __post_init__(self):
        positive(self.height, "body height")
        for group in (self.segments, self.radii):
            for f in fields(group):
                positive(getattr(group, f.name), f"body {type(group).__name__.lower()}.{f.name}")
        for f in fields(self.ankle):
            value = getattr(self.ankle, f.name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"body ankle.{f.name}: expected a number >= 0, got {value!r}")
        implied = self.ankle.neutral_shank
        if abs(implied - self.segments.shank) > SHANK_TOLERANCE:
            raise ValueError(
                f"body segments.shank = {self.segments.shank:.4f} m disagrees with the [ankle] "
                f"table, which implies hypot(knee_ankle + foot_down, foot_forward) = {implied:.4f} m")

    def scaled(self, factor: float) -> "BodyDims":
        """Every length and radius multiplied by ``factor`` (a taller or shorter person)."""
        factor = positive(factor, "factor")

        def scale(group):
            return replace(group, **{f.name: getattr(group, f.name) * factor for f in fields(group)})

        return BodyDims(self.height * factor, scale(self.segments), scale(self.radii), scale(self.ankle))

    # -- TOML -----------------------------------------------------------------------------
    def to_toml_dict(self) -> dict:
        """The ``body.toml`` content as plain dicts (``format_version``, height, tables)."""
        return {"format_version": BODY_FORMAT_VERSION, "height": self.height,
                "segments": asdict(self.segments), "radii": asdict(self.radii),
                "ankle": asdict(self.ankle)}

    @classmethod
    def from_toml_dict(cls, data: dict, source: str = "body.toml") -> "BodyDims":
        """Read a ``body.toml`` dict; missing keys keep their defaults, unknown keys raise."""
        check_format_version(data, BODY_FORMAT_VERSION, source)
        known = {"format_version", "height", "segments", "radii", "ankle"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{source}: unknown keys {unknown}; expected some of {sorted(known)}")
        groups = {}
        for key, group_cls in (("segments", Segments), ("radii", Radii), ("ankle", Ankle)):
            table = data.get(key, {})
            if not isinstance(table, dict):
                raise ValueError(f"{source}: [{key}] must be a table, got {table!r}")
            names = {f.name for f in fields(group_cls)}
            bad = sorted(set(table) - names)
            if bad:
                raise ValueError(f"{source}: [{key}] has unknown keys {bad}; expected {sorted(names)}")
            values = {}
            for k, v in table.items():
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ValueError(f"{source}: [{key}] {k} must be a number of metres, got {v!r}")
                values[k] = float(v)
            groups[key] = group_cls(**values)
        if "ankle" not in data:
            # a body.toml without an [ankle] table: default foot offsets that keep its shank
            try:
                groups["ankle"] = Ankle.for_shank(groups["segments"].shank)
            except ValueError as exc:
                raise ValueError(f"{source}: {exc}") from None
        height = data.get("height", cls.height)
        if isinstance(height, bool) or not isinstance(height, (int, float)):
            raise ValueError(f"{source}: height must be a number of metres, got {height!r}")
        try:
            return cls(float(height), **groups)
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None

    @classmethod
    def load(cls, path: str | os.PathLike) -> "BodyDims":
        """Read ``body.toml`` (FileNotFoundError / ValueError naming the file)."""
        return cls.from_toml_dict(read_toml(path), source=str(path))

    def dump(self, path: str | os.PathLike) -> None:
        """Write ``body.toml`` atomically."""
        write_toml(path, self.to_toml_dict(),
                   header="hullmocap body dimensions, metres (docs/formats.md, body.toml)")
