"""numba's environment, in one place: whether it is there, its threading, its cache.

numba is a dependency of the package; where it cannot be imported (a Python newer than its
wheels), ``AVAILABLE`` is False and the callers of the compiled kernels run their numpy code,
which gives the same results to float32 rounding. The kernels live beside the code they
serve, in the ``_kernels`` module of its package (:mod:`surfwbn.mesh`,
:mod:`surfwbn.transport`, :mod:`surfwbn.pointcloud`, :mod:`surfwbn.sampler`), and import
``njit`` and ``prange`` from here; they are compiled with ``cache=True``, so numba keeps
them on disk. :mod:`surfwbn.kernels` compiles them all once and tells whether the cache
holds them.
"""

from __future__ import annotations

import os
from types import ModuleType

try:  # pragma: no cover - exercised by whichever branch the install has
    import numba
    from numba import njit, prange

    AVAILABLE = True
    if not {"NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY"} & set(os.environ):
        # OpenMP or numba's own work queue before TBB: an old system TBB is tried and
        # refused with a warning on stderr at the first parallel loop
        numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]
    # OpenMP's threads sleep between compiled loops instead of spinning, which took a core
    # from the KD-tree searches and sparse products in between; read when OpenMP starts,
    # unless already set
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
except ImportError:
    numba = None
    njit = prange = None
    AVAILABLE = False

__all__ = ["AVAILABLE", "njit", "prange", "PARALLEL_MIN_WORK", "threads_for", "dispatchers", "in_cache"]


# Below this many pairs (or points) a kernel runs on one thread: waking the others costs
# more than they save, and far more on a machine whose cores are busy with other work.
PARALLEL_MIN_WORK = 500_000


class threads_for:
    """Context: as many threads as numba has for ``work`` items, else one."""

    def __init__(self, work: int) -> None:
        self.count = int(numba.config.NUMBA_NUM_THREADS) if work >= PARALLEL_MIN_WORK else 1

    def __enter__(self) -> None:
        self.previous = numba.get_num_threads()
        numba.set_num_threads(self.count)

    def __exit__(self, *exc: object) -> None:
        numba.set_num_threads(self.previous)


def dispatchers(module: ModuleType) -> dict:
    """The kernels of ``module`` that Python calls, by name (inlined helpers are compiled into
    their callers); empty without numba."""
    if not AVAILABLE:
        return {}
    from numba.core.registry import CPUDispatcher

    found = {name: value for name, value in vars(module).items() if isinstance(value, CPUDispatcher)}
    return {name: kernel for name, kernel in found.items() if kernel.targetoptions.get("inline") != "always"}


def in_cache(kernels: dict) -> bool:
    """Whether every kernel of ``kernels`` (by name) has a compiled version in numba's on-disk
    cache, checked without compiling.

    The check reads each kernel's cache index, which numba keys to the kernel's source file and
    numba's version: numba's private cache layout, so where a cache cannot be read, False.
    """
    try:
        return all(kernel._cache._cache_file._load_index() for kernel in kernels.values())
    except Exception:  # noqa: BLE001 - numba's private cache layout; unknown counts as absent
        return False
