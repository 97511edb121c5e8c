"""Sparse transport costs between samples and quadrature points over a KD-tree neighbourhood.

The entropic kernel exp(-C / eps) of a squared distance C decays like a Gaussian, so pairs
farther apart than ``radius = cutoff * sqrt(eps)`` carry a kernel value below
exp(-cutoff**2) of the kernel's peak (1.9e-3 at the sampler's default cutoff 2.5) and are
dropped. Every other pair is kept, row by row in compressed sparse row (CSR) order, so
memory grows with the number of pairs within the radius (about 10 per quadrature point at
the defaults), never with n * m.

Samples move little between iterations, so the neighbours are searched with a slightly
larger radius and reused: while no sample has moved by more than the slack since the
search, every pair within the cut-off radius is still among them and only the costs are
recomputed. When a few samples have moved farther, only theirs are searched again
(:func:`refreshed_table`).
"""

from __future__ import annotations

import itertools
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..threads import query_workers
from . import _kernels

__all__ = [
    "NeighbourTable",
    "SparseCost",
    "neighbour_count",
    "neighbour_table",
    "refreshed_table",
    "quad_trees",
    "QuadTrees",
    "euclidean_cost",
    "crease_factor",
    "bend_factor",
    "crease_corrected_cost",
]


@dataclass(frozen=True)
class NeighbourTable:
    """The samples near each quadrature point, found by one KD-tree search, in CSR order.

    Attributes
    ----------
    indptr : (m + 1,) int array
        Row j (quadrature point j) holds pairs ``indptr[j]:indptr[j + 1]``; no row is empty.
    indices : (n_pairs,) int array
        Sample of each pair, in increasing order within a row.
    rows : (n_pairs,) int array
        Quadrature point of each pair.
    anchors : (n, 3) float array
        Sample positions at the search; the pairs stay complete for the cut-off radius
        while every sample is within ``slack`` of its anchor.
    search_radius : float
        Radius searched: cut-off radius plus slack.
    slack : float
        How far samples may move before the search must be repeated.
    """

    indptr: np.ndarray
    indices: np.ndarray
    rows: np.ndarray
    anchors: np.ndarray
    search_radius: float
    slack: float

    @property
    def n_pairs(self) -> int:
        """Number of pairs."""
        return len(self.indices)

    def moved(self, samples: np.ndarray) -> np.ndarray:
        """(n,) bool: the samples farther than the slack from their anchors."""
        offset = samples - self.anchors
        return np.einsum("ij,ij->i", offset, offset) > self.slack**2

    def is_current(self, samples: np.ndarray) -> bool:
        """Whether the pairs still include every pair within the cut-off for ``samples``."""
        return samples.shape == self.anchors.shape and not self.moved(samples).any()


@dataclass(frozen=True)
class SparseCost:
    """Squared distances of the pairs of a :class:`NeighbourTable`.

    Attributes
    ----------
    table : NeighbourTable
        The pairs, in CSR order.
    cost : (n_pairs,) float32 array
        Cost of each pair.
    radius : float
        The cut-off distance.
    """

    table: NeighbourTable
    cost: np.ndarray
    radius: float

    @property
    def n_pairs(self) -> int:
        """Number of pairs within the cut-off radius."""
        return int(np.count_nonzero(self.cost <= self.radius**2))


def neighbour_count(radius: float, sample_density: float, *, margin: float = 2.0) -> int:
    """A first guess of the most samples any quadrature point has within ``radius``.

    Parameters
    ----------
    radius : float
        Search radius.
    sample_density : float
        Samples per unit area, n / A.
    margin : float
        Factor over the expected count pi r^2 n / A.

    Returns
    -------
    int
        At least 8; :func:`neighbour_table` widens it where needed.
    """
    expected = np.pi * radius**2 * sample_density
    return int(max(8, np.ceil(margin * expected)))


QuadTrees = tuple[tuple[int, cKDTree], ...]


def quad_trees(quad_points: np.ndarray, parts: int | None = None) -> QuadTrees:
    """KD-trees over consecutive slices of the quadrature points, one per search thread.

    Parameters
    ----------
    quad_points : (m, 3) float array
        Quadrature points; a quadrature lists them cell by cell of a grid, so consecutive
        slices are compact regions and each tree is searched about as fast as a whole one.
    parts : int, optional
        Number of slices; by default one per KD-tree query thread
        (:func:`surfwbn.threads.query_workers`), one for a small quadrature.

    Returns
    -------
    tuple of (start, cKDTree)
        Each slice's first index and tree.
    """
    m = len(quad_points)
    if parts is None:
        workers = query_workers(m)
        parts = (os.cpu_count() or 1) if workers == -1 else workers
    parts = int(max(1, min(parts, m)))
    bounds = np.linspace(0, m, parts + 1).astype(int)
    return tuple((int(a), cKDTree(quad_points[a:b])) for a, b in zip(bounds[:-1], bounds[1:], strict=True))


