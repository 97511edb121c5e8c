"""Sparse transport costs between samples and quadrature points over a KD-tree neighbourhood.

The entropic kernel exp(-C / eps) of a squared distance C decays like a Gaussian, so pairs
farther apart than ``radius = cutoff * sqrt(eps)`` carry a kernel value below
exp(-cutoff**2) of the kernel's peak (1.2e-4 at the default cutoff 3) and are dropped.
Each quadrature point keeps its nearest samples inside that radius in a fixed-width table,
so memory is m * k, never n * m.

Samples move little between iterations, so the neighbour table is searched with a slightly
larger radius and reused: while no sample has moved by more than the slack since the
search, every pair within the cut-off radius is still in the table and only the costs are
recomputed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["NeighbourTable", "SparseCost", "neighbour_count", "neighbour_table", "euclidean_cost"]


@dataclass(frozen=True)
class NeighbourTable:
    """Nearby samples of each quadrature point, found by one KD-tree search.

    Attributes
    ----------
    indices : (m, k) int array
        Sample index of each slot; unused slots hold 0 and are masked by ``valid``.
    valid : (m, k) bool array
        Slots that hold a sample.
    gather : (m, k) int array
        As ``indices`` but unused slots hold n, the index of a sentinel point appended
        far away when costs are computed, so that they get a huge cost and a zero kernel
        without any masking.
    anchors : (n, 3) float array
        Sample positions at the search; the table stays complete for the cut-off radius
        while every sample is within ``slack`` of its anchor.
    search_radius : float
        Radius searched: cut-off radius plus slack.
    slack : float
        How far samples may move before the table must be searched again.
    truncated_rows : int
        Rows whose k slots are all filled, so that a sample inside the search radius may
        have been left out (the caller widens k when this is not small).
    """

    indices: np.ndarray
    valid: np.ndarray
    gather: np.ndarray
    anchors: np.ndarray
    search_radius: float
    slack: float
    truncated_rows: int

    def is_current(self, samples: np.ndarray) -> bool:
        """Whether the table still holds every pair within the cut-off for ``samples``."""
        if samples.shape != self.anchors.shape:
            return False
        moved = np.einsum("ij,ij->i", samples - self.anchors, samples - self.anchors)
        return bool(moved.max() <= self.slack**2)


@dataclass(frozen=True)
class SparseCost:
    """Squared distances from each quadrature point to its nearby samples.

    Attributes
    ----------
    indices : (m, k) int array
        Sample index of each kept pair; padded entries hold 0.
    cost : (m, k) float array
        Squared distance of each kept pair; padded entries hold a huge value.
    radius : float
        The cut-off distance.
    """

    indices: np.ndarray
    cost: np.ndarray
    radius: float

    @property
    def n_pairs(self) -> int:
        """Number of pairs within the cut-off radius."""
        return int(np.count_nonzero(self.cost <= self.radius**2))


def neighbour_count(radius: float, sample_density: float, *, margin: float = 1.3) -> int:
    """Table width k that holds every sample within ``radius`` for an even layout.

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
        At least 8.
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
    workers: int = -1,
) -> NeighbourTable:
    """Search the samples within ``radius + slack`` of each quadrature point.

    Parameters
    ----------
    samples : (n, 3) float array
    quad_points : (m, 3) float array
    radius : float
        Cut-off radius of the cost.
    k : int
        Table width (clipped to n).
    slack : float
        Extra search distance that lets the table be reused while samples move less.
    workers : int
        Threads for the KD-tree query (-1: all cores).

    Returns
    -------
    NeighbourTable
        Every quadrature point keeps at least its nearest sample, even beyond the radius,
        so that it can always send its mass somewhere.
    """
    k = int(min(k, len(samples)))
    search = radius + slack
    tree = cKDTree(samples)
    distance, index = tree.query(quad_points, k=k, distance_upper_bound=search, workers=workers)
    distance = distance.reshape(len(quad_points), k)
    index = index.reshape(len(quad_points), k)
    empty = ~np.isfinite(distance[:, 0])
    if empty.any():
        _, nearest = tree.query(quad_points[empty], k=1, workers=workers)
        index[empty, 0] = nearest
        distance[empty, 0] = 0.0
    valid = np.isfinite(distance)
    gather = np.where(valid, index, len(samples)).astype(np.int32)
    index[~valid] = 0
    truncated = int(np.count_nonzero(valid[:, -1])) if k < len(samples) else 0
    return NeighbourTable(
        indices=index.astype(np.int32),
        valid=valid,
        gather=gather,
        anchors=np.array(samples, dtype=np.float64),
        search_radius=float(search),
        slack=float(slack),
        truncated_rows=truncated,
    )


def euclidean_cost(
    table: NeighbourTable, samples: np.ndarray, quad_points: np.ndarray, radius: float
) -> SparseCost:
    """Squared Euclidean costs on the pairs of a neighbour table.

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
        search radius are kept (their kernel is below exp(-cutoff**2) anyway); unused
        slots get the cost of a point 1e6 domain sizes away, which no kernel survives.

    Returns
    -------
    SparseCost
        Costs in float32 (relative precision 6e-8 is far below the kernel's tolerance).
    """
    # differences are taken in float32 after moving the origin onto the surface, so that a
    # mesh far from the coordinate origin keeps its precision; axis by axis, which is
    # several times faster than broadcasting (m, k, 3) arrays
    origin = quad_points[0]
    extent = float(np.ptp(quad_points, axis=0).max()) + (radius if np.isfinite(radius) else 0.0)
    sentinel = origin + 1e6 * max(extent, np.finfo(np.float32).tiny)
    local_samples = (np.vstack([samples, sentinel]) - origin).astype(np.float32)
    local_quad = (quad_points - origin).astype(np.float32)
    cost = np.zeros(table.gather.shape, dtype=np.float32)
    for axis in range(3):
        offset = local_samples[:, axis][table.gather]
        offset -= local_quad[:, axis, None]
        offset *= offset
        cost += offset
    return SparseCost(indices=table.indices, cost=cost, radius=float(radius))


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
    cost: SparseCost, table: NeighbourTable, sample_normals: np.ndarray, quad_normals: np.ndarray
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
        Squared Euclidean costs on ``table``.
    table : NeighbourTable
    sample_normals : (n, 3) float array
        Unit normals at the samples.
    quad_normals : (m, 3) float array
        Unit normals at the quadrature points.

    Returns
    -------
    SparseCost
    """
    padded = np.vstack([sample_normals, [0.0, 0.0, 1.0]]).astype(np.float32)
    quad = quad_normals.astype(np.float32)
    cosine = np.zeros(table.gather.shape, dtype=np.float32)
    for axis in range(3):
        component = padded[:, axis][table.gather]
        component *= quad[:, axis, None]
        cosine += component
    return SparseCost(indices=cost.indices, cost=cost.cost * crease_factor(cosine), radius=cost.radius)
