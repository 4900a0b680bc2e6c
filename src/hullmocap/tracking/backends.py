"""The feature tracker's implementations by name: ``"camshift"``
(:class:`hullmocap.tracking.tracker.FeatureTracker`, the fast per-frame code) and
``"reference"`` (:class:`hullmocap.tracking.reference.ReferenceTracker`, the straightforward
per-frame code the tests and benchmarks hold it to). A checkpoint records a tracker by this
name, never by its module or class."""

from __future__ import annotations

from .reference import ReferenceTracker
from .tracker import FeatureTracker

BACKENDS: dict[str, type[FeatureTracker]] = {"camshift": FeatureTracker, "reference": ReferenceTracker}


def tracker_backend(name: str) -> type[FeatureTracker]:
    """The tracker class of backend ``name``; ValueError naming the known ones."""
    try:
        return BACKENDS[name]
    except KeyError:
        raise ValueError(f"tracker backend {name!r}: expected one of {sorted(BACKENDS)}") from None


def backend_name(tracker: FeatureTracker) -> str:
    """The backend name of ``tracker`` (of exactly one of the BACKENDS' classes)."""
    for name, cls in BACKENDS.items():
        if type(tracker) is cls:
            return name
    raise ValueError(f"{type(tracker).__name__}: not a tracker backend ({sorted(BACKENDS)})")
