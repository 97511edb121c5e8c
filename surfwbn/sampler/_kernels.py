"""Compiled loop of the sampler (numba): the Morton codes of :mod:`surfwbn.sampler.start`.

The caller keeps its numpy code as the fallback where ``AVAILABLE`` is False.
"""

from __future__ import annotations

import numpy as np

from .._numba import AVAILABLE, njit, prange, threads_for

__all__ = [
    "AVAILABLE",
    "interleaved_bits",
]


if AVAILABLE:

    @njit(parallel=True, cache=True)
    def _interleaved_bits(grid, bits, out):
        # each row's three coordinates' low ``bits`` bits interleaved, x lowest
        for i in prange(grid.shape[0]):
            code = np.uint64(0)
            for bit in range(bits):
                for axis in range(3):
                    code |= ((grid[i, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
            out[i] = code


def interleaved_bits(grid: np.ndarray, bits: int) -> np.ndarray:
    """(p,) uint64 Morton codes of (p, 3) uint64 grid coordinates: bit b of axis a of each
    row goes to bit 3 b + a, for b below ``bits``."""
    out = np.empty(len(grid), dtype=np.uint64)
    with threads_for(len(grid) * bits):
        _interleaved_bits(np.ascontiguousarray(grid, dtype=np.uint64), int(bits), out)
    return out
