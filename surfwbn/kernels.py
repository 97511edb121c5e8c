"""The compiled kernels as a whole: compile them once, and tell whether numba's cache holds them.

The kernels live beside the code they serve, in the ``_kernels`` module of each package
(:data:`KERNEL_MODULES`); numba compiles each on its first call and keeps it on disk.
:func:`warm_up` compiles them all on tiny inputs (``make setup`` runs it once), so that the
first sampling run starts at once; :func:`kernels_cached` tells the command line whether a
run will compile them first.
"""

from __future__ import annotations

import importlib
from types import ModuleType

import numpy as np

from . import _numba

__all__ = ["AVAILABLE", "KERNEL_MODULES", "kernel_modules", "kernels_cached", "compiled_kernels", "warm_up"]

#: Whether numba is installed, so that the kernels compile (else their numpy twins run).
AVAILABLE = _numba.AVAILABLE

#: The modules of the compiled kernels, one per package that has any.
KERNEL_MODULES = (
    "surfwbn.mesh._kernels",
    "surfwbn.transport._kernels",
    "surfwbn.pointcloud._kernels",
    "surfwbn.sampler._kernels",
)


def kernel_modules() -> tuple[ModuleType, ...]:
    """The modules of :data:`KERNEL_MODULES`, imported (which compiles nothing)."""
    return tuple(importlib.import_module(name) for name in KERNEL_MODULES)


def _dispatchers() -> dict:
    # every kernel Python calls, by name (the names are distinct across the modules)
    found: dict = {}
    for module in kernel_modules():
        found.update(_numba.dispatchers(module))
    return found


def kernels_cached() -> bool:
    """Whether every kernel has a compiled version in numba's on-disk cache, checked without compiling.

    True without numba (nothing to compile); where a cache cannot be read, False. A False
    means the first sampling run compiles the kernels, about 10 s (see :func:`warm_up`).
    """
    return _numba.in_cache(_dispatchers())


def compiled_kernels() -> dict[str, int]:
    """The number of compiled signatures of each kernel in this process, by name."""
    return {name: len(kernel.signatures) for name, kernel in _dispatchers().items()}


def warm_up() -> dict[str, int]:
    """Compile every kernel (or load it from numba's cache) on tiny inputs, so later runs start at once.

    Runs the sampler on the unit square, a small mesh with crease features and a point cloud
    (a few hundred samples each), and the incremental neighbour update directly, since a
    run that small never takes it. ``make setup`` calls it once after installing; the kernels
    are cached on disk (numba's ``cache=True``), so it is quick when they are already there.

    Returns
    -------
    dict of str to int
        :func:`compiled_kernels` afterwards: every kernel has at least one signature.
    """
    if not _numba.AVAILABLE:
        return {}
    from .api import sample
    from .exchange.meshes import bundled_mesh_path, load_surface
    from .mesh.surface import unit_square
    from .pointcloud import make_point_surface
    from .transport import cost

    sample(unit_square(), 64, seed=0)
    mesh = load_surface(bundled_mesh_path())
    cloud = sample(mesh, 400, seed=0).points
    sample(make_point_surface(cloud), 64, seed=0)
    _warm_merged_rows(cost, np.random.default_rng(0))
    return compiled_kernels()


def _warm_merged_rows(cost, rng: np.random.Generator) -> None:
    # surfwbn.transport.cost.refreshed_table's incremental path, on a table too small for it to choose
    samples = rng.random((50, 3))
    quads = rng.random((200, 3))
    table = cost.neighbour_table(samples, quads, 0.3, slack=0.05)
    moved = np.zeros(len(samples), dtype=bool)
    moved[:3] = True
    movers = np.flatnonzero(moved).astype(table.indices.dtype)
    from scipy.spatial import cKDTree

    found_sample, found_row = cost._search_pairs(
        cKDTree(samples[movers]), movers, table.search_radius, cost.quad_trees(quads), movers=True
    )
    cost._merged_rows(table, moved, found_sample, found_row, samples, quads)
