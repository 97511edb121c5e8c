"""Argument checks shared by the public functions.

Every check raises ``ValueError`` (or ``TypeError``) with a one-line message that names the
argument, what was expected and what was received.
"""

from __future__ import annotations

import math
import numbers
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


#: The largest coordinate magnitude accepted: squares and cross products of differences stay
#: far below the float64 range (about 1.8e308).
MAX_COORDINATE = 1e150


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
    if not math.isfinite(number) or number <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return number


def unit_interval(value: object, name: str) -> float:
    """Return ``value`` as a float in (0, 1], else raise."""
    number = float(value)  # type: ignore[arg-type]
    if not (math.isfinite(number) and 0 < number <= 1):
        raise ValueError(f"{name} must lie in (0, 1], got {value!r}")
    return number


def points_array(values: object, name: str, *, dim: int = 3) -> np.ndarray:
    """Return ``values`` as a finite C-contiguous ``(n, dim)`` float64 array, else raise."""
    import numpy as np  # here, so that the scalar checks (and the CLI's help) load without numpy

    array = np.asarray(values, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != dim:
        raise ValueError(f"{name} must have shape (n, {dim}), got {array.shape}")
    if not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array).all(axis=1)))
        raise ValueError(f"{name} contains {bad} rows with NaN or infinite coordinates")
    largest = float(np.abs(array).max()) if array.size else 0.0
    if largest > MAX_COORDINATE:
        raise ValueError(
            f"{name} must lie within ±{MAX_COORDINATE:g} (squared distances of larger ones overflow), "
            f"got a coordinate of {largest:.3g}: scale the data down"
        )
    return np.ascontiguousarray(array)


def random_generator(seed: object, name: str = "seed") -> np.random.Generator:
    """The generator of a ``seed`` argument: None (fresh entropy), an integer >= 0 or a Generator.

    A Generator is returned as is (its draws go on); anything else raises one line naming
    ``name``, instead of numpy's message about SeedSequence entropy.

    Examples
    --------
    >>> random_generator(-1)
    Traceback (most recent call last):
    ...
    ValueError: seed must be None, a non-negative integer or a numpy Generator, got -1
    """
    import numpy as np

    if isinstance(seed, np.random.Generator):
        return seed
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0):
        error = ValueError if isinstance(seed, numbers.Integral) else TypeError
        raise error(f"{name} must be None, a non-negative integer or a numpy Generator, got {seed!r}")
    return np.random.default_rng(None if seed is None else int(seed))
