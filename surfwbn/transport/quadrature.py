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

from .._validate import positive_int
from ..mesh.surface import RefinedSurface, Surface, principal_frame, refine
from ..pointcloud import PointSurface, mls_project, voronoi_pieces
from ..threads import query_workers
from . import _kernels

__all__ = [
    "Quadrature",
    "surface_quadrature",
    "grid_quadrature",
    "point_quadrature",
    "square_grid_quadrature",
    "quadrature_spacing",
    "cluster_sums",
    "voronoi_centroids",
    "lloyd_steps",
    "PIECE_EDGE",
]

# Edge bound of the refinement pieces that are grouped into quadrature points, relative to
# the quadrature spacing: each point gathers about five pieces.
PIECE_EDGE = 0.85
# Area of a point cloud's Voronoi pieces, in quadrature cells: about five per point too.
POINT_PIECE_AREA = 0.2


@dataclass(frozen=True)
class Quadrature:
    """A discrete probability measure supported on (or next to) a surface.

    Attributes
    ----------
    points : (m, 3) float array
        Quadrature points y_j.
    masses : (m,) float array
        Their masses q_j, non-negative, summing to 1 (area fractions).
    normals : (m, 3) float array
        Unit area-weighted mean normal of the surface each point stands for.
    spacing : float
        Typical distance between neighbouring points, sqrt(area / m).
    """

    points: np.ndarray
    masses: np.ndarray
    normals: np.ndarray
    spacing: float

    @property
    def size(self) -> int:
        """Number of quadrature points m."""
        return len(self.masses)


def quadrature_spacing(area: float, m: int) -> float:
    """Side of a square of area ``area / m``: the grid spacing that gives ``m`` points."""
    return float(np.sqrt(area / m))


def grid_quadrature(m: int, width: float = 1.0, height: float = 1.0) -> Quadrature:
    """Cell centres of a regular grid of about ``m`` near-square cells on [0, w] x [0, h].

    Parameters
    ----------
    m : int
        Requested number of points.
    width, height : float
        The rectangle's sides; the grid has round(w / s) x round(h / s) cells,
        s = sqrt(w h / m).

    Returns
    -------
    Quadrature
        Equal masses at the cell centres, z = 0.

    Examples
    --------
    >>> q = grid_quadrature(32, 2.0, 1.0)
    >>> q.size, float(q.masses.sum())
    (32, 1.0)
    """
    m = positive_int(m, "m")
    side = np.sqrt(width * height / m)
    columns, rows = max(int(round(width / side)), 1), max(int(round(height / side)), 1)
    gx, gy = np.meshgrid(
        (np.arange(columns) + 0.5) * (width / columns),
        (np.arange(rows) + 0.5) * (height / rows),
        indexing="xy",
    )
    count = columns * rows
    points = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(count)])
    return Quadrature(
        points=points,
        masses=np.full(count, 1.0 / count),
        normals=np.tile([0.0, 0.0, 1.0], (count, 1)),
        spacing=quadrature_spacing(width * height, count),
    )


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
    return grid_quadrature(m, 1.0, 1.0)


def _cluster_by_grid(local: np.ndarray, normals: np.ndarray, areas: np.ndarray, cell: float) -> np.ndarray:
    # grid cells, each split in two by the side its pieces face relative to the cell's mean
    # normal: the two sides of a part thinner than a cell stay apart, smooth cells are whole
    if _kernels.AVAILABLE:
        return _kernels.grid_clusters(local, normals, areas, cell)
    cells = np.floor(local / cell).astype(np.int64)
    cells -= cells.min(axis=0)
    extent = cells.max(axis=0) + 1
    keys = cells[:, 0] + extent[0] * (cells[:, 1] + extent[1] * cells[:, 2])
    _, cluster = np.unique(keys, return_inverse=True)
    cluster = cluster.ravel()
    mean_normal = cluster_sums(cluster, areas, normals, int(cluster.max()) + 1)
    back = np.einsum("ij,ij->i", normals, mean_normal[cluster]) < 0
    # renumber the (cell, side) pairs densely: a running count over the occupied ones
    split = 2 * cluster + back
    occupied = np.zeros(2 * len(mean_normal), dtype=bool)
    occupied[split] = True
    return (np.cumsum(occupied) - 1)[split]


