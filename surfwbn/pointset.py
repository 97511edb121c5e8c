"""Point-set surfaces: a scan's points and normals, their area elements, and MLS projection.

A point cloud stands for the smooth surface defined by moving least squares (MLS) over its
points and normals. Each point carries the area element it represents, its Voronoi cell in
its tangent plane (the paper, Section 4: "rho_k is set as the normalized area element at the
point y^k"); the cells tile the surface whatever the density of the scan, so a scan ten
times denser in one place still describes the uniform area measure. The surface itself is
the algebraic point set surface (APSS) of Guennebaud and Gross: locally a sphere (a plane
where flat) fitted to the nearby points and normals, onto which points are projected.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from . import _kernels
from ._threads import query_workers
from ._validate import points_array

__all__ = [
    "PointSurface",
    "make_point_surface",
    "outlier_mask",
    "noise_ratio",
    "estimate_normals",
    "tangent_frames",
    "voronoi_pieces",
    "VoronoiPieces",
    "find_holes",
    "HoleDisks",
    "mls_project",
    "MLSProjection",
    "MIN_POINTS",
]

#: Fewest distinct points a point-set surface is built from.
MIN_POINTS = 16

# neighbours of the tangent-plane Voronoi cells and the wedges that measure them
_VORONOI_NEIGHBOURS = 20
_VORONOI_REACH = 8
# an angular gap between neighbours wider than this may mark a point on a border
_BORDER_GAP = np.pi / 2
_BORDER_REACH = 4.0
# points in such a gap that may bound a cell
_GAP_NEIGHBOURS = 12
# an empty disk touching a point wider than this many spacings of the points around: a hole
_BORDER_EMPTY = 1.5
# a hole's empty disks: touching a point, wider than this many spacings of the points
# around them (the point's and those bounding the disk), among this many neighbours
_HOLE_EMPTY = 1.2
_HOLE_NEIGHBOURS = 80
# lying on the surface: the centre within this fraction of the radius of the plane of the
# nearest points
_HOLE_FLAT = 0.4
_HOLE_NEAREST = 12
# together, in squared radii over squared spacings, more than a random scan's gaps reach
_HOLE_MASS = 30.0
# cells end this many spacings short of the disks, which touch the rim's points: a
# uniform random square of 3000 points then has 0.997 of its area (four seeds; 1.019 with
# half a spacing)
_HOLE_MARGIN = 0.25
# most a neighbour's distance in the tangent plane is stretched to its length on the surface
_MAX_STRETCH = 1.5
# noise ratios of a clean and of a noisy scan, between which the neighbourhoods grow
_CLEAN_RATIO = 0.2
_NOISY_RATIO = 0.6
_ANGLES = 64
# largest (points x angles x neighbours) block the numpy code computes at once (memory)
_CHUNK = 4_000_000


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


def tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents per normal, completing a right-handed orthonormal frame.

    Parameters
    ----------
    normals : (n, 3) float array
        Unit normals.

    Returns
    -------
    t1, t2 : (n, 3) float arrays
        With ``t1 x t2 = normal``.
    """
    # cross with the coordinate axis least aligned with the normal
    axis = np.zeros_like(normals)
    axis[np.arange(len(normals)), np.argmin(np.abs(normals), axis=1)] = 1.0
    t1 = np.cross(normals, axis)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(normals, t1)


