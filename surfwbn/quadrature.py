"""Area-weighted quadrature of a surface: the discrete target measure nu of the paper.

The paper (Section 3.3, Eq. 11) discretises the target measure "with a regular
discretization with the same area". What matters in practice is that the points are even
in space, whatever the triangulation: random quadrature points make the samples fit their
clumps, and one point per face leaves holes where faces are large. Here the surface is
refined until every triangle is small, and the small triangles are merged cell by cell of
a regular 3D grid: each quadrature point is the area centroid of the surface inside one
cell and carries exactly that area.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ._validate import positive_int
from .surface import RefinedSurface, Surface, principal_frame, refine

__all__ = ["Quadrature", "surface_quadrature", "square_grid_quadrature", "quadrature_spacing"]


@dataclass(frozen=True)
class Quadrature:
    """A discrete probability measure supported on (or next to) a surface.

    Attributes
    ----------
    points : (m, 3) float array
        Quadrature points y_j.
    masses : (m,) float array
        Their masses q_j, non-negative, summing to 1 (area fractions).
    spacing : float
        Typical distance between neighbouring points, sqrt(area / m).
    """

    points: np.ndarray
    masses: np.ndarray
    spacing: float

    @property
    def size(self) -> int:
        """Number of quadrature points m."""
        return len(self.masses)


def quadrature_spacing(area: float, m: int) -> float:
    """Side of a square of area ``area / m``: the grid spacing that gives ``m`` points."""
    return float(np.sqrt(area / m))


def square_grid_quadrature(m: int) -> Quadrature:
    """Cell centres of a regular k x k grid on the unit square, k = round(sqrt(m)).

    Parameters
    ----------
    m : int
        Requested number of points; the grid has ``round(sqrt(m))**2`` of them.

    Returns
    -------
    Quadrature
        Equal masses 1/k^2 at the cell centres, z = 0.

    Examples
    --------
    >>> q = square_grid_quadrature(16)
    >>> q.size, float(q.masses.sum())
    (16, 1.0)
    """
    side = max(int(round(np.sqrt(positive_int(m, "m")))), 1)
    centres = (np.arange(side) + 0.5) / side
    gx, gy = np.meshgrid(centres, centres, indexing="xy")
    points = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(side * side)])
    masses = np.full(side * side, 1.0 / (side * side))
    return Quadrature(points=points, masses=masses, spacing=1.0 / side)


def _cluster_by_grid(local: np.ndarray, cell: float):
    cells = np.floor(local / cell).astype(np.int64)
    cells -= cells.min(axis=0)
    extent = cells.max(axis=0) + 1
    keys = cells[:, 0] + extent[0] * (cells[:, 1] + extent[1] * cells[:, 2])
    _, cluster = np.unique(keys, return_inverse=True)
    return cluster.ravel()


def _merge(refined: RefinedSurface, cluster: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    count = int(cluster.max()) + 1
    mass = np.bincount(cluster, weights=refined.areas, minlength=count)
    points = np.column_stack(
        [
            np.bincount(cluster, weights=refined.areas * refined.centroids[:, axis], minlength=count)
            for axis in range(3)
        ]
    )
    keep = mass > 0
    return points[keep] / mass[keep, None], mass[keep]


def surface_quadrature(
    surface: Surface, m: int, *, refined: RefinedSurface | None = None, lloyd_steps: int = 2
) -> Quadrature:
    """Even, area-weighted quadrature of a surface with about ``m`` points.

    Parameters
    ----------
    surface : Surface
    m : int
        Target number of points; the result has m within about 10 %.
    refined : RefinedSurface, optional
        A refinement of ``surface`` with edges at most 0.7 quadrature spacings; built
        here when not given (the sampler shares one with the projection).

    Returns
    -------
    Quadrature
        Masses are the exact areas (over the total) of the surface pieces in each grid
        cell, points their area centroids.

    Notes
    -----
    The grid cell is tuned (two secant steps) so that the count of non-empty cells is
    close to ``m``; a surface crosses more cells per unit area where it runs diagonally to
    the grid, so the cell is not simply sqrt(area / m).

    Examples
    --------
    >>> from surfwbn.surface import unit_square
    >>> q = surface_quadrature(unit_square(), 400)
    >>> bool(abs(q.masses.sum() - 1) < 1e-12)
    True
    """
    if surface.planar_square:
        return square_grid_quadrature(m)
    m = positive_int(m, "m")
    spacing = quadrature_spacing(surface.area, m)
    if refined is None:
        refined = refine(surface, 0.7 * spacing)
    if len(refined.areas) < m:
        raise ValueError(f"the refinement has {len(refined.areas)} triangles, fewer than m = {m}")
    # the grid is laid in the surface's principal frame, so it turns with the surface
    origin, axes = principal_frame(refined.centroids, refined.areas)
    local = (refined.centroids - origin) @ axes.T
    cell = spacing
    for _ in range(3):
        cluster = _cluster_by_grid(local, cell)
        count = int(cluster.max()) + 1
        if abs(count - m) <= 0.05 * m:
            break
        cell *= np.sqrt(count / m)
    points, mass = _merge(refined, cluster)
    for _ in range(lloyd_steps):
        _, cluster = cKDTree(points).query(refined.centroids, k=1, workers=-1)
        points, mass = _merge(refined, cluster)
    masses = mass / mass.sum()
    return Quadrature(points=points, masses=masses, spacing=quadrature_spacing(surface.area, len(masses)))
