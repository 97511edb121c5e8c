"""Target densities: where a class should be denser (the paper's adaptive sampling, Fig. 10).

A density is given as a callable of positions, as one value per mesh vertex (interpolated
linearly over the faces), or, for the unit square, as an image array (dark is dense, as in
stippling). It is evaluated at the quadrature points and multiplies their area masses.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..mesh.projection import MLSProjector, SurfaceProjector, barycentric, project
from ..mesh.surface import Surface
from ..pointcloud import PointSurface
from ..threads import query_workers
from .quadrature import Quadrature

__all__ = ["DensityLike", "density_masses", "darkness_density", "raster_density"]

#: Weights of R, G and B in an image's luminance: the ITU-R BT.601 luma coefficients.
LUMA_WEIGHTS = (0.299, 0.587, 0.114)

DensityLike = Callable[[np.ndarray], np.ndarray] | np.ndarray | None


def _vertex_interpolation(
    surface: Surface, projector: SurfaceProjector | MLSProjector, values: np.ndarray, points: np.ndarray
):
    projection = project(projector, points)
    faces = surface.faces[projection.face_index]
    beta, gamma = barycentric(surface.vertices[faces], projection.points)
    at_corners = values[faces]
    return (1 - beta - gamma) * at_corners[:, 0] + beta * at_corners[:, 1] + gamma * at_corners[:, 2]


def density_masses(
    density: DensityLike,
    surface: Surface | PointSurface,
    quadrature: Quadrature,
    projector: SurfaceProjector | MLSProjector,
    *,
    name: str = "density",
) -> np.ndarray:
    """Quadrature masses of a target density: area mass times density, normalised.

    Parameters
    ----------
    density : callable, (n_v,) float array or None
        ``density(points)`` for (m, 3) points returning (m,) values; or one value per
        vertex of the surface (per point of a point cloud: the nearest point's value);
        None for uniform.
    surface : Surface or PointSurface
    quadrature : Quadrature
    projector : SurfaceProjector or MLSProjector
        Locates quadrature points on faces for per-vertex values.
    name : str
        How errors name the density.

    Returns
    -------
    (m,) float array
        Non-negative, summing to 1.

    Raises
    ------
    ValueError
        A per-vertex array of the wrong length; NaN, infinite or negative values; a
        density that is zero everywhere.
    """
    if density is None:
        return quadrature.masses
    if callable(density):
        values = np.asarray(density(quadrature.points), dtype=np.float64).ravel()
        if values.shape != (quadrature.size,):
            raise ValueError(f"{name} callable must return one value per point, got shape {values.shape}")
    else:
        per_vertex = np.asarray(density, dtype=np.float64).ravel()
        is_cloud = isinstance(surface, PointSurface)
        if is_cloud and surface.source_size is not None and per_vertex.size == surface.source_size:
            # one value per input point: keep those of the points the surface kept
            per_vertex = per_vertex[surface.source_index]
        count = surface.size if is_cloud else len(surface.vertices)
        if is_cloud and surface.source_size is not None:
            count_text = f"input point ({surface.source_size})"
        else:
            count_text = f"{'point' if is_cloud else 'vertex'} ({count})"
        if per_vertex.shape != (count,):
            raise ValueError(f"{name} must have one value per {count_text}, got {per_vertex.size}")
        if not np.all(np.isfinite(per_vertex)) or per_vertex.min() < 0:
            raise ValueError(f"{name} must be finite and non-negative")
        if is_cloud:
            # the value of the nearest point of the cloud
            values = per_vertex[surface.tree.query(quadrature.points, k=1, workers=query_workers())[1]]
        else:
            values = _vertex_interpolation(surface, projector, per_vertex, quadrature.points)
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{name} has NaN or infinite values")
    if values.min() < 0:
        raise ValueError(f"{name} must be non-negative, got a minimum of {values.min():.3g}")
    masses = quadrature.masses * np.maximum(values, 0)
    total = masses.sum()
    if total <= 0:
        raise ValueError(f"{name} is zero everywhere on the surface")
    return masses / total


def raster_density(
    values: np.ndarray, width: float = 1.0, height: float = 1.0
) -> Callable[[np.ndarray], np.ndarray]:
    """A density on the rectangle [0, w] x [0, h] from a grid of values (an image channel).

    The grid covers the rectangle with its row 0 at the top (y = h), as images are stored;
    values are bilinearly interpolated between pixel centres.

    Parameters
    ----------
    values : (rows, cols) float array
        Non-negative.
    width, height : float
        The rectangle's sides.

    Returns
    -------
    callable
        ``density(points)`` for (m, 3) points of the rectangle, shape (m,).

    Examples
    --------
    >>> ramp = raster_density(np.array([[0.0, 1.0]]), 2.0, 1.0)
    >>> ramp(np.array([[0.5, 0.5, 0.0], [1.0, 0.5, 0.0], [1.5, 0.5, 0.0]]))
    array([0. , 0.5, 1. ])
    """
    grid = np.asarray(values, dtype=np.float64)[::-1]  # row 0 at y = 0
    if grid.ndim != 2:
        raise ValueError(f"a raster density needs a (rows, cols) grid, got shape {grid.shape}")
    rows, cols = grid.shape

    def density(points: np.ndarray) -> np.ndarray:
        x = np.clip(points[:, 0] / width * cols - 0.5, 0, cols - 1)
        y = np.clip(points[:, 1] / height * rows - 0.5, 0, rows - 1)
        x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
        x1, y1 = np.minimum(x0 + 1, cols - 1), np.minimum(y0 + 1, rows - 1)
        fx, fy = x - x0, y - y0
        top = grid[y0, x0] * (1 - fx) + grid[y0, x1] * fx
        bottom = grid[y1, x0] * (1 - fx) + grid[y1, x1] * fx
        return top * (1 - fy) + bottom * fy

    return density


def darkness_density(rgb: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """A density on the unit square from an image: dark pixels are dense.

    The image covers [0, 1]^2 with its top row at y = 1; density = 1 - luminance in [0, 1]
    (Rec. 601 weights), bilinearly interpolated. :func:`surfwbn.image_density` reads the
    image from a file.

    Parameters
    ----------
    rgb : (rows, cols, 3) float array
        Colours in [0, 1], row 0 at the top (:func:`surfwbn.exchange.images.read_image`).

    Returns
    -------
    callable
        ``density(points)`` for (m, 3) points of the square.

    Examples
    --------
    >>> half = np.ones((1, 2, 3)); half[0, 0] = 0.0  # black on the left, white on the right
    >>> darkness_density(half)(np.array([[0.25, 0.5, 0.0], [0.75, 0.5, 0.0]])).round(12)
    array([1., 0.])
    """
    luminance = np.asarray(rgb, dtype=np.float64) @ np.array(LUMA_WEIGHTS)
    return raster_density(1.0 - luminance)