def neighbour_table(
    samples: np.ndarray,
    quad_points: np.ndarray,
    radius: float,
    *,
    slack: float = 0.0,
    trees: QuadTrees | None = None,
) -> NeighbourTable:
    """All samples within ``radius + slack`` of each quadrature point.

    The pairs come from dual-tree searches of the samples' KD-tree against the trees of
    slices of the quadrature (:meth:`scipy.spatial.cKDTree.sparse_distance_matrix`, one
    slice per thread), sorted by quadrature point and sample by counting sorts, so that
    the table does not depend on the number of threads; an infinite radius pairs every
    sample with every point.

    Parameters
    ----------
    samples : (n, 3) float array
    quad_points : (m, 3) float array
    radius : float
        Cut-off radius of the cost.
    slack : float
        Extra search distance that lets the pairs be reused while samples move less.
    trees : tuple of (start, cKDTree), optional
        :func:`quad_trees` of ``quad_points``, when the caller keeps them; built here
        otherwise.

    Returns
    -------
    NeighbourTable
        Every quadrature point keeps at least its nearest sample, even beyond the radius,
        so that it can always send its mass somewhere.
    """
    n, m = len(samples), len(quad_points)
    search = radius + slack
    if np.isfinite(search):
        indptr, indices = _pairs_within(samples, quad_points, search, trees or quad_trees(quad_points))
    else:
        indptr = np.arange(0, m * n + 1, n, dtype=np.int64 if m * n >= np.iinfo(np.int32).max else np.int32)
        indices = np.tile(np.arange(n, dtype=np.int32), m)
    return NeighbourTable(
        indptr=indptr,
        indices=indices,
        rows=np.repeat(np.arange(m, dtype=np.int32), np.diff(indptr)),
        anchors=np.array(samples, dtype=np.float64),
        search_radius=float(search),
        slack=float(slack),
    )


def _pairs_within(
    samples: np.ndarray, quad_points: np.ndarray, search: float, trees: QuadTrees
) -> tuple[np.ndarray, np.ndarray]:
    # CSR (rows = quadrature points) of every sample within ``search``; a row with none
    # gets its nearest sample
    tree = cKDTree(samples)
    sample, row = _search_pairs(tree, np.arange(len(samples), dtype=np.int32), search, trees)
    return _in_rows(sample, row, samples, quad_points, tree)


# Below this many movers a search is by ball queries around each, faster than the
# dual-tree search for a few movers among many samples (not so for all the samples of a
# small class).
_FEW_MOVERS = 1000


