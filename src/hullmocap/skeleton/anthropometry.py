"""Plausible human bodies: each segment of :class:`~hullmocap.skeleton.body.BodyDims` as a
share of the standing height, the range a person's usually falls in and the bounds beyond which
it is not a human body (or not one in metres). One table, used for the body a run estimates and
for a user's ``body.toml`` alike (docs/fitting.md, "Body dimensions", gives its source).

The typical shares are the default body's (``BodyDims()``), which agree within 12 % with the
segment lengths as fractions of height of Drillis and Contini (1966), as tabulated by Winter,
*Biomechanics and Motor Control of Human Movement* (4th ed., 2009, figure 4.1); the ranges
around them are this project's, wide enough for adults of either sex and for motion-capture
skeletons that place joints differently.
"""

from __future__ import annotations

from dataclasses import dataclass

from .body import BodyDims

__all__ = ["HEIGHT_RANGE_M", "HEIGHT_BOUNDS_M", "SEGMENT_RANGES", "SegmentRange", "body_findings"]


@dataclass(frozen=True)
class SegmentRange:
    """A segment's length as a share of the height: ``typical`` (low, high) and the physical
    ``bounds`` (low, high)."""

    typical: tuple[float, float]
    bounds: tuple[float, float]


#: standing height, metres: what a person usually is, and what a person can be
HEIGHT_RANGE_M = (1.40, 2.10)
HEIGHT_BOUNDS_M = (0.50, 2.70)

_DEFAULT = BodyDims()
#: lengths share of the default's ratio to height: (typical low, typical high, bound low, bound high)
_SPREAD = {"head_neck": (0.7, 1.4, 0.3, 3.0), "neck_shoulder": (0.6, 1.6, 0.2, 3.0),
           "neck_pelvis": (0.7, 1.3, 0.3, 2.0), "pelvis_hip": (0.5, 2.2, 0.1, 4.0),
           "upper_arm": (0.75, 1.3, 0.3, 2.0), "forearm": (0.75, 1.3, 0.3, 2.0),
           "thigh": (0.75, 1.3, 0.3, 2.0), "shank": (0.75, 1.3, 0.3, 2.0)}
SEGMENT_RANGES: dict[str, SegmentRange] = {
    name: SegmentRange((a * share, b * share), (c * share, d * share))
    for name, (a, b, c, d) in _SPREAD.items()
    for share in [getattr(_DEFAULT.segments, name) / _DEFAULT.height]}


def body_findings(dims: BodyDims, source: str) -> tuple[list[str], list[str]]:
    """(errors, warnings) of ``dims`` against the table, each naming ``source`` (a file, or
    "the body estimated from the init hold"), the segment, its value and the range: an error
    where a length is beyond the physical bounds (a 5 m arm, centimetres taken for metres), a
    warning where it is outside the typical range."""
    errors, warnings = [], []
    lo, hi = HEIGHT_BOUNDS_M
    if not lo <= dims.height <= hi:
        errors.append(f"{source}: height {dims.height:.2f} m is not a person's "
                      f"({lo:.2f}-{hi:.2f} m; are the lengths in metres?)")
        return errors, warnings
    lo, hi = HEIGHT_RANGE_M
    if not lo <= dims.height <= hi:
        warnings.append(f"{source}: height {dims.height:.2f} m is outside the usual {lo:.2f}-{hi:.2f} m")
    for name, rng in SEGMENT_RANGES.items():
        value = getattr(dims.segments, name)
        share = value / dims.height
        (tl, th), (bl, bh) = rng.typical, rng.bounds
        if not bl <= share <= bh:
            errors.append(f"{source}: {name} {value:.3f} m is {share:.3f} of the height "
                          f"{dims.height:.2f} m; a body's is {bl:.3f}-{bh:.3f} "
                          f"({bl * dims.height:.2f}-{bh * dims.height:.2f} m)")
        elif not tl <= share <= th:
            warnings.append(f"{source}: {name} {value:.3f} m is outside the usual "
                            f"{tl * dims.height:.3f}-{th * dims.height:.3f} m for a "
                            f"{dims.height:.2f} m person ({tl:.3f}-{th:.3f} of the height)")
    return errors, warnings
