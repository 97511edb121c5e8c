"""Sparse transport costs between samples and quadrature points over a KD-tree neighbourhood.

The entropic kernel exp(-C / eps) of a squared distance C decays like a Gaussian, so pairs
farther apart than ``radius = cutoff * sqrt(eps)`` carry a kernel value below
exp(-cutoff**2) of the kernel's peak (1.2e-4 at the default cutoff 3) and are dropped.
Every other pair is kept, row by row in compressed sparse row (CSR) order, so memory grows
with the number of pairs within the radius (about 10 per quadrature point at the
defaults), never with n * m.

Samples move little between iterations, so the neighbours are searched with a slightly
larger radius and reused: while no sample has moved by more than the slack since the
search, every pair within the cut-off radius is still among them and only the costs are
recomputed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from . import _kernels
from ._threads import query_workers

__all__ = [
    "NeighbourTable",
    "SparseCost",
    "neighbour_count",
    "neighbour_table",
    "euclidean_cost",
    "crease_factor",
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
        Sample of each pair, nearest first within a row.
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

    def is_current(self, samples: np.ndarray) -> bool:
        """Whether the pairs still include every pair within the cut-off for ``samples``."""
        if samples.shape != self.anchors.shape:
            return False
        moved = np.einsum("ij,ij->i", samples - self.anchors, samples - self.anchors)
        return bool(moved.max() <= self.slack**2)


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


def neighbour_table(
    samples: np.ndarray,
    quad_points: np.ndarray,
    radius: float,
    k: int,
    *,
    slack: float = 0.0,
    workers: int | None = None,
) -> NeighbourTable:
    """All samples within ``radius + slack`` of each quadrature point.

    Parameters
    ----------
    samples : (n, 3) float array
    quad_points : (m, 3) float array
    radius : float
        Cut-off radius of the cost.
    k : int
        First guess of the most neighbours of a point; the k-nearest query is repeated
        with a 1.5 times larger k for the points that have k neighbours inside the radius
        until none has, so that no pair is missed.
    slack : float
        Extra search distance that lets the pairs be reused while samples move less.
    workers : int, optional
        Threads for the KD-tree query (-1: all cores); ``SURFWBN_THREADS`` or all cores
        if omitted (:func:`surfwbn._threads.query_workers`).

    Returns
    -------
    NeighbourTable
        Every quadrature point keeps at least its nearest sample, even beyond the radius,
        so that it can always send its mass somewhere.
    """
    n, m = len(samples), len(quad_points)
    workers = query_workers(len(quad_points)) if workers is None else workers
    search = radius + slack
    tree = cKDTree(samples)
    k = int(min(max(k, 1), n))
    # rows whose k nearest all lie inside the radius may have more: only those are
    # queried again, with a 1.5 times larger k, until none is full
    counts = np.zeros(m, dtype=np.int64)
    found = []
    todo = np.arange(m)
    while len(todo):
        distance, index = tree.query(quad_points[todo], k=k, distance_upper_bound=search, workers=workers)
        distance = distance.reshape(len(todo), k)
        index = index.reshape(len(todo), k)
        if _kernels.AVAILABLE:
            # finite distances come first in each row (nearest first)
            row_counts = _kernels.finite_counts(distance)
        else:
            row_counts = np.isfinite(distance).sum(axis=1)
        full = np.zeros(len(todo), dtype=bool) if k >= n else row_counts == k
        empty = row_counts == 0
        if empty.any():
            _, nearest = tree.query(quad_points[todo[empty]], k=1, workers=workers)
            index[empty, 0] = nearest
            row_counts[empty] = 1
        if not full.any():
            counts[todo] = row_counts
            found.append((todo, row_counts, index))
            break
        done = ~full
        counts[todo[done]] = row_counts[done]
        found.append((todo[done], row_counts[done], index[done]))
        todo = todo[full]
        k = int(min(np.ceil(1.5 * k), n))
    index_type = np.int32 if counts.sum() < np.iinfo(np.int32).max else np.int64
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(index_type)
    indices = np.empty(int(indptr[-1]), dtype=np.int32)
    for rows, row_counts, index in found:
        # each row's pairs, nearest first, at its place in the CSR order
        if _kernels.AVAILABLE:
            _kernels.scatter_rows(rows, index, row_counts, indptr, indices)
        else:
            valid = np.arange(index.shape[1]) < row_counts[:, None]
            rank = np.cumsum(valid, axis=1)[valid] - 1
            indices[np.repeat(indptr[rows], row_counts) + rank] = index[valid]
    return NeighbourTable(
        indptr=indptr,
        indices=indices,
        rows=np.repeat(np.arange(m, dtype=np.int32), counts),
        anchors=np.array(samples, dtype=np.float64),
        search_radius=float(search),
        slack=float(slack),
    )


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


def crease_corrected_cost(
    cost: SparseCost, sample_normals: np.ndarray, quad_normals: np.ndarray
) -> SparseCost:
    """Stretch squared chord lengths towards squared distances along the surface.

    Across a sharp crease, or between the two sides of a thin part, the straight-line
    distance is shorter than the distance along the surface, so samples on either side
    crowd together in space. Each squared distance is multiplied by :func:`crease_factor`
    of the angle between the sample's and the quadrature point's normals: exact for points
    placed symmetrically about a sharp crease, 1 + theta^2 / 4 + O(theta^4) on smooth parts
    (where theta, and so the change, is small).

    Parameters
    ----------
    cost : SparseCost
        Squared Euclidean costs.
    sample_normals : (n, 3) float array
        Unit normals at the samples.
    quad_normals : (m, 3) float array
        Unit normals at the quadrature points.

    Returns
    -------
    SparseCost
    """
    cosine = _pair_dot(
        cost.table, sample_normals.astype(np.float32), quad_normals.astype(np.float32), difference=False
    )
    return SparseCost(table=cost.table, cost=cost.cost * crease_factor(cosine), radius=cost.radius)
