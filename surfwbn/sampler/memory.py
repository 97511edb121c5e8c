"""An upper estimate of a run's peak memory, checked before anything large is built."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from ..mesh.surface import Surface, piece_count
from ..pointcloud import PointSurface
from ..transport.classes import ClassSpec, class_spec
from ..transport.cost import neighbour_count
from ..transport.quadrature import PIECE_EDGE, quadrature_spacing
from .config import SamplerConfig, config_for, default_eps

__all__ = ["memory_estimate", "check_memory"]


# Bytes of memory at the peak, per sample-quadrature pair (indices, rows, cost, kernel,
# the crease factor and the k-nearest query's float64 distances and int64 indices), per
# quadrature point (its refinement pieces, features and cluster labels while the
# quadrature is built) and per mesh face (the surface, the projector's triangles and a
# refinement of at least one piece a face); measured peaks stay below the estimate
_BYTES_PER_PAIR = 40
_BYTES_PER_POINT = 600
_BYTES_PER_FACE = 500
_BYTES_BASE = 64 * 2**20
# Bytes per piece of the projector's and the quadrature's refinements beyond the
# _COVERED_PIECES per sample and per quadrature point of a well-shaped mesh (which the terms
# above hold), counted from the faces: a needle's pieces follow its longest edge, not its
# area (centroid, area, parent, normal, the grid's local coordinates and labels, the
# KD-tree's copy)
_BYTES_PER_PIECE = 150
_COVERED_PIECES = 16

# Edge bound of the refinement whose pieces find the projection's candidate faces, in
# sample spacings sqrt(A / n): coarse enough for a fast candidate query, fine enough that
# the closest face is among the candidates.
_PROJECTOR_PIECE = 0.7
# A refusal blames eps rather than n when eps is this many times the domain's default
_EPS_BLAME = 4.0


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
        linear in the quadrature size, the face count and the refinements' pieces
        (counted from the faces). Nothing grows with n * m.

    Examples
    --------
    >>> from surfwbn.mesh.surface import unit_square
    >>> round(memory_estimate(unit_square(), 100000, SamplerConfig()) / 2**30, 2)  # GiB
    0.96
    """
    spec = counts if isinstance(counts, ClassSpec) else class_spec(counts)
    n = sum(spec.counts)
    m = quadrature_size if quadrature_size is not None else int(np.ceil(n / config.quad_ratio))
    config = config_for(surface, config)
    pairs = neighbour_count(config.cutoff * (1 + config.neighbour_slack) * np.sqrt(config.eps), 1.0)
    return int(
        len(spec.members) * m * pairs * _BYTES_PER_PAIR
        + m * _BYTES_PER_POINT
        + _element_count(surface) * _BYTES_PER_FACE
        + _piece_count(surface, n, m) * _BYTES_PER_PIECE
        + _BYTES_BASE
    )


def _piece_count(surface: Surface | PointSurface, n: int, m: int) -> int:
    # pieces of the projector's refinement (edges 0.7 sample spacings) and of the
    # quadrature's (PIECE_EDGE quadrature spacings), from the faces, beyond those of a
    # well-shaped mesh; none on a point cloud
    if isinstance(surface, PointSurface):
        return 0
    projector = piece_count(surface, _PROJECTOR_PIECE * quadrature_spacing(surface.area, n))
    quadrature = piece_count(surface, PIECE_EDGE * quadrature_spacing(surface.area, m))
    return max(0, projector - _COVERED_PIECES * n) + max(0, quadrature - _COVERED_PIECES * m)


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


def check_memory(
    surface: Surface | PointSurface,
    counts: int | Sequence[int] | ClassSpec,
    config: SamplerConfig | None = None,
) -> None:
    """Refuse, before anything large is built, a run whose :func:`memory_estimate` exceeds
    the memory available (e.g. before a mesh is sampled into a point cloud of 8 n points).

    Parameters
    ----------
    surface : Surface or PointSurface
    counts : int, sequence of int or ClassSpec
    config : SamplerConfig, optional

    Raises
    ------
    ValueError
        One line naming n (or eps, where eps is the cause) and the memory needed and available.
    """
    spec = counts if isinstance(counts, ClassSpec) else class_spec(counts)
    config = config_for(surface, config)
    _check_memory(surface, spec, config, quadrature_size=int(np.ceil(sum(spec.counts) / config.quad_ratio)))


def _check_memory(surface: Surface, spec: ClassSpec, config: SamplerConfig, *, quadrature_size: int) -> None:
    need = memory_estimate(surface, spec, config, quadrature_size=quadrature_size)
    available = _available_memory()
    if available is not None and need > available:
        n, m = sum(spec.counts), quadrature_size
        full = config_for(surface, config)
        if full.eps > _EPS_BLAME * default_eps(surface):
            raise ValueError(
                f"eps = {full.eps:g} is too large for the memory available: its kernel reaches so "
                f"many samples that n = {n} with a quadrature of {m} points needs about "
                f"{need / 2**30:.1f} GiB, more than the {available / 2**30:.1f} GiB available; "
                f"lower eps (the default is {default_eps(surface):g})"
            )
        raise ValueError(
            f"too many samples for the memory available: n = {n} with a quadrature of {m} points "
            f"needs about {need / 2**30:.1f} GiB, more than the {available / 2**30:.1f} GiB available"
        )