def cluster_sums(labels: np.ndarray, weights: np.ndarray, values: np.ndarray, count: int) -> np.ndarray:
    """Weighted sums of rows per cluster: ``out[c] = sum(weights[i] * values[i] for labels[i] == c)``.

    Parameters
    ----------
    labels : (p,) int array
        Cluster of each row, in [0, count).
    weights : (p,) float array
    values : (p, d) float array
    count : int
        Number of clusters.

    Returns
    -------
    (count, d) float array
    """
    return np.column_stack(
        [
            np.bincount(labels, weights=weights * values[:, axis], minlength=count)
            for axis in range(values.shape[1])
        ]
    )


def voronoi_centroids(points: np.ndarray, quad_points: np.ndarray, quad_masses: np.ndarray) -> np.ndarray:
    """Mass centroid of each point's Voronoi cell in a quadrature (one Lloyd step).

    Parameters
    ----------
    points : (n, 3) float array
    quad_points : (m, 3) float array
    quad_masses : (m,) float array

    Returns
    -------
    (n, 3) float array
        The centroids; a point whose cell holds no mass keeps its position.
    """
    _, owner = cKDTree(points).query(quad_points, k=1, workers=query_workers(len(quad_points)))
    return _cell_centroids(points, owner, quad_points, quad_masses)


# Neighbours a point's own cluster (or cell) is compared with in a Lloyd step before the
# few pieces they cannot decide go to a tree search.
_LISTED_CLUSTERS = 7


def lloyd_steps(
    points: np.ndarray,
    quad_points: np.ndarray,
    quad_masses: np.ndarray,
    steps: int,
    *,
    held: np.ndarray | None = None,
) -> np.ndarray:
    """``steps`` Lloyd steps: each point moved to the mass centroid of its Voronoi cell in a
    quadrature, as :func:`voronoi_centroids` repeated, optionally around points that stay.

    From the second step on, each quadrature point's nearest point is looked for among the
    one that owned it and that one's nearest neighbours, and searched for in the KD-tree only
    where the triangle inequality cannot rule out the others (the same owners, but at exact
    ties, for a fraction of the search).

    Parameters
    ----------
    points : (n, d) float array
    quad_points : (m, d) float array
    quad_masses : (m,) float array
    steps : int
    held : (h, d) float array, optional
        Points that own cells but do not move.

    Returns
    -------
    (n, d) float array
    """
    moving = np.array(points, dtype=np.float64)
    fixed = np.empty((0, moving.shape[1])) if held is None else np.asarray(held, dtype=np.float64)
    owner = None
    for _ in range(steps):
        everyone = np.vstack([moving, fixed]) if len(fixed) else moving
        tree = cKDTree(everyone)
        if owner is None or not _kernels.AVAILABLE or len(everyone) <= _LISTED_CLUSTERS + 1:
            owner = tree.query(quad_points, k=1, workers=query_workers(len(quad_points)))[1]
        else:
            distance, nearest = tree.query(
                everyone, k=_LISTED_CLUSTERS + 1, workers=query_workers(len(everyone))
            )
            owner = _kernels.nearest_listed(
                quad_points, None, 0.0, everyone, None, owner, nearest[:, 1:], distance[:, -1]
            )
            search = np.flatnonzero(owner < 0)
            if len(search):
                owner[search] = tree.query(quad_points[search], k=1, workers=query_workers(len(search)))[1]
        moving = _cell_centroids(everyone, owner, quad_points, quad_masses)[: len(moving)]
    return moving


def _cell_centroids(
    points: np.ndarray, owner: np.ndarray, quad_points: np.ndarray, quad_masses: np.ndarray
) -> np.ndarray:
    # each point's cell's mass centroid, given the owner of every quadrature point; a point
    # whose cell holds no mass keeps its position
    mass = np.bincount(owner, weights=quad_masses, minlength=len(points))
    sums = cluster_sums(owner, quad_masses, quad_points, len(points))
    centroids = np.array(points, dtype=np.float64)
    has_mass = mass > 0
    centroids[has_mass] = sums[has_mass] / mass[has_mass, None]
    return centroids


def _merge(
    centroids: np.ndarray, areas: np.ndarray, piece_normals: np.ndarray, cluster: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    # area centroids, areas and mean normals of the clusters that hold area, and each
    # piece's cluster renumbered among those
    count = int(cluster.max()) + 1
    if _kernels.AVAILABLE:
        mass, point_sums, normal_sums = _kernels.cluster_totals(
            cluster, areas, centroids, piece_normals, count
        )
    else:
        mass = np.bincount(cluster, weights=areas, minlength=count)
        point_sums = cluster_sums(cluster, areas, centroids, count)
        normal_sums = cluster_sums(cluster, areas, piece_normals, count)
    keep = mass > 0
    points = point_sums[keep] / mass[keep, None]
    normals = normal_sums[keep]
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), np.finfo(float).tiny)
    return points, mass[keep], normals, (np.cumsum(keep) - 1)[cluster]


