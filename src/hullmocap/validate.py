"""Small validation helpers for the public boundary (see docs/conventions.md, "Code").

Every helper raises ``ValueError`` whose message names the argument, the expected and the
received value, so that a user's mistake is reported where it was made.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np


def as_array(value, name: str, shape: Sequence[int | None], dtype=np.float64,
             finite: bool = True) -> np.ndarray:
    """Convert ``value`` to an array of ``shape`` (``None`` = any length) or raise ValueError.

    Parameters
    ----------
    value : array-like
    name : str
        How the argument is called in the error message (e.g. ``"points"``, ``"cam0.matrix"``).
    shape : sequence of int or None
        Expected shape; ``None`` matches any length on that axis.
    finite : bool
        Also require every entry to be finite (NaN and inf rejected).
    """
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected numbers of shape {_fmt(shape)}, got {value!r}") from exc
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise ValueError(f"{name}: expected shape {_fmt(shape)}, got {arr.shape}")
    if finite and arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        first = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0]) if arr.ndim else ()
        where = f" (the first at index {first}{', frame ' + str(first[0]) if len(first) > 1 else ''})" if first else ""
        raise ValueError(f"{name}: expected finite numbers, got non-finite values{where}")
    return arr


def positive(value: float, name: str) -> float:
    """Return ``value`` as float if it is finite and > 0, else raise ValueError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name}: expected a positive number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name}: expected a positive number, got {value!r}")
    return v


#: the numbers of distortion coefficients OpenCV's pinhole model takes
DIST_LENGTHS = (0, 4, 5, 8, 12, 14)


def nested_settings(obj, name: str, cls, table: str) -> None:
    """Turn ``obj.name``, a nested table of config.toml (a dict, e.g. ``[fit.feet]``), into the
    frozen dataclass ``cls`` in place (``obj`` is a frozen dataclass in its ``__post_init__``);
    ValueError naming ``table`` and the unknown keys, or what was given instead of a table."""
    value = getattr(obj, name)
    if isinstance(value, dict):
        allowed = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(value) - allowed)
        if bad:
            raise ValueError(f"[{table}] has unknown keys {bad}; expected some of {sorted(allowed)}")
        object.__setattr__(obj, name, cls(**value))
    elif not isinstance(value, cls):
        raise ValueError(f"{table.replace('.', ' ')}: expected a {cls.__name__} or a table, got {value!r}")


def camera_matrix(K, label: str) -> np.ndarray:
    """A 3x3 pinhole matrix (zero skew, last row [0, 0, 1], fx, fy > 0) as float64, or
    ValueError naming ``label``."""
    K = as_array(K, label, (3, 3))
    if K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
        raise ValueError(f"{label}: expected last row [0, 0, 1], got {K[2].tolist()}")
    if K[0, 1] != 0 or K[1, 0] != 0:
        raise ValueError(f"{label}: expected zero skew (K[0, 1] = K[1, 0] = 0, OpenCV's model), "
                         f"got {K[0, 1]!r}, {K[1, 0]!r}")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise ValueError(f"{label}: expected positive fx, fy, got {K[0, 0]!r}, {K[1, 1]!r}")
    return K


def distortion_coefficients(dist, label: str) -> np.ndarray:
    """OpenCV distortion coefficients (a length in :data:`DIST_LENGTHS`; None = none), or
    ValueError naming ``label``."""
    dist = as_array(np.zeros(0) if dist is None else dist, label, (None,))
    if len(dist) not in DIST_LENGTHS:
        raise ValueError(f"{label}: expected {', '.join(map(str, DIST_LENGTHS))} OpenCV "
                         f"distortion coefficients, got {len(dist)}")
    return dist


def image_size(size, label: str) -> tuple[int, int]:
    """An image size ``(width, height)`` in pixels, positive integers, or ValueError naming
    ``label``."""
    try:
        w, h = (float(s) for s in size)
    except (TypeError, ValueError):
        raise ValueError(f"{label}: expected [width, height] in pixels, got {size!r}") from None
    if not all(np.isfinite(s) and s > 0 and s == int(s) for s in (w, h)):
        raise ValueError(f"{label}: expected positive integer [width, height], got {size!r}")
    return int(w), int(h)


def _fmt(shape: Sequence[int | None]) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
