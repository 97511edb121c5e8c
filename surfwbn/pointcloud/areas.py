"""Area elements of a point cloud: tangent-plane Voronoi cells cut into pieces, and the scan's holes.

Each point carries the area of its Voronoi cell in its tangent plane; the cells tile the
surface whatever the density of the scan, and they end at the borders and holes that
:func:`find_holes` finds, so the area elements sum to the area the scan covers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .._geometry import tangent_frames
from ..threads import query_workers
from . import _kernels
from .clean import _CLEAN_RATIO, _NOISY_RATIO

__all__ = ["VoronoiPieces", "voronoi_pieces", "HoleDisks", "find_holes"]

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
# cells end this many spacings short of the disks, which touch the rim's points: the margin
# at which a holed scan's area elements sum to its area
_HOLE_MARGIN = 0.25
# most a neighbour's distance in the tangent plane is stretched to its length on the surface
_MAX_STRETCH = 1.5
_ANGLES = 64
# largest (points x angles x neighbours) block the numpy code computes at once (memory)
_CHUNK = 4_000_000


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
    reaches 30 is a hole, a threshold above what a random scan's own gaps add up to. The
    edges of parts thinner than the scan's spacing look like a border and are found as one.
    Open borders are found too, as their disks reach out of the surface.

    Parameters
    ----------
    points : (n, 3) float array
    normals : (n, 3) float array
        Unit normals.
    tree : cKDTree
        Over ``points``.
    noise : float
        The scan's :func:`~surfwbn.pointcloud.noise_ratio` (how far the neighbours' heights unfold them, as in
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
    frames = tangent_frames(normals, reference="least-aligned")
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
        The scan's :func:`~surfwbn.pointcloud.noise_ratio`. The neighbours' heights over the tangent plane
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
    frames = tangent_frames(normals, reference="least-aligned")
    # heights over the tangent plane: the surface's on a clean scan, mostly noise on a
    # noisy one, where they are let go
    clean = _clean_weight(noise)
    planar = _tangent_offsets(points, normals, frames, np.arange(n), index, clean)
    half_square = 0.5 * np.einsum("ikd,ikd->ik", planar, planar)
    ordered = np.sqrt(2.0 * np.sort(half_square, axis=1))
    radius = ordered[:, min(reach, k) - 1]
    spacing = ordered[:, : min(6, k)].mean(axis=1)
    extra, extra_half_square = _gap_neighbours(
        points, normals, tree, frames, clean, k, planar, half_square, spacing
    )
    planar = np.concatenate([planar, extra], axis=1)
    half_square = np.concatenate([half_square, extra_half_square], axis=1)

    directions = _directions(angles)
    hole_row, hole_limits = _hole_limits(
        points, tree, frames, normals, radius, _no_holes() if holes is None else holes, directions
    )
    rings, sectors = _rings_and_sectors(pieces, n, angles)
    return _cut_cells(
        points, frames, planar, half_square, radius, directions, hole_row, hole_limits, rings, sectors, chunk
    )


def _gap_neighbours(
    points: np.ndarray,
    normals: np.ndarray,
    tree: cKDTree,
    frames: tuple[np.ndarray, np.ndarray],
    clean: float,
    k: int,
    planar: np.ndarray,
    half_square: np.ndarray,
    spacing: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    # a wide gap among the nearest neighbours ``planar`` (n, k, 2) may also mean a denser
    # region on one side: the points in the gap (among four times as many neighbours) within
    # a few local spacings then bound the cell, as Voronoi neighbours; where they still leave
    # a wide gap with a wide empty disk in it, the point is on a border and gets a ghost
    # neighbour in the middle of that gap, one spacing away, which ends its cell half a
    # spacing beyond it. The extra neighbours (n, _GAP_NEIGHBOURS + 1, 2) and their halved
    # squared lengths (inf where there is none)
    n = len(points)
    gap, middle = _widest_gap(planar)
    extra = np.zeros((n, _GAP_NEIGHBOURS + 1, 2))
    extra_half_square = np.full((n, _GAP_NEIGHBOURS + 1), np.inf)
    candidate = np.flatnonzero(gap > _BORDER_GAP)
    if not len(candidate):
        return extra, extra_half_square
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
    return extra, extra_half_square


def _rings_and_sectors(pieces: np.ndarray | int, n: int, angles: int) -> tuple[np.ndarray, np.ndarray]:
    # rings (1 to 4) and sectors (a power of 2, 4 to ``angles``) of each point's cell, about
    # ``pieces`` pieces in all; (n,) int arrays
    wanted = np.broadcast_to(np.asarray(pieces, dtype=np.float64), (n,))
    rings = np.clip(np.round(np.sqrt(wanted / 8.0)), 1, 4).astype(np.int64)
    sectors = 2 ** np.clip(np.round(np.log2(np.maximum(wanted / rings, 1.0))), 2, np.log2(angles)).astype(
        np.int64
    )
    return rings, sectors


def _cut_cells(
    points: np.ndarray,
    frames: tuple[np.ndarray, np.ndarray],
    planar: np.ndarray,
    half_square: np.ndarray,
    radius: np.ndarray,
    directions: np.ndarray,
    hole_row: np.ndarray,
    hole_limits: np.ndarray,
    rings: np.ndarray,
    sectors: np.ndarray,
    chunk: int,
) -> VoronoiPieces:
    # every cell measured along ``directions`` (its extent capped by the disk ``radius`` and
    # the holes' limits) and cut into rings x sectors pieces, in blocks of points of equal
    # rings and sectors
    t1, t2 = frames
    angles = len(directions)
    wedge = 2 * np.pi / angles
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