# Of the grid cells a surface crosses, the share that holds a piece's centroid (the surface
# clips the corners of the others), at PIECE_EDGE 0.85.
_CELLS_HIT = 0.88


def _cluster_pieces(
    centroids: np.ndarray,
    areas: np.ndarray,
    piece_normals: np.ndarray,
    m: int,
    spacing: float,
    lloyd_steps: int,
    frame: tuple[np.ndarray, np.ndarray] | None = None,
    faces: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # the grid is laid in the pieces' principal frame (or the given one: the frame of the
    # faces the pieces split), so it turns with the surface
    origin, axes = frame or principal_frame(centroids, areas)
    local = (centroids - origin) @ axes.T
    # a surface of area A crosses A * mean(|n_x| + |n_y| + |n_z|) / c^2 cells of side c;
    # over the faces (areas, normals) the pieces split when given, the same sum
    weights, directions = (areas, piece_normals) if faces is None else faces
    crossing = float(weights @ np.abs(directions @ axes.T).sum(axis=1)) / float(weights.sum())
    cell = spacing * np.sqrt(_CELLS_HIT * crossing)
    for _ in range(3):
        cluster = _cluster_by_grid(local, piece_normals, areas, cell)
        count = int(cluster.max()) + 1
        if abs(count - m) <= 0.05 * m:
            break
        cell *= np.sqrt(count / m)
    points, mass, normals, cluster = _merge(centroids, areas, piece_normals, cluster)
    # Lloyd steps in position and normal (normals scaled by the spacing): pieces join the
    # nearest cluster on their own side of a thin part or a crease
    for _ in range(lloyd_steps):
        features = np.hstack([points, spacing * normals])
        tree = cKDTree(features)
        if _kernels.AVAILABLE and len(points) > _LISTED_CLUSTERS + 1:
            # each piece compares its own cluster with the clusters nearest to it; where
            # the triangle inequality cannot rule out the others (under 1 % of the pieces)
            # the tree is searched: the assignment of a search of all but at exact ties
            distance, nearest = tree.query(features, k=_LISTED_CLUSTERS + 1, workers=query_workers())
            cluster = _kernels.nearest_listed(
                centroids, piece_normals, spacing, points, normals, cluster, nearest[:, 1:], distance[:, -1]
            )
            search = np.flatnonzero(cluster < 0)
        else:
            # a piece nearer its own cluster than half the distance from that cluster to
            # the next one has no nearer cluster: only the others (about half) are searched
            gap = tree.query(features, k=2, workers=query_workers())[0][:, 1]
            offset = np.hstack([centroids - points[cluster], spacing * (piece_normals - normals[cluster])])
            search = np.flatnonzero(np.einsum("ij,ij->i", offset, offset) >= (0.5 * gap[cluster]) ** 2)
            cluster = cluster.copy()
        if len(search):
            wanted = np.hstack([centroids[search], spacing * piece_normals[search]])
            cluster[search] = tree.query(wanted, k=1, workers=query_workers())[1]
        points, mass, normals, cluster = _merge(centroids, areas, piece_normals, cluster)
    return points, mass, normals


# Pieces of less than this share of a quadrature cell's area (those of a needle face's
# strips, of specks) are left out of the quadrature: alone in a grid cell each would be a
# point of no mass, and a needle's length of them would crowd out the real points
_NEGLIGIBLE = 1e-6


def _without_negligible(refined: RefinedSurface, cell_area: float) -> RefinedSurface:
    # the refinement without its pieces of negligible area (the masses are normalised after)
    keep = refined.areas >= _NEGLIGIBLE * cell_area
    if keep.all():
        return refined
    return RefinedSurface(
        centroids=refined.centroids[keep],
        areas=refined.areas[keep],
        parent_face=refined.parent_face[keep],
        max_edge=refined.max_edge,
    )


def surface_quadrature(
    surface: Surface | PointSurface, m: int, *, refined: RefinedSurface | None = None, lloyd_steps: int = 1
) -> Quadrature:
    """Even, area-weighted quadrature of a surface with about ``m`` points.

    Parameters
    ----------
    surface : Surface or PointSurface
        A mesh, or a point cloud (see :func:`point_quadrature`).
    m : int
        Target number of points; the result has m within about 10 %.
    refined : RefinedSurface, optional
        A refinement of ``surface`` with edges at most ``PIECE_EDGE`` quadrature spacings;
        built here when not given (meshes only).

    Returns
    -------
    Quadrature
        Masses are the exact areas (over the total) of the surface pieces in each cluster,
        points their area centroids, normals their mean normals.

    Notes
    -----
    Pieces are first grouped by grid cell and orientation, then regrouped by ``lloyd_steps``
    Lloyd steps in (position, spacing * normal) space, which evens out the clusters. The
    grid cell follows from the count of cells the surface crosses (more per unit area
    where it runs diagonally to the grid, so the cell is not simply sqrt(area / m)),
    corrected by up to two secant steps where the count of clusters is more than 5 % off ``m``.

    Examples
    --------
    >>> from surfwbn.mesh.surface import unit_square
    >>> q = surface_quadrature(unit_square(), 400)
    >>> bool(abs(q.masses.sum() - 1) < 1e-12)
    True
    """
    if isinstance(surface, PointSurface):
        return point_quadrature(surface, m, lloyd_steps=lloyd_steps)
    if surface.planar_extent is not None:
        return grid_quadrature(m, *surface.planar_extent)
    m = positive_int(m, "m")
    spacing = quadrature_spacing(surface.area, m)
    if refined is None:
        refined = refine(surface, PIECE_EDGE * spacing)
    if len(refined.areas) < m:
        raise ValueError(f"the refinement has {len(refined.areas)} triangles, fewer than m = {m}")
    refined = _without_negligible(refined, surface.area / m)
    piece_normals = surface.face_normals[refined.parent_face]
    # the pieces' frame is their faces' (same centroid, same axes to rounding), from the
    # faces rather than their many pieces
    frame = principal_frame(surface.corners.mean(axis=1), surface.face_areas)
    points, mass, normals = _cluster_pieces(
        refined.centroids,
        refined.areas,
        piece_normals,
        m,
        spacing,
        lloyd_steps,
        frame,
        faces=(surface.face_areas, surface.face_normals),
    )
    masses = mass / mass.sum()
    return Quadrature(
        points=points, masses=masses, normals=normals, spacing=quadrature_spacing(surface.area, len(masses))
    )


def point_quadrature(surface: PointSurface, m: int, *, lloyd_steps: int = 1) -> Quadrature:
    """Even, area-weighted quadrature of a point cloud's surface with about ``m`` points.

    A raw scan is a random point set, dense in places and sparse in others; used as it is,
    the samples would fit its clumps. Each point's tangent-plane Voronoi cell is cut into
    pieces of about a fifth of a quadrature cell (:func:`~surfwbn.pointcloud.voronoi_pieces`;
    the cells tile the surface, so the pieces carry the true area whatever the density);
    the pieces are grouped by a regular grid and Lloyd steps exactly as a mesh's
    refinement is (:func:`surface_quadrature`), and each group's area centroid is moved
    onto the MLS surface (:func:`~surfwbn.pointcloud.mls_project`), whose normal it takes.

    Parameters
    ----------
    surface : PointSurface
    m : int
        Target number of points (within about 10 %).
    lloyd_steps : int

    Returns
    -------
    Quadrature
        Masses are the areas of the pieces in each group over the total.

    Examples
    --------
    >>> from surfwbn.pointcloud import make_point_surface
    >>> rng = np.random.default_rng(0)
    >>> p = rng.normal(size=(4000, 3)); p /= np.linalg.norm(p, axis=1, keepdims=True)
    >>> q = point_quadrature(make_point_surface(p, p), 2000)
    >>> bool(abs(q.masses.sum() - 1) < 1e-12), bool(abs(q.size - 2000) < 200)
    (True, True)
    """
    m = positive_int(m, "m")
    spacing = quadrature_spacing(surface.area, m)
    # pieces per point so that each covers about POINT_PIECE_AREA quadrature cells
    wanted = np.clip(surface.area_elements / (POINT_PIECE_AREA * spacing**2), 4, 64)
    pieces = voronoi_pieces(
        surface.points, surface.normals, surface.tree, wanted, noise=surface.noise_ratio, holes=surface.holes
    )
    piece_normals = surface.normals[pieces.owner]
    points, mass, normals = _cluster_pieces(
        pieces.centroids, pieces.areas, piece_normals, m, spacing, lloyd_steps
    )
    on_surface = mls_project(surface, points, normals=normals)
    masses = mass / mass.sum()
    return Quadrature(
        points=on_surface.points,
        masses=masses,
        normals=on_surface.normals,
        spacing=quadrature_spacing(surface.area, len(masses)),
    )
