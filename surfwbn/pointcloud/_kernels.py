"""Compiled loop of the point-cloud code (numba): the empty radii of :mod:`surfwbn.pointcloud.areas`.

The caller keeps its numpy code as the fallback where ``AVAILABLE`` is False.
"""

from __future__ import annotations

import numpy as np

from .._numba import AVAILABLE, njit, prange, threads_for

__all__ = [
    "AVAILABLE",
    "empty_radii",
]


if AVAILABLE:

    @njit(parallel=True, cache=True)
    def _empty_radii(planar, half_square, directions, out):
        for b in prange(planar.shape[0]):
            for a in range(directions.shape[0]):
                ux, uy = directions[a, 0], directions[a, 1]
                best = np.inf
                for k in range(planar.shape[1]):
                    reach = planar[b, k, 0] * ux + planar[b, k, 1] * uy
                    if reach > 0:
                        limit = half_square[b, k] / reach
                        if limit < best:
                            best = limit
                out[b, a] = best


def empty_radii(planar: np.ndarray, half_square: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """min over k of half_square[b, k] / (planar[b, k] . directions[a]), over the positive
    dot products (inf where none), (b, A) float64: :func:`surfwbn.pointcloud.areas._empty_radii`
    without its (b, A, k) temporaries.
    """
    out = np.empty((planar.shape[0], directions.shape[0]))
    with threads_for(planar.shape[0] * planar.shape[1] * directions.shape[0]):
        _empty_radii(
            np.ascontiguousarray(planar, dtype=np.float64),
            np.ascontiguousarray(half_square, dtype=np.float64),
            np.ascontiguousarray(directions, dtype=np.float64),
            out,
        )
    return out
