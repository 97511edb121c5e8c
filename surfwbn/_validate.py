"""Argument checks shared by the public functions.

Every check raises ``ValueError`` (or ``TypeError``) with a one-line message that names the
argument, what was expected and what was received.
"""

from __future__ import annotations

import numbers

import numpy as np


def positive_int(value: object, name: str) -> int:
    """Return ``value`` as an ``int`` if it is a positive integer, else raise."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be a positive integer, got {value!r}")
    if value <= 0:
        raise ValueError(f"{name} must be a positive integer, got {value}")
    return int(value)


def positive_float(value: object, name: str) -> float:
    """Return ``value`` as a finite ``float`` > 0, else raise."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a positive number, got {value!r}") from None
    if not np.isfinite(number) or number <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return number


def unit_interval(value: object, name: str) -> float:
    """Return ``value`` as a float in (0, 1], else raise."""
    number = float(value)  # type: ignore[arg-type]
    if not (np.isfinite(number) and 0 < number <= 1):
        raise ValueError(f"{name} must lie in (0, 1], got {value!r}")
    return number


def points_array(values: object, name: str, *, dim: int = 3) -> np.ndarray:
    """Return ``values`` as a finite C-contiguous ``(n, dim)`` float64 array, else raise."""
    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != dim:
        raise ValueError(f"{name} must have shape (n, {dim}), got {array.shape}")
    if not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array).all(axis=1)))
        raise ValueError(f"{name} contains {bad} rows with NaN or infinite coordinates")
    return np.ascontiguousarray(array)
