"""Point-set surfaces: a scan's points and normals, their area elements, and MLS projection.

A point cloud stands for the smooth surface defined by moving least squares (MLS) over its
points and normals. Each point carries the area element it represents, its Voronoi cell in
its tangent plane (the paper, Section 4: "rho_k is set as the normalized area element at the
point y^k"); the cells tile the surface whatever the density of the scan, so a scan ten
times denser in one place still describes the uniform area measure. The surface itself is
the algebraic point set surface (APSS) of Guennebaud and Gross: locally a sphere (a plane
where flat) fitted to the nearby points and normals, onto which points are projected.

- :mod:`.surface`: :class:`PointSurface`, :func:`estimate_normals` and the builder
  :func:`make_point_surface`;
- :mod:`.areas`: the tangent-plane Voronoi cells (:func:`voronoi_pieces`) and the scan's
  holes (:func:`find_holes`);
- :mod:`.clean`: duplicates, outliers and the noise ratio;
- :mod:`.orient`: :func:`orient_normals`, consistent orientation without a triangulation;
- :mod:`.mls`: :func:`mls_project`.
"""

from .areas import HoleDisks, VoronoiPieces, find_holes, voronoi_pieces
from .clean import first_copies, noise_ratio, outlier_mask
from .mls import MLSProjection, mls_project
from .orient import orient_normals
from .surface import MIN_POINTS, PointSurface, estimate_normals, make_point_surface

__all__ = [
    "PointSurface",
    "make_point_surface",
    "first_copies",
    "outlier_mask",
    "noise_ratio",
    "estimate_normals",
    "orient_normals",
    "voronoi_pieces",
    "VoronoiPieces",
    "find_holes",
    "HoleDisks",
    "mls_project",
    "MLSProjection",
    "MIN_POINTS",
]
