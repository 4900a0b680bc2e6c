"""Small validation helpers for the public boundary (see docs/conventions.md, "Code").

Every helper raises ``ValueError`` whose message names the argument, the expected and the
received value, so that a user's mistake is reported where it was made.
"""

from __future__ import annotations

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


def _fmt(shape: Sequence[int | None]) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