def _search_pairs(
    tree: cKDTree, labels: np.ndarray, search: float, trees: QuadTrees, *, movers: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    # (sample, row) of every pair within ``search`` of the points of ``tree``, which are
    # the samples ``labels`` (all of them, or the few that moved)

    def search_slice(part: tuple[int, cKDTree]) -> tuple[np.ndarray, np.ndarray]:
        start, quad_tree = part
        pairs = tree.sparse_distance_matrix(quad_tree, search, output_type="ndarray")
        return labels[pairs["i"]], pairs["j"].astype(np.int64) + start

    def ball_slice(part: tuple[int, cKDTree]) -> tuple[np.ndarray, np.ndarray]:
        start, quad_tree = part
        found = quad_tree.query_ball_point(
            tree.data, search, return_sorted=False, workers=query_workers(tree.n)
        )
        counts = np.fromiter(map(len, found), dtype=np.int64, count=len(found))
        rows = np.fromiter(itertools.chain.from_iterable(found), dtype=np.int64, count=int(counts.sum()))
        return np.repeat(labels, counts), rows + start

    if movers and tree.n < _FEW_MOVERS:
        # a few movers among many samples: one ball query each is faster than the
        # dual-tree search (not so for all the samples of a small class)
        found = [ball_slice(part) for part in trees]
    # the dual-tree search releases the GIL: one thread per slice
    elif len(trees) > 1:
        with ThreadPoolExecutor(len(trees)) as pool:
            found = list(pool.map(search_slice, trees))
    else:
        found = [search_slice(part) for part in trees]
    return np.concatenate([f[0] for f in found]), np.concatenate([f[1] for f in found])


def _in_rows(
    sample: np.ndarray, row: np.ndarray, samples: np.ndarray, quad_points: np.ndarray, tree: cKDTree | None
) -> tuple[np.ndarray, np.ndarray]:
    # CSR arrays of the pairs (sample, row), sorted by (row, sample), every empty row given
    # its nearest sample
    counts = np.bincount(row, minlength=len(quad_points))
    sample, row = _fill_empty_rows(sample, row, counts, samples, quad_points, tree)
    indptr = _row_pointer(counts)
    # sorted by (row, sample): the same table however the search was split or ordered
    if _kernels.AVAILABLE:
        indices = _kernels.rows_in_order(row, sample, indptr, len(samples))
    else:
        indices = sample[np.lexsort((sample, row))]
    return indptr, indices


def _fill_empty_rows(
    sample: np.ndarray,
    row: np.ndarray,
    counts: np.ndarray,
    samples: np.ndarray,
    quad_points: np.ndarray,
    tree: cKDTree | None,
) -> tuple[np.ndarray, np.ndarray]:
    # the pairs with one more, (nearest sample, row), for every row whose count is 0;
    # ``counts`` (pairs per row) is updated in place
    empty = np.flatnonzero(counts == 0)
    if len(empty) == 0:
        return sample, row
    _, nearest = (tree or cKDTree(samples)).query(quad_points[empty], k=1)
    counts[empty] = 1
    return np.concatenate([sample, nearest.astype(sample.dtype)]), np.concatenate([row, empty])


def _row_pointer(counts: np.ndarray) -> np.ndarray:
    # CSR row pointer of the pairs per row, int32 while the pairs fit
    index_type = np.int32 if counts.sum() < np.iinfo(np.int32).max else np.int64
    return np.concatenate([[0], np.cumsum(counts)]).astype(index_type)


# A table is searched again in full when more than this share of its samples has moved
# beyond the slack; fewer are searched again on their own, in a table of at least
# _PARTIAL_MIN_PAIRS pairs: in smaller ones the merge costs what a full search does.
_PARTIAL_SHARE = 0.1
_PARTIAL_MIN_PAIRS = 300_000


def refreshed_table(
    table: NeighbourTable | None,
    samples: np.ndarray,
    quad_points: np.ndarray,
    radius: float,
    *,
    slack: float = 0.0,
    trees: QuadTrees | None = None,
) -> NeighbourTable:
    """A neighbour table that is complete for ``samples``, reusing ``table`` where it can.

    While every sample is within the slack of its anchor the table is returned as it is.
    When a few samples have moved farther (at most a tenth of them) in a table of at least
    300,000 pairs, only their pairs are searched again, at their new positions, which
    become their anchors, and merged row by row into the others; a row left with no pair
    gets its nearest sample. Otherwise, or without a table, everything is searched
    (:func:`neighbour_table`).

    Parameters
    ----------
    table : NeighbourTable or None
        A table of the same samples and quadrature points, searched with the same
        radius and slack.
    samples : (n, 3) float array
        Current sample positions.
    quad_points : (m, 3) float array
    radius, slack : float
        As for :func:`neighbour_table`.
    trees : tuple of (start, cKDTree), optional
        :func:`quad_trees` of ``quad_points``.

    Returns
    -------
    NeighbourTable
        Every pair within ``radius`` of the current samples is in it; every row keeps at
        least one sample.
    """
    if table is None or samples.shape != table.anchors.shape or not np.isfinite(table.search_radius):
        return neighbour_table(samples, quad_points, radius, slack=slack, trees=trees)
    moved = table.moved(samples)
    count = int(np.count_nonzero(moved))
    if count == 0:
        return table
    if count > _PARTIAL_SHARE * len(samples) or table.n_pairs < _PARTIAL_MIN_PAIRS:
        return neighbour_table(samples, quad_points, radius, slack=slack, trees=trees)
    movers = np.flatnonzero(moved).astype(table.indices.dtype)
    found_sample, found_row = _search_pairs(
        cKDTree(samples[movers]), movers, table.search_radius, trees or quad_trees(quad_points), movers=True
    )
    if _kernels.AVAILABLE:
        indptr, indices, rows = _merged_rows(table, moved, found_sample, found_row, samples, quad_points)
    else:
        keep = ~moved[table.indices]
        sample = np.concatenate([table.indices[keep], found_sample])
        row = np.concatenate([table.rows[keep].astype(np.int64), found_row])
        indptr, indices = _in_rows(sample, row, samples, quad_points, None)
        rows = np.repeat(np.arange(len(quad_points), dtype=np.int32), np.diff(indptr))
    anchors = table.anchors.copy()
    anchors[movers] = samples[movers]
    return NeighbourTable(
        indptr=indptr,
        indices=indices,
        rows=rows,
        anchors=anchors,
        search_radius=table.search_radius,
        slack=table.slack,
    )


def _merged_rows(
    table: NeighbourTable,
    moved: np.ndarray,
    found_sample: np.ndarray,
    found_row: np.ndarray,
    samples: np.ndarray,
    quad_points: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # the table's pairs of unmoved samples and the movers' new pairs, merged row by row in
    # one pass (no sort of the whole table); a row left empty gets its nearest sample
    kept = _kernels.kept_counts(table.indptr, table.indices, moved)
    found_counts = np.bincount(found_row, minlength=len(quad_points))
    counts = kept + found_counts
    found_sample, found_row = _fill_empty_rows(found_sample, found_row, counts, samples, quad_points, None)
    found_counts = counts - kept
    order = np.lexsort((found_sample, found_row))
    found_indptr = np.concatenate([[0], np.cumsum(found_counts)])
    indptr = _row_pointer(counts)
    indices, rows = _kernels.merge_rows(
        table.indptr, table.indices, moved, found_indptr, found_sample[order], indptr
    )
    return indptr, indices, rows


def _pair_dot(table: NeighbourTable, sample_values: np.ndarray, quad_values: np.ndarray, *, difference: bool):
    # per pair, sum over axes of (s - q)^2 or s * q, in float32, one contiguous axis at a
    # time (several times faster than gathering (n_pairs, 3) rows); compiled where numba is
    if _kernels.AVAILABLE:
        indptr, indices = table.indptr, table.indices
        return _kernels.pair_dot(indptr, indices, sample_values, quad_values, difference=difference)
    total = np.zeros(table.n_pairs, dtype=np.float32)
    sample_axes = np.ascontiguousarray(sample_values.T, dtype=np.float32)
    quad_axes = np.ascontiguousarray(quad_values.T, dtype=np.float32)
    for sample_axis, quad_axis in zip(sample_axes, quad_axes, strict=True):
        term = np.take(sample_axis, table.indices)
        if difference:
            term -= np.take(quad_axis, table.rows)
            term *= term
        else:
            term *= np.take(quad_axis, table.rows)
        total += term
    return total


def euclidean_cost(
    table: NeighbourTable, samples: np.ndarray, quad_points: np.ndarray, radius: float
) -> SparseCost:
    """Squared Euclidean costs of the pairs of a neighbour table.

    Parameters
    ----------
    table : NeighbourTable
        Searched for positions within ``table.slack`` of ``samples``.
    samples : (n, 3) float array
        Current sample positions x_k.
    quad_points : (m, 3) float array
        Quadrature points y_j.
    radius : float
        Cut-off radius the table was searched for. Pairs between the cut-off and the
        search radius are kept: their kernel is below exp(-cutoff**2) anyway.

    Returns
    -------
    SparseCost
        Costs in float32 (relative precision 6e-8, far below the kernel's tolerance).
    """
    # float32 differences after moving the origin onto the surface, so that a mesh far
    # from the coordinate origin keeps its precision
    origin = quad_points[0]
    local_samples = (samples - origin).astype(np.float32)
    local_quad = (quad_points - origin).astype(np.float32)
    cost = _pair_dot(table, local_samples, local_quad, difference=True)
    return SparseCost(table=table, cost=cost, radius=float(radius))


def crease_factor(cos_angle: np.ndarray, *, cap: float = 2.0) -> np.ndarray:
    r"""Squared ratio of the path along the surface to the chord, across a sharp crease.

    Two points at equal distances a on either side of a sharp crease whose faces' normals
    differ by an angle theta are a chord 2 a cos(theta / 2) apart in space and 2 a apart
    along the surface:

    .. math::

        g(\theta) = \frac{1}{\cos^2(\theta / 2)} = \frac{2}{1 + \cos\theta},
        \qquad g(0) = 1, \; g(\pi / 2) = 2,

    capped at ``cap`` (reached at 90 degrees for the default 2): beyond a right angle the
    normals more often belong to a rounded thin part or to two parts facing each other
    across a gap than to one sharp crease, and a larger factor measured worse on both.

    Parameters
    ----------
    cos_angle : float array
        Cosine of the angle between the two normals.
    cap : float
        Largest factor.

    Returns
    -------
    float array
        g, same shape and dtype.
    """
    floor = 2.0 / cap - 1.0
    return (2.0 / (1.0 + np.maximum(cos_angle, floor))).astype(cos_angle.dtype, copy=False)


def bend_factor(cos_angle: np.ndarray) -> np.ndarray:
    r"""Squared ratio of a circular arc to its chord, from the angle between its end normals.

    Two points a turn theta apart on a circle (their normals differ by theta) are
    ``2 R sin(theta / 2)`` apart in space and ``R theta`` apart along the circle:

    .. math::

        b(\theta) = \left(\frac{\theta / 2}{\sin(\theta / 2)}\right)^2,
        \qquad b(0) = 1, \; b(\pi / 2) = 1.23, \; b(\pi) = \pi^2 / 4 = 2.47,

    whatever the radius. Where a surface bends smoothly within the kernel's reach (a leg,
    an ear, a coarse mesh's facets standing for a rounded part) this is the path along it;
    across a sharp crease it is short of :func:`crease_factor` (1.23 against 2 at a right
    angle), which the feature lines (:mod:`surfwbn.mesh.features`) handle. Between the two sides
    of a thin part (opposite normals) it is 2.47.

    Parameters
    ----------
    cos_angle : float array
        Cosine of the angle between the two normals.

    Returns
    -------
    float array
        b, same shape and dtype.
    """
    # u = sin^2(theta / 2) = (1 - cos theta) / 2: a series where the normals are less than
    # 60 degrees apart (most pairs), the arcsine beyond
    shape = np.shape(cos_angle)
    cosine = np.asarray(cos_angle).reshape(-1)
    if _kernels.AVAILABLE and cosine.dtype == np.float32:
        factor = _kernels.bend_series(cosine)
    else:
        u = np.clip(0.5 * (1.0 - cosine), 0.0, None)
        factor = np.polynomial.polynomial.polyval(u, (1.0, *_kernels.BEND_SERIES)).astype(cosine.dtype)
    wide = np.flatnonzero(cosine < 0.5)
    half_sine = np.sqrt(np.clip(0.5 * (1.0 - cosine[wide]), 0.0, 1.0))
    factor[wide] = (np.arcsin(half_sine) / half_sine) ** 2
    return factor.reshape(shape)


def crease_corrected_cost(
    cost: SparseCost,
    sample_normals: np.ndarray,
    quad_normals: np.ndarray,
    *,
    exempt: np.ndarray | None = None,
    sharp: np.ndarray | None = None,
) -> SparseCost:
    """Stretch squared chord lengths towards squared distances along the surface.

    Where the surface bends within the kernel's reach, or between the two sides of a thin
    part, the straight-line distance is shorter than the distance along the surface, so
    samples on either side crowd together in space. Each squared distance is multiplied
    by :func:`bend_factor` of the angle between the sample's and the quadrature point's
    normals: exact for points on a circular arc, 1 + theta^2 / 12 + O(theta^4) where the
    surface is nearly flat. Beside a sharp crease (``sharp``: the quadrature points near a
    feature line) the pairs take :func:`crease_factor` instead, exact for points placed
    symmetrically about the crease (2 at a right angle against the arc's 1.23).

    Parameters
    ----------
    cost : SparseCost
        Squared Euclidean costs.
    sample_normals : (n, 3) float array
        Unit normals at the samples.
    quad_normals : (m, 3) float array
        Unit normals at the quadrature points.
    exempt : (n,) bool array, optional
        Samples whose costs stay unstretched (samples on a sharp crease itself).
    sharp : (m,) bool array, optional
        Quadrature points beside a sharp crease, whose pairs take the crease's factor.

    Returns
    -------
    SparseCost
    """
    cosine = _pair_dot(
        cost.table, sample_normals.astype(np.float32), quad_normals.astype(np.float32), difference=False
    )
    factor = bend_factor(cosine)
    if sharp is not None and sharp.any():
        beside = sharp[cost.table.rows]
        factor[beside] = crease_factor(cosine[beside])
    if exempt is not None and exempt.any():
        factor[exempt[cost.table.indices]] = 1.0
    return SparseCost(table=cost.table, cost=cost.cost * factor, radius=cost.radius)
