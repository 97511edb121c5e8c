"""An upper estimate of a run's peak memory, checked before anything large is built."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from ..classes import ClassSpec, class_spec
from ..cost import neighbour_count
from ..pointcloud import PointSurface
from ..surface import Surface
from .config import SamplerConfig, config_for

__all__ = ["memory_estimate"]


# Bytes of memory at the peak, per sample-quadrature pair (indices, rows, cost, kernel,
# the crease factor and the k-nearest query's float64 distances and int64 indices), per
# quadrature point (its refinement pieces, features and cluster labels while the
# quadrature is built) and per mesh face (the surface, the projector's triangles and a
# refinement of at least one piece a face); measured peaks stay below the estimate
_BYTES_PER_PAIR = 40
_BYTES_PER_POINT = 600
_BYTES_PER_FACE = 500
_BYTES_BASE = 64 * 2**20


def memory_estimate(
    surface: Surface,
    counts: int | Sequence[int] | ClassSpec,
    config: SamplerConfig,
    *,
    quadrature_size: int | None = None,
) -> int:
    """An upper estimate of the memory a run needs at its peak, in bytes.

    Parameters
    ----------
    surface : Surface
    counts : int, sequence of int or ClassSpec
    config : SamplerConfig
    quadrature_size : int, optional
        Quadrature points, where they are given (point targets) rather than ``n / quad_ratio``.

    Returns
    -------
    int
        Bytes: pairs per quadrature point (twice the expected number within the search
        radius) times the quadrature size times the number of measures, plus terms
        linear in the quadrature size and the face count. Nothing grows with n * m.

    Examples
    --------
    >>> from surfwbn.surface import unit_square
    >>> round(memory_estimate(unit_square(), 100000, SamplerConfig()) / 2**30, 2)  # GiB
    0.96
    """
    spec = counts if isinstance(counts, ClassSpec) else class_spec(counts)
    m = quadrature_size if quadrature_size is not None else int(np.ceil(sum(spec.counts) / config.quad_ratio))
    config = config_for(surface, config)
    pairs = neighbour_count(config.cutoff * (1 + config.neighbour_slack) * np.sqrt(config.eps), 1.0)
    return int(
        len(spec.members) * m * pairs * _BYTES_PER_PAIR
        + m * _BYTES_PER_POINT
        + _element_count(surface) * _BYTES_PER_FACE
        + _BYTES_BASE
    )


def _element_count(surface: Surface | PointSurface) -> int:
    # faces of a mesh, points of a point cloud: what the projector and the set-up hold per element
    faces = getattr(surface, "faces", None)
    return len(faces) if faces is not None else len(surface.points)


def _available_memory() -> int | None:
    # memory that can be had without swapping: MemAvailable where the system reports it
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return None


def _check_memory(surface: Surface, spec: ClassSpec, config: SamplerConfig, *, quadrature_size: int) -> None:
    need = memory_estimate(surface, spec, config, quadrature_size=quadrature_size)
    available = _available_memory()
    if available is not None and need > available:
        n, m = sum(spec.counts), quadrature_size
        raise ValueError(
            f"too many samples for the memory available: n = {n} with a quadrature of {m} points "
            f"needs about {need / 2**30:.1f} GiB, more than the {available / 2**30:.1f} GiB available"
        )