def estimate_normals(points: np.ndarray, *, neighbours: int = 30) -> np.ndarray:
    """Unit normals of a point cloud, consistently oriented, pointing outwards overall.

    Open3D fits a plane to each point's ``neighbours`` nearest points (PCA) and propagates
    one orientation over a minimum spanning tree of the tangent planes
    (``orient_normals_consistent_tangent_plane``, after Hoppe et al. 1992); the whole set
    is then flipped if needed so that normals point away from the centroid on average.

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
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=k))
    cloud.orient_normals_consistent_tangent_plane(k)
    normals = np.asarray(cloud.normals, dtype=np.float64)
    length = np.linalg.norm(normals, axis=1)
    bad = ~np.isfinite(length) | (length < 0.5)
    if bad.any():
        raise ValueError(f"normals could not be estimated at {int(bad.sum())} of {len(points)} points")
    normals /= length[:, None]
    if np.einsum("ij,ij->", normals, points - points.mean(axis=0)) < 0:
        normals = -normals
    return normals


@dataclass(frozen=True)
class VoronoiPieces:
    """Each point's tangent-plane Voronoi cell, cut into small pieces.

    Attributes
    ----------
    centroids : (n_q, 3) float array
        Position of each piece, in the tangent plane of its point.
    areas : (n_q,) float array
        Area of each piece; per point they sum to its area element.
    owner : (n_q,) int array
        Point each piece belongs to.
    """

    centroids: np.ndarray
    areas: np.ndarray
    owner: np.ndarray


def _empty_radii(planar: np.ndarray, half_square: np.ndarray, directions: np.ndarray) -> np.ndarray:
    # radial extent of the cell {x : x . q_j <= |q_j|^2 / 2 for all j} along each direction,
    # which is also the radius of the widest empty disk touching the point with its centre
    # in that direction; (b, A)
    if _kernels.AVAILABLE:
        return _kernels.empty_radii(planar, half_square, directions)
    out = np.empty((len(planar), len(directions)))
    step = max(1, _CHUNK // max(1, len(directions) * planar.shape[1]))
    for start in range(0, len(planar), step):
        rows = slice(start, start + step)
        reach = np.einsum("bkd,ad->bak", planar[rows], directions)
        with np.errstate(divide="ignore", invalid="ignore"):
            limit = np.where(reach > 0, half_square[rows, None, :] / reach, np.inf)
        out[rows] = limit.min(axis=2)
    return out


def _cell_radii(planar: np.ndarray, half_square: np.ndarray, radius: np.ndarray, directions: np.ndarray):
    # the cell's radial extent along each direction, capped by the disk; (b, A)
    return np.minimum(_empty_radii(planar, half_square, directions), radius[:, None])


def _directions(angles: int) -> np.ndarray:
    # unit vectors through the middles of ``angles`` equal wedges; (A, 2)
    theta = (np.arange(angles) + 0.5) * (2 * np.pi / angles)
    return np.column_stack([np.cos(theta), np.sin(theta)])


def _widest_gap(planar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # widest angle between consecutive neighbours around each point, and its middle
    angle = np.sort(np.arctan2(planar[..., 1], planar[..., 0]), axis=1)
    gaps = np.diff(np.concatenate([angle, angle[:, :1] + 2 * np.pi], axis=1), axis=1)
    rows = np.arange(len(planar))
    widest = np.argmax(gaps, axis=1)
    return gaps[rows, widest], angle[rows, widest] + 0.5 * gaps[rows, widest]


def _unfold(planar: np.ndarray, height: np.ndarray) -> np.ndarray:
    # neighbours in the tangent plane at their length sqrt(r^2 + h^2) over it (to first
    # order, the length on the surface): the orthogonal projection shortens them where
    # the surface curves or the normal tilts, and shrinks the cells
    length = np.maximum(np.hypot(planar[..., 0], planar[..., 1]), np.finfo(float).tiny)
    stretch = np.minimum(np.sqrt(1.0 + (height / length) ** 2), _MAX_STRETCH)
    return planar * stretch[..., None]


def _clean_weight(noise: float) -> float:
    # how much of the neighbours' heights over the tangent plane is the surface's: all of it
    # on a clean scan (noise ratio below 0.2), less up to 0.6, none above (mostly noise)
    return 1.0 - float(np.clip((noise - _CLEAN_RATIO) / (_NOISY_RATIO - _CLEAN_RATIO), 0.0, 1.0))


def _tangent_offsets(
    points: np.ndarray,
    normals: np.ndarray,
    frames: tuple[np.ndarray, np.ndarray],
    rows: np.ndarray,
    index: np.ndarray,
    clean: float,
) -> np.ndarray:
    # neighbours ``index`` (b, k) of points ``rows`` (b,) in their tangent planes, unfolded
    # by ``clean`` times their heights; (b, k, 2)
    t1, t2 = frames
    offset = points[index] - points[rows, None, :]
    planar = np.stack(
        [np.einsum("ikd,id->ik", offset, t1[rows]), np.einsum("ikd,id->ik", offset, t2[rows])], axis=-1
    )
    return _unfold(planar, clean * np.einsum("ikd,id->ik", offset, normals[rows]))


@dataclass(frozen=True)
class HoleDisks:
    """Empty disks that cover a scan's holes, found by :func:`find_holes`.

    Attributes
    ----------
    centres : (h, 3) float array
        Centre of each disk, in the tangent plane of the point it touches.
    radii : (h,) float array
        Radius of each disk less the margin the cells keep from it (length units).
    normals : (h, 3) float array
        Unit normal of each disk's plane.
    holes : int
        Number of holes, the groups of overlapping disks the disks come from.
    """

    centres: np.ndarray
    radii: np.ndarray
    normals: np.ndarray
    holes: int

    @property
    def size(self) -> int:
        """Number of disks."""
        return len(self.radii)


def _no_holes() -> HoleDisks:
    return HoleDisks(centres=np.zeros((0, 3)), radii=np.zeros(0), normals=np.zeros((0, 3)), holes=0)


def find_holes(
    points: np.ndarray, normals: np.ndarray, tree: cKDTree, *, noise: float = 0.0, block: int = 20_000
) -> HoleDisks:
    r"""The holes of a scan: regions, inside the surface, where no point lies.

    A random scan leaves gaps of its own; a hole is told from them as a whole, not at one
    point. Each point's widest empty disk in its tangent plane (among 80 neighbours, its
    centre in the direction the point's cell reaches farthest, its diameter within the
    neighbourhood) is kept if its radius R exceeds 1.2 times the spacing s of the points
    around (the point's and, where larger, that of the points on the disk's side within
    2 R: a sparser region beside a denser one is no hole), and if its centre is within
    0.4 R of the plane of the 12 points nearest to it (a disk off the surface, beside a
    strongly curved part, is not). Disks whose centres are closer than half the sum of
    their radii belong to one empty region; a region whose disks' :math:`\sum (R / s)^2`
    reaches 30 is a hole. No group of a random scan's gaps did: at most 21 on scans of
    40000 points of spot, a sphere and fandisk and on the bunny away from its holes, each
    with a tenfold density step, three seeds each. The edges of parts thinner than the
    scan's spacing look like a border and are found as one (two places beside the cow's
    head, up to 68). Open borders are found too, as their disks reach out of the surface.

    Parameters
    ----------
    points : (n, 3) float array
    normals : (n, 3) float array
        Unit normals.
    tree : cKDTree
        Over ``points``.
    noise : float
        The scan's :func:`noise_ratio` (how far the neighbours' heights unfold them, as in
        :func:`voronoi_pieces`).
    block : int
        Points processed at once (memory).

    Returns
    -------
    HoleDisks
        The holes' disks, each less a quarter of a spacing: :func:`voronoi_pieces` ends
        cells there.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> flat = rng.uniform(size=(12000, 2))
    >>> flat = flat[np.linalg.norm(flat - 0.5, axis=1) > 0.1][:3000]  # a hole of radius 0.1
    >>> p = np.column_stack([flat, np.zeros(3000)])
    >>> holes = find_holes(p, np.tile([0, 0, 1.0], (3000, 1)), cKDTree(p))
    >>> bool((np.linalg.norm(holes.centres[:, :2] - 0.5, axis=1) < 0.1).any())  # and the border
    True
    """
    n = len(points)
    if n < _HOLE_NEAREST + 2:
        return _no_holes()
    frames = tangent_frames(normals)
    clean = _clean_weight(noise)
    directions = _directions(_ANGLES)
    near_count = int(min(_VORONOI_NEIGHBOURS, n - 1))
    wide_count = int(min(_HOLE_NEIGHBOURS, n - 1))
    # every point's spacing, and the points whose nearest neighbours leave a wide empty
    # disk (more neighbours only shrink it)
    spacing = np.empty(n)
    wide = []
    for start in range(0, n, block):
        rows = np.arange(start, min(start + block, n))
        distance, index = tree.query(points[rows], k=near_count + 1, workers=query_workers())
        spacing[rows] = distance[:, 1 : min(6, near_count) + 1].mean(axis=1)
        planar = _tangent_offsets(points, normals, frames, rows, index[:, 1:], clean)
        empty = _empty_radii(planar, 0.5 * np.einsum("ikd,ikd->ik", planar, planar), directions).max(axis=1)
        wide.append(rows[empty > _HOLE_EMPTY * spacing[rows]])
    wide = np.concatenate(wide)
    centres, radii, scales, owners = [], [], [], []
    for start in range(0, len(wide), block):
        rows = wide[start : start + block]
        distance, index = tree.query(points[rows], k=wide_count + 1, workers=query_workers())
        distance, index = distance[:, 1:], index[:, 1:]
        planar = _tangent_offsets(points, normals, frames, rows, index, clean)
        extent = _empty_radii(planar, 0.5 * np.einsum("ikd,ikd->ik", planar, planar), directions)
        best = np.argmax(extent, axis=1)
        # a disk is known empty only within the neighbourhood
        radius = np.minimum(extent[np.arange(len(rows)), best], 0.5 * distance[:, -1])
        u = directions[best]
        side = (np.einsum("ikd,id->ik", planar, u) > 0) & (distance < 2 * radius[:, None])
        scale = np.maximum(spacing[rows], np.where(side, spacing[index], 0.0).max(axis=1))
        keep = radius > _HOLE_EMPTY * scale
        t1, t2 = frames[0][rows[keep]], frames[1][rows[keep]]
        centres.append(points[rows[keep]] + radius[keep, None] * (u[keep, :1] * t1 + u[keep, 1:] * t2))
        radii.append(radius[keep])
        scales.append(scale[keep])
        owners.append(rows[keep])
    if not centres or not sum(len(r) for r in radii):
        return _no_holes()
    centre, radius = np.concatenate(centres), np.concatenate(radii)
    scale, owner = np.concatenate(scales), np.concatenate(owners)
    # on the surface: the centre near the plane (least-squares) of its nearest points
    _, nearest = tree.query(centre, k=_HOLE_NEAREST, workers=query_workers())
    around = points[nearest] - centre[:, None, :]
    mean = around.mean(axis=1)
    spread = around - mean[:, None, :]
    _, vectors = np.linalg.eigh(np.einsum("ikd,ike->ide", spread, spread))
    flat = np.abs(np.einsum("id,id->i", mean, vectors[:, :, 0])) < _HOLE_FLAT * radius
    centre, radius, scale, owner = centre[flat], radius[flat], scale[flat], owner[flat]
    if not len(radius):
        return _no_holes()
    # disks of one empty region, and the regions that are holes
    pairs = cKDTree(centre).query_pairs(float(radius.max()), output_type="ndarray")
    if len(pairs):
        apart = np.linalg.norm(centre[pairs[:, 0]] - centre[pairs[:, 1]], axis=1)
        pairs = pairs[apart < 0.5 * (radius[pairs[:, 0]] + radius[pairs[:, 1]])]
    links = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(radius),) * 2)
    _, region = connected_components(links, directed=False)
    mass = np.bincount(region, weights=(radius / scale) ** 2)
    hole = (mass[region] >= _HOLE_MASS) & (radius > _HOLE_MARGIN * scale)
    return HoleDisks(
        centres=centre[hole],
        radii=radius[hole] - _HOLE_MARGIN * scale[hole],
        normals=normals[owner[hole]],
        holes=int(len(np.unique(region[hole]))),
    )


def _hole_limits(
    points: np.ndarray,
    tree: cKDTree,
    frames: tuple[np.ndarray, np.ndarray],
    normals: np.ndarray,
    radius: np.ndarray,
    holes: HoleDisks,
    directions: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    # for the points whose cells may reach a hole's disk, the distance along each direction
    # at which the ray from the point enters the first disk; (n,) row of each point in the
    # limits, -1 if none, and the (rows, A) limits
    n = len(points)
    row = np.full(n, -1, dtype=np.int64)
    if not holes.size:
        return row, np.zeros((0, len(directions)))
    near = tree.query_ball_point(holes.centres, holes.radii + float(radius.max()))
    disk = np.repeat(np.arange(holes.size), [len(found) for found in near])
    point = np.concatenate([np.asarray(found, dtype=np.int64) for found in near])
    offset = holes.centres[disk] - points[point]
    reachable = np.linalg.norm(offset, axis=1) < holes.radii[disk] + radius[point]
    disk, point, offset = disk[reachable], point[reachable], offset[reachable]
    # the disk seen in the point's tangent plane (a disk far off that plane is not)
    c = np.column_stack(
        [np.einsum("id,id->i", offset, frames[0][point]), np.einsum("id,id->i", offset, frames[1][point])]
    )
    height = np.einsum("id,id->i", offset, normals[point])
    r = holes.radii[disk]
    outside = (np.abs(height) < r) & (np.einsum("id,id->i", c, c) > r**2)
    disk, point, c, r = disk[outside], point[outside], c[outside], r[outside]
    affected = np.unique(point)
    row[affected] = np.arange(len(affected))
    limits = np.full((len(affected), len(directions)), np.inf)
    # |t u - c| = r: t = u.c - sqrt((u.c)^2 - |c|^2 + r^2), ahead of the point
    along = c @ directions.T
    discriminant = along**2 - np.einsum("id,id->i", c, c)[:, None] + (r**2)[:, None]
    with np.errstate(invalid="ignore"):
        entry = np.where((along > 0) & (discriminant >= 0), along - np.sqrt(discriminant), np.inf)
    np.minimum.at(limits, row[point], entry)
    return row, limits


def voronoi_pieces(
    points: np.ndarray,
    normals: np.ndarray,
    tree: cKDTree,
    pieces: np.ndarray | int = 8,
    *,
    neighbours: int = _VORONOI_NEIGHBOURS,
    reach: int = _VORONOI_REACH,
    angles: int = _ANGLES,
    noise: float = 0.0,
    holes: HoleDisks | None = None,
    chunk: int = _CHUNK,
) -> VoronoiPieces:
    r"""Each point's Voronoi cell in its tangent plane, its area, cut into small pieces.

    The cell of point i among its ``neighbours`` nearest points q_j (in its tangent plane,
    in the direction of their projection and at their chord distance: a projection
    shortens them where the surface curves or the normal tilts) is star-shaped about i, with radial extent
    r(theta) = min_j (|q_j|^2 / 2) / (u_theta . q_j) over the neighbours in front
    (u_theta . q_j > 0), capped by the disk reaching the ``reach``-th neighbour; its area

    .. math::

        a_i = \frac{1}{2} \int_0^{2\pi} r(\theta)^2 \, d\theta
            \approx \frac{\pi}{A} \sum_{a=1}^{A} r(\theta_a)^2

    is taken over A = ``angles`` equal wedges. The wedges, split into rings of equal area
    and merged into sectors, are the pieces: about ``pieces`` of them per point, each at
    its area centroid. The cells tile the surface, so the areas follow the geometry and
    not the density of the points. Where the neighbours leave a wide angular gap, the
    points in it among four times as many neighbours, within a few spacings, bound the
    cell too (a sparser region beside a denser one). At the border of a scan, or of a
    hole, a wide gap remains, and the empty disk touching the point there is wider than
    the spacing of the points around; a ghost neighbour in its middle, one local spacing
    away, ends the cell half a spacing beyond the point. Cells also end where they would
    enter the disks of the scan's holes (:func:`find_holes`).

    Parameters
    ----------
    points : (n, 3) float array
    normals : (n, 3) float array
        Unit normals.
    tree : cKDTree
        Over ``points``.
    pieces : int or (n,) int array
        Pieces wanted per point (4 to ``4 * angles``).
    neighbours : int
        Neighbours bounding each cell.
    reach : int
        The disk that bounds a cell reaches this neighbour.
    angles : int
        Wedges per cell (a power of 2).
    noise : float
        The scan's :func:`noise_ratio`. The neighbours' heights over the tangent plane
        lengthen their distances on a clean scan (below 0.2), less so up to 0.6, and not
        at all above, where they are mostly noise.
    holes : HoleDisks, optional
        Disks the cells do not enter (:func:`find_holes`).
    chunk : int
        Largest (points x angles x neighbours) block computed at once (memory).

    Returns
    -------
    VoronoiPieces
    """
    n = len(points)
    k = int(min(neighbours, n - 1))
    _, index = tree.query(points, k=k + 1, workers=query_workers())
    index = index[:, 1:]
    frames = tangent_frames(normals)
    t1, t2 = frames
    # heights over the tangent plane: the surface's on a clean scan, mostly noise on a
    # noisy one, where they are let go
    clean = _clean_weight(noise)
    planar = _tangent_offsets(points, normals, frames, np.arange(n), index, clean)
    half_square = 0.5 * np.einsum("ikd,ikd->ik", planar, planar)
    ordered = np.sqrt(2.0 * np.sort(half_square, axis=1))
    radius = ordered[:, min(reach, k) - 1]
    spacing = ordered[:, : min(6, k)].mean(axis=1)
    gap, middle = _widest_gap(planar)
    # a wide gap among the nearest neighbours may also mean a denser region on one side:
    # the points in the gap (among four times as many neighbours) within a few local
    # spacings then bound the cell, as Voronoi neighbours; where they still leave a wide
    # gap with a wide empty disk in it, the point is on a border and gets a ghost neighbour
    # in the middle of that gap, one spacing away, which ends its cell half a spacing
    # beyond it
    extra = np.zeros((n, _GAP_NEIGHBOURS + 1, 2))
    extra_half_square = np.full((n, _GAP_NEIGHBOURS + 1), np.inf)
    candidate = np.flatnonzero(gap > _BORDER_GAP)
    if len(candidate):
        wide = int(min(4 * k, n - 1))
        _, far_index = tree.query(points[candidate], k=wide + 1, workers=query_workers())
        unfolded = _tangent_offsets(points, normals, frames, candidate, far_index[:, 1:], clean)
        x, y = unfolded[..., 0], unfolded[..., 1]
        turn = np.angle(np.exp(1j * (np.arctan2(y, x) - middle[candidate, None])))
        length = np.hypot(x, y)
        # within a few spacings of either point: a sparser region beside a dense one
        # is reached at its own spacing, a hole's far side only at the point's
        near = np.maximum(spacing[candidate, None], spacing[far_index[:, 1:]])
        inside = (np.abs(turn) < 0.5 * gap[candidate, None]) & (length < _BORDER_REACH * near)
        # the nearest _GAP_NEIGHBOURS points in the gap
        order = np.argsort(np.where(inside, length, np.inf), axis=1)[:, :_GAP_NEIGHBOURS]
        chosen = np.take_along_axis(inside, order, axis=1)
        gap_points = np.stack(
            [np.take_along_axis(x, order, axis=1), np.take_along_axis(y, order, axis=1)], axis=-1
        )
        # the widest gap left by the nearest neighbours and the points found in the gap
        # (points not found stand in at the nearest neighbour's direction)
        filler = np.where(chosen[..., None], gap_points, planar[candidate, :1, :])
        bounding = np.concatenate([planar[candidate], filler], axis=1)
        rest_gap, rest_middle = _widest_gap(bounding)
        # the largest empty disk touching the point in the middle of that gap has the
        # cell's extent there as radius: wider than the spacing of the points around
        # (its own, or the gap points' where they are sparser), it is a hole or a border
        u = np.column_stack([np.cos(rest_middle), np.sin(rest_middle)])
        ahead = np.einsum("ikd,id->ik", bounding, u)
        bounding_half_square = np.concatenate(
            [half_square[candidate], 0.5 * np.einsum("ikd,ikd->ik", filler, filler)], axis=1
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            empty = np.where(ahead > 0, bounding_half_square / ahead, np.inf).min(axis=1)
        gap_spacing = np.where(chosen, spacing[np.take_along_axis(far_index[:, 1:], order, axis=1)], 0.0)
        scale = np.maximum(spacing[candidate], gap_spacing.max(axis=1))
        border = (rest_gap > _BORDER_GAP) & (empty > _BORDER_EMPTY * scale)
        ghost = spacing[candidate, None] * u
        extra[candidate, :_GAP_NEIGHBOURS] = gap_points
        extra_half_square[candidate, :_GAP_NEIGHBOURS] = np.where(
            chosen, 0.5 * np.einsum("ikd,ikd->ik", gap_points, gap_points), np.inf
        )
        extra[candidate[border], _GAP_NEIGHBOURS] = ghost[border]
        extra_half_square[candidate[border], _GAP_NEIGHBOURS] = 0.5 * np.einsum(
            "id,id->i", ghost[border], ghost[border]
        )
    planar = np.concatenate([planar, extra], axis=1)
    half_square = np.concatenate([half_square, extra_half_square], axis=1)

    wedge = 2 * np.pi / angles
    directions = _directions(angles)
    hole_row, hole_limits = _hole_limits(
        points, tree, frames, normals, radius, _no_holes() if holes is None else holes, directions
    )
    wanted = np.broadcast_to(np.asarray(pieces, dtype=np.float64), (n,))
    rings = np.clip(np.round(np.sqrt(wanted / 8.0)), 1, 4).astype(np.int64)
    sectors = 2 ** np.clip(np.round(np.log2(np.maximum(wanted / rings, 1.0))), 2, np.log2(angles)).astype(
        np.int64
    )
    centroids, areas, owners = [], [], []
    for ring_count, sector_count in sorted(set(zip(rings.tolist(), sectors.tolist(), strict=True))):
        members = np.flatnonzero((rings == ring_count) & (sectors == sector_count))
        # ring j of a wedge runs between r sqrt(j / R) and r sqrt((j + 1) / R): equal areas,
        # centroid at 2/3 (f1^3 - f0^3) / (f1^2 - f0^2) of r
        f = np.sqrt(np.arange(ring_count + 1) / ring_count)
        centroid_fraction = (2.0 / 3.0) * (f[1:] ** 3 - f[:-1] ** 3) / (f[1:] ** 2 - f[:-1] ** 2)
        per = angles // sector_count
        step = max(1, chunk // (angles * planar.shape[1]))
        for start in range(0, len(members), step):
            block = members[start : start + step]
            extent = _cell_radii(planar[block], half_square[block], radius[block], directions)  # (b, A)
            limited = hole_row[block] >= 0
            if limited.any():
                extent[limited] = np.minimum(extent[limited], hole_limits[hole_row[block][limited]])
            wedge_area = (0.5 * wedge / ring_count) * extent**2  # per ring, (b, A)
            # area-weighted planar centroids of each sector's wedges, per ring: (b, S, R, 2)
            along = extent[:, :, None] * centroid_fraction[None, None, :]  # (b, A, R)
            weighted = (wedge_area[:, :, None, None] * along[..., None]) * directions[None, :, None, :]
            sector_area = wedge_area.reshape(len(block), sector_count, per).sum(axis=2)  # (b, S)
            sector_sum = weighted.reshape(len(block), sector_count, per, ring_count, 2).sum(axis=2)
            planar_centroid = sector_sum / np.maximum(sector_area, np.finfo(float).tiny)[:, :, None, None]
            point = np.repeat(block, sector_count * ring_count)
            local = planar_centroid.reshape(-1, 2)
            centroids.append(points[point] + local[:, :1] * t1[point] + local[:, 1:] * t2[point])
            areas.append(np.repeat(sector_area.reshape(-1), ring_count))
            owners.append(point)
    return VoronoiPieces(
        centroids=np.concatenate(centroids), areas=np.concatenate(areas), owner=np.concatenate(owners)
    )


def outlier_mask(
    points: np.ndarray, *, neighbours: int = 16, local: float = 3.0, spread: float = 6.0
) -> np.ndarray:
    """Points far from the surface the others describe.

    With d_i the distance from point i to its ``neighbours``-th nearest neighbour, a point
    is an outlier when d_i is more than ``local`` times the median d_j of its neighbours
    (a point off the surface whose neighbours lie on it, like the local outlier factor of
    Breunig et al. 2000), or more than ``spread`` times the median d over the whole cloud
    (a clump of outliers far from the surface). A scan ten times denser in one place than
    in another has d varying by about three, well inside both bounds.

    Parameters
    ----------
    points : (n, 3) float array
    neighbours : int
    local, spread : float
        The two bounds.

    Returns
    -------
    (n,) bool array
    """
    k = int(min(neighbours, len(points) - 1))
    distance, index = cKDTree(points).query(points, k=k + 1, workers=query_workers())
    reach = distance[:, -1]
    around = np.median(reach[index[:, 1:]], axis=1)
    return (reach > local * around) | (reach > spread * np.median(reach))


def noise_ratio(points: np.ndarray, tree: cKDTree, *, neighbours: int = 16) -> float:
    """How noisy a point cloud is: the scatter about local planes over the point spacing.

    Each point's distance to the plane fitted (PCA) to its ``neighbours`` nearest other
    points; the robust standard deviation of those distances (median / 0.6745) over the
    median distance to the nearest neighbour. About 0.1 or less for a clean scan of a
    smooth surface (curvature alone), near 1 where the noise is as large as the spacing.

    Parameters
    ----------
    points : (n, 3) float array
    tree : cKDTree
        Over ``points``.
    neighbours : int

    Returns
    -------
    float
    """
    k = int(min(neighbours, len(points) - 1))
    distance, index = tree.query(points, k=k + 1, workers=query_workers())
    around = points[index[:, 1:]]
    centre = around.mean(axis=1)
    spread = around - centre[:, None, :]
    _, vectors = np.linalg.eigh(np.einsum("ikd,ike->ide", spread, spread))
    offset = np.abs(np.einsum("id,id->i", points - centre, vectors[:, :, 0]))
    return float(np.median(offset) / 0.6745 / max(np.median(distance[:, 1]), np.finfo(float).tiny))


def _neighbourhoods(ratio: float) -> tuple[int, int]:
    # MLS and normal-estimation neighbourhoods: small on clean scans (detail), large on
    # noisy ones (a fit over k points averages the noise down by about sqrt(k)). On clean
    # scans 16 points per MLS fit follow the sparse parts' curvature closer than 32 (bunny
    # and spot clouds, 10x denser half: samples' mean distance to the true mesh 0.016 and
    # 0.008 d_hex against 0.020 and 0.010, 99th percentile 0.117 and 0.070 against 0.148
    # and 0.090)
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
    _, first = np.unique(array, axis=0, return_index=True)
    first = np.sort(first)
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
        raise ValueError("all points are collinear: no surface to sample")
    outliers = outlier_mask(distinct) if remove_outliers else np.zeros(len(distinct), dtype=bool)
    first, distinct = first[~outliers], distinct[~outliers]
    tree = cKDTree(distinct)
    ratio = noise_ratio(distinct, tree)
    auto_neighbours, auto_normal_neighbours = _neighbourhoods(ratio)
    neighbours = auto_neighbours if neighbours is None else int(neighbours)
    normal_neighbours = auto_normal_neighbours if normal_neighbours is None else int(normal_neighbours)
    if normals is None:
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


@dataclass(frozen=True)
class MLSProjection:
    """Points projected onto the MLS surface.

    Attributes
    ----------
    points : (n, 3) float array
        Projected positions.
    normals : (n, 3) float array
        Unit normals of the fitted spheres (planes) there, oriented like the input normals.
    nearest : (n,) int array
        Nearest input point of each projected point.
    """

    points: np.ndarray
    normals: np.ndarray
    nearest: np.ndarray


def _fit_and_project(
    surface: PointSurface, x: np.ndarray, facing: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # one APSS step: fit an algebraic sphere to the weighted neighbourhood of each x, in
    # coordinates centred at x and scaled by the kernel radius h, and project x onto it
    k = surface.neighbours
    distance, index = surface.tree.query(x, k=k, workers=query_workers(len(x)))
    distance = distance.reshape(len(x), k)
    index = index.reshape(len(x), k)
    h = distance[:, -1] * (1 + 1e-6) + np.finfo(float).tiny
    weight = np.clip(1.0 - (distance / h[:, None]) ** 2, 0.0, None) ** 4
    if facing is not None:
        # only points facing the same way: the other side of a thin part is ignored
        agree = np.clip(np.einsum("ikd,id->ik", surface.normals[index], facing), 0.0, None)
        sided = weight * agree
        usable = sided.sum(axis=1) > 0
        weight[usable] = sided[usable]
    weight /= weight.sum(axis=1, keepdims=True)
    p = (surface.points[index] - x[:, None, :]) / h[:, None, None]
    nrm = surface.normals[index]
    sp = np.einsum("ik,ikd->id", weight, p)
    sn = np.einsum("ik,ikd->id", weight, nrm)
    spn = np.einsum("ik,ikd,ikd->i", weight, p, nrm)
    spp = np.einsum("ik,ikd,ikd->i", weight, p, p)
    denominator = spp - np.einsum("id,id->i", sp, sp)
    tiny = np.finfo(float).tiny
    u4 = 0.5 * (spn - np.einsum("id,id->i", sp, sn)) / np.maximum(denominator, tiny)
    u = sn - 2.0 * u4[:, None] * sp
    u0 = -np.einsum("id,id->i", u, sp) - u4 * spp
    u_norm = np.maximum(np.linalg.norm(u, axis=1), tiny)
    # plane u0 + u.y = 0: foot of the origin is -u0 u / |u|^2
    foot = -(u0 / u_norm**2)[:, None] * u
    # sphere u0 + u.y + u4 |y|^2 = 0, centre c = -u / (2 u4), radius r; the foot of the
    # origin, c (|c| - r) / |c| with |c| - r = (u0 / u4) / (|c| + r) (no cancellation),
    # tends to the plane's foot as u4 -> 0; a sphere wider than 1e9 kernel radii is taken
    # as its plane (closer than 1e-9 h over the kernel), whose foot a centre that far, squared,
    # would lose to overflow (u4 of 1e-167 on a flat face left the point where it was)
    curved = np.abs(u4) > 1e-9 * u_norm
    safe_u4 = np.where(curved, u4, 1.0)
    centre = -u / (2.0 * safe_u4[:, None])
    centre_norm = u_norm / (2.0 * np.abs(safe_u4))
    radius_sq = centre_norm**2 - u0 / safe_u4
    sphere = curved & (radius_sq > 0)
    gap = (u0 / safe_u4) / (centre_norm + np.sqrt(np.where(sphere, radius_sq, 0.0)))
    sphere_foot = centre / centre_norm[:, None] * gap[:, None]
    foot = np.where(sphere[:, None], sphere_foot, foot)
    gradient = u + 2.0 * u4[:, None] * foot
    gradient /= np.maximum(np.linalg.norm(gradient, axis=1, keepdims=True), tiny)
    flip = np.einsum("id,id->i", gradient, sn) < 0
    gradient[flip] *= -1
    return x + h[:, None] * foot, gradient, index[:, 0]


def mls_project(
    surface: PointSurface, points: np.ndarray, *, normals: np.ndarray | None = None, iterations: int = 3
) -> MLSProjection:
    r"""Project points onto the algebraic point set surface (APSS) of a point cloud.

    At a point x the neighbourhood's points p_i and normals n_i, with weights
    w_i = (1 - d_i^2 / h^2)^4 (h the distance to the farthest of the ``neighbours``
    nearest points), are fitted by the algebraic sphere s(y) = u_0 + u . y + u_4 |y|^2
    whose gradient best matches the normals (Guennebaud and Gross 2007, Eq. 6-8):

    .. math::

        u_4 = \frac{1}{2} \frac{\sum \tilde w_i p_i \cdot n_i - \sum \tilde w_i p_i \cdot
              \sum \tilde w_i n_i}{\sum \tilde w_i p_i \cdot p_i - \sum \tilde w_i p_i \cdot
              \sum \tilde w_i p_i}, \quad
        u = \sum \tilde w_i n_i - 2 u_4 \sum \tilde w_i p_i, \quad
        u_0 = -u \cdot \sum \tilde w_i p_i - u_4 \sum \tilde w_i p_i \cdot p_i ,

    with normalised weights w~_i. x moves to the closest point of that sphere (of the
    plane u_0 + u . y = 0 where u_4 = 0), and the fit is repeated at the new position
    ``iterations`` times (the paper's almost-orthogonal projection). Spheres reproduce
    planes and spheres exactly, and a fit over tens of points averages a scan's noise.
    With ``normals`` (e.g. a sample's normal before it moved), each weight is multiplied
    by max(0, n_i . n), and after the first round by the same with the fitted normal, so
    that a neighbourhood reaching across a thin part keeps only its own side. Every point
    is processed at once, with KD-tree neighbourhoods.

    Parameters
    ----------
    surface : PointSurface
    points : (n, 3) float array
    normals : (n, 3) float array, optional
        Unit normals the projected points are expected to have.
    iterations : int
        Fit-and-project rounds.

    Returns
    -------
    MLSProjection

    References
    ----------
    Guennebaud, Gross, "Algebraic point set surfaces", ACM TOG 26(3), 2007. Alexa et al.,
    "Computing and rendering point set surfaces", IEEE TVCG 9(1), 2003 (MLS surfaces).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> p = rng.normal(size=(2000, 3)); p /= np.linalg.norm(p, axis=1, keepdims=True)
    >>> sphere = make_point_surface(p, p)
    >>> q = mls_project(sphere, 1.05 * p[:5] + 0.01)
    >>> bool(np.abs(np.linalg.norm(q.points, axis=1) - 1).max() < 1e-6)
    True
    """
    x = np.array(points, dtype=np.float64, copy=True)
    facing = None if normals is None else np.asarray(normals, dtype=np.float64)
    nearest = np.zeros(len(x), dtype=np.int64)
    for round_ in range(max(int(iterations), 1)):
        x, fitted, nearest = _fit_and_project(surface, x, facing)
        if facing is not None or round_ > 0:
            facing = fitted
    return MLSProjection(points=x, normals=fitted, nearest=nearest)
