"""The surface of a point cloud: its points, normals and area elements, and the builder.

:func:`make_point_surface` cleans a scan (:mod:`.clean`), estimates its normals where none
are given, and measures the area element of each point (:mod:`.areas`); the surface itself
is the MLS surface of those points and normals (:mod:`.mls`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .._validate import points_array
from ..progress import stage
from .areas import HoleDisks, find_holes, voronoi_pieces
from .clean import _CLEAN_RATIO, _NOISY_RATIO, first_copies, noise_ratio, outlier_mask
from .orient import orient_normals

__all__ = ["PointSurface", "make_point_surface", "estimate_normals", "MIN_POINTS"]

#: Fewest distinct points a point-set surface is built from.
MIN_POINTS = 16


@dataclass(frozen=True)
class PointSurface:
    """The surface of a point cloud: points, unit normals, area elements and a KD-tree.

    Attributes
    ----------
    points : (n_p, 3) float array
        Distinct input points (exact duplicates removed).
    normals : (n_p, 3) float array
        Unit normals, consistently oriented.
    area_elements : (n_p,) float array
        Area of each point's Voronoi cell in its tangent plane (length units squared).
    area : float
        Total area, the sum of the area elements.
    tree : scipy.spatial.cKDTree
        Over ``points``, built once for the MLS neighbourhoods and density look-ups.
    neighbours : int
        Points in each MLS neighbourhood (the kernel radius is the distance to the
        farthest of them, so it adapts to the local density).
    duplicates_removed : int
        Input points dropped as exact copies of another.
    outliers_removed : int
        Input points dropped as outliers (:func:`outlier_mask`).
    noise_ratio : float
        The scan's :func:`noise_ratio`, which sets the default neighbourhoods.
    normals_estimated : bool
        Whether the normals were estimated (open3d) rather than read.
    source_index : (n_p,) int array or None
        Index of each point in the input cloud (duplicates and outliers dropped), so
        that per-point values given for the input can follow; None when the points are
        the input.
    source_size : int or None
        Number of input points.
    holes : HoleDisks or None
        The scan's holes (:func:`find_holes`), which the area elements leave out.
    """

    points: np.ndarray
    normals: np.ndarray
    area_elements: np.ndarray
    area: float
    tree: cKDTree = field(repr=False)
    neighbours: int = 16
    duplicates_removed: int = 0
    outliers_removed: int = 0
    noise_ratio: float = 0.0
    normals_estimated: bool = False
    source_index: np.ndarray | None = field(default=None, repr=False)
    source_size: int | None = None
    holes: HoleDisks | None = field(default=None, repr=False)

    planar_square = False  # the regular-grid special cases are mesh-only features
    planar_extent = None

    @property
    def size(self) -> int:
        """Number of points."""
        return len(self.points)


#: Neighbours per point in the graph the orientation spreads over. Fewer than a noisy scan's
#: plane fits take (up to 60): a wider graph joins the two sides of a part thinner than its
#: reach, and the orientation crossing there flips a whole patch (the bunny's ear).
ORIENT_NEIGHBOURS = 16


def estimate_normals(points: np.ndarray, *, neighbours: int = 30) -> np.ndarray:
    """Unit normals of a point cloud, consistently oriented, pointing outwards overall.

    Open3D fits a plane to each point's ``neighbours`` nearest points (PCA) and propagates
    one orientation over a minimum spanning tree of the tangent planes of each point's
    nearest :data:`ORIENT_NEIGHBOURS` (``orient_normals_consistent_tangent_plane``, after
    Hoppe et al. 1992); where that fails (its triangulation does on co-planar or
    co-circular points), :func:`~surfwbn.pointcloud.orient_normals` propagates it over the
    k-NN graph instead.
    The whole set is then flipped if needed so that normals point away from the centroid
    on average.

    Parameters
    ----------
    points : (n, 3) float array
    neighbours : int
        Points per plane fit.

    Returns
    -------
    (n, 3) float array

    Raises
    ------
    ValueError
        If open3d is not installed or some normal cannot be estimated.
    """
    try:
        import open3d as o3d
    except ImportError:
        raise ValueError(
            "the point cloud has no normals and open3d, which estimates them, is not installed "
            "(pip install 'surfwbn[open3d]')"
        ) from None
    k = int(min(neighbours, len(points) - 1))
    orient_k = int(min(k, ORIENT_NEIGHBOURS))
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=k))
    unoriented = np.array(cloud.normals, dtype=np.float64)
    try:
        cloud.orient_normals_consistent_tangent_plane(orient_k)
        normals = np.asarray(cloud.normals, dtype=np.float64)
    except RuntimeError:
        # its triangulation fails on co-planar or co-circular points (Qhull precision
        # errors): the spanning tree over the k-NN graph needs none
        normals = None
    length = np.linalg.norm(unoriented if normals is None else normals, axis=1)
    bad = ~np.isfinite(length) | (length < 0.5)
    if bad.any():
        raise ValueError(f"normals could not be estimated at {int(bad.sum())} of {len(points)} points")
    if normals is None:
        normals = orient_normals(points, unoriented / length[:, None], neighbours=orient_k)
    else:
        normals /= length[:, None]
    if np.einsum("ij,ij->", normals, points - points.mean(axis=0)) < 0:
        normals = -normals
    return normals


def _neighbourhoods(ratio: float) -> tuple[int, int]:
    # MLS and normal-estimation neighbourhoods: small on clean scans (detail), large on
    # noisy ones (a fit over k points averages the noise down by about sqrt(k)); 16 points
    # per MLS fit on a clean scan follow the curvature of its sparse parts
    t = float(np.clip((ratio - _CLEAN_RATIO) / (_NOISY_RATIO - _CLEAN_RATIO), 0.0, 1.0))
    return int(round(16 + t * (128 - 16))), int(round(30 + t * (60 - 30)))


def make_point_surface(
    points: object,
    normals: object = None,
    *,
    neighbours: int | None = None,
    normal_neighbours: int | None = None,
    remove_outliers: bool = True,
) -> PointSurface:
    """Validate a point cloud and build its :class:`PointSurface`.

    Parameters
    ----------
    points : (n, 3) float array_like
        All finite. Exact duplicates are dropped (the first copy is kept).
    normals : (n, 3) float array_like, optional
        Normals (any length but zero, one orientation); estimated and oriented with
        :func:`estimate_normals` when omitted.
    neighbours : int, optional
        Points per MLS neighbourhood. By default 16 on a clean scan, rising to 128 with
        the :func:`noise_ratio` (0.2 to 0.6).
    normal_neighbours : int, optional
        Points per plane fit when normals are estimated: by default 30, rising to 60 with
        the noise likewise.
    remove_outliers : bool
        Drop the points :func:`outlier_mask` flags before anything else is estimated.

    Returns
    -------
    PointSurface

    Raises
    ------
    ValueError
        If the cloud is empty, has NaN or infinite coordinates, fewer than
        :data:`MIN_POINTS` distinct points, all points on one line, zero or non-finite
        normals, or normals that cannot be estimated.

    Examples
    --------
    >>> g = np.stack(np.meshgrid(np.arange(20.0), np.arange(20.0)), -1).reshape(-1, 2)
    >>> plane = make_point_surface(np.column_stack([g, np.zeros(400)]), np.tile([0, 0, 1.0], (400, 1)))
    >>> bool(abs(np.median(plane.area_elements) - 1.0) < 1e-2)  # unit cells of the grid
    True
    """
    array = np.asarray(points, dtype=np.float64)
    if array.size == 0:
        raise ValueError("the point cloud has no points")
    array = points_array(array, "points")
    first = first_copies(array)
    duplicates = len(array) - len(first)
    distinct = array[first]
    if len(distinct) < MIN_POINTS:
        extra = f" ({duplicates} duplicates removed)" if duplicates else ""
        raise ValueError(
            f"the point cloud has {len(distinct)} distinct points{extra}, fewer than the "
            f"{MIN_POINTS} a surface needs"
        )
    spread = np.linalg.svd(distinct - distinct.mean(axis=0), compute_uv=False)
    if spread[1] <= 1e-9 * spread[0]:
        raise ValueError(f"all {len(distinct)} distinct points are collinear: no surface to sample")
    outliers = outlier_mask(distinct) if remove_outliers else np.zeros(len(distinct), dtype=bool)
    first, distinct = first[~outliers], distinct[~outliers]
    tree = cKDTree(distinct)
    ratio = noise_ratio(distinct, tree)
    auto_neighbours, auto_normal_neighbours = _neighbourhoods(ratio)
    neighbours = auto_neighbours if neighbours is None else int(neighbours)
    normal_neighbours = auto_normal_neighbours if normal_neighbours is None else int(normal_neighbours)
    if normals is None:
        with stage("normals"):
            unit = estimate_normals(distinct, neighbours=normal_neighbours)
        estimated = True
    else:
        given = np.asarray(normals, dtype=np.float64)
        if given.shape != array.shape:
            raise ValueError(f"normals must have shape {array.shape} like the points, got {given.shape}")
        given = given[first]
        length = np.linalg.norm(given, axis=1)
        bad = ~np.isfinite(length) | (length <= 0)
        if bad.any():
            raise ValueError(f"{int(bad.sum())} normals are zero, NaN or infinite")
        unit = given / length[:, None]
        estimated = False
    with stage("area elements"):
        holes = find_holes(distinct, unit, tree, noise=ratio)
        pieces = voronoi_pieces(distinct, unit, tree, noise=ratio, holes=holes)
    area_elements = np.bincount(pieces.owner, weights=pieces.areas, minlength=len(distinct))
    return PointSurface(
        points=distinct,
        normals=unit,
        area_elements=area_elements,
        area=float(area_elements.sum()),
        tree=tree,
        neighbours=int(min(neighbours, len(distinct))),
        duplicates_removed=int(duplicates),
        outliers_removed=int(outliers.sum()),
        noise_ratio=ratio,
        normals_estimated=estimated,
        source_index=first,
        source_size=len(array),
        holes=holes,
    )
