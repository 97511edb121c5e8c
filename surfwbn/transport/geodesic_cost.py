"""Geodesic transport costs: each sample's distance along the surface, through the table of exceptions.

Samples move every iteration; each joins the graph of :mod:`surfwbn.transport.geodesic`
through its anchors, its nearest quadrature points facing the same way (normals within
60 degrees), and its distance to y_j is the shortest way in,

.. math::

    \\hat d(x, y_j) = \\max\\bigl(\\lVert x - y_j \\rVert,\\;
    \\min_a \\, \\lVert x - y_a \\rVert + D(a, j)\\bigr),

with D(a, j) the stored distance of an exception and the chord |y_a - y_j| otherwise.
Only the pairs of the Euclidean neighbour table that are exceptions for the sample's
nearest anchor are examined, so on smooth parts (and exactly on flat ones) geodesic and
Euclidean costs are the same. Pairs not connected along the surface within reach get at
least the search radius: their kernel is below the cut-off. The barycentric update then
moves a sample towards a stretched pair's quadrature point along the surface
(:func:`tangent_pull`), not through the gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..threads import query_workers
from .cost import SparseCost
from .geodesic import ANCHOR_COSINE, GeodesicTable

__all__ = [
    "SampleAnchors",
    "sample_anchors",
    "pairs_apart",
    "GeodesicCost",
    "geodesic_cost",
    "tangent_pull",
]

# a sample's anchors are among this many nearest quadrature points
_ANCHOR_CANDIDATES = 8


@dataclass(frozen=True)
class SampleAnchors:
    """The quadrature points through which each sample joins the graph.

    Attributes
    ----------
    index : (n, k) int array
        Each sample's k nearest quadrature points.
    distance : (n, k) float array
        Their distances |x - y_a|.
    valid : (n, k) bool array
        Those facing the same way (normals within 60 degrees) and within the table's
        anchor reach; at least the nearest one where none is.
    primary : (n,) int array
        The nearest valid one.
    """

    index: np.ndarray
    distance: np.ndarray
    valid: np.ndarray
    primary: np.ndarray


def sample_anchors(table: GeodesicTable, samples: np.ndarray, sample_normals: np.ndarray) -> SampleAnchors:
    """Join samples to the graph: their nearest quadrature points facing the same way.

    Parameters
    ----------
    table : GeodesicTable
    samples : (n, 3) float array
    sample_normals : (n, 3) float array
        Unit normals of the faces under the samples.

    Returns
    -------
    SampleAnchors
    """
    k = int(min(_ANCHOR_CANDIDATES, table.size))
    distance, index = table.quad_tree.query(samples, k=k, workers=query_workers())
    distance, index = distance.reshape(len(samples), k), index.reshape(len(samples), k)
    facing = np.einsum("ikd,id->ik", table.quad_normals[index], sample_normals) >= ANCHOR_COSINE
    valid = facing & (distance <= table.anchor_reach)
    valid[~valid.any(axis=1), 0] = True
    primary = index[np.arange(len(samples)), np.argmax(valid, axis=1)]
    return SampleAnchors(index=index, distance=distance, valid=valid, primary=primary)


def pairs_apart(
    table: GeodesicTable,
    samples: np.ndarray,
    sample_normals: np.ndarray,
    pairs: np.ndarray,
    *,
    below_cosine: float = 1.0,
) -> np.ndarray:
    """Which sample pairs are farther apart along the surface than through space.

    A pair is apart where its samples' anchors (:func:`sample_anchors`) lie on different
    connected parts, or are a pair of the table (their distance along the surface exceeds
    ``kappa`` times the chord: across a gap, a fold or a sharp crease) and the cosine of
    the samples' normals is below ``below_cosine``.

    Parameters
    ----------
    table : GeodesicTable
    samples : (n, 3) float array
    sample_normals : (n, 3) float array
    pairs : (p, 2) int array
        Sample indices.
    below_cosine : float
        E.g. -0.9 for the two sides of a thin gap only (normals facing away), not pairs
        across a crease.

    Returns
    -------
    (p,) bool array
    """
    anchor = sample_anchors(table, samples, sample_normals).primary
    a, b = anchor[pairs[:, 0]], anchor[pairs[:, 1]]
    listed, _ = table.lookup(a, b)
    cosine = np.einsum("ij,ij->i", sample_normals[pairs[:, 0]], sample_normals[pairs[:, 1]])
    return (listed & (cosine < below_cosine)) | (table.component[a] != table.component[b])


@dataclass(frozen=True)
class GeodesicCost:
    """Costs along the surface and which pairs they stretched.

    Attributes
    ----------
    cost : SparseCost
        The pairs of the Euclidean cost, with geodesic costs.
    stretched : (n_pairs,) bool array
        Pairs whose cost exceeds the squared chord (across a gap, a fold or a crease).
    toward : (n_stretched, 3) float array
        For each stretched pair, in order, a point on the way: the first quadrature point
        after the sample's anchor on the shortest path (the target where unknown).
    length : (n_stretched,) float array
        Their distance along the surface.
    """

    cost: SparseCost
    stretched: np.ndarray
    toward: np.ndarray
    length: np.ndarray


def geodesic_cost(
    table: GeodesicTable,
    cost: SparseCost,
    samples: np.ndarray,
    sample_normals: np.ndarray,
    quad_index: np.ndarray | None = None,
) -> GeodesicCost:
    """Replace squared chords by squared distances along the surface where they differ.

    Each sample joins the graph through its anchors (:func:`sample_anchors`); its distance
    to a quadrature point y_j is the shortest way in through an anchor,

    .. math::

        \\hat d(x, y_j) = \\max\\bigl(\\lVert x - y_j \\rVert,\\;
        \\min_a \\, \\lVert x - y_a \\rVert + D(a, j)\\bigr),

    with D(a, j) the stored graph distance where (a, j) is an exception and the chord
    |y_a - y_j| elsewhere. Only pairs that are exceptions for the sample's primary anchor
    are examined; every other pair keeps its chord.

    Parameters
    ----------
    table : GeodesicTable
    cost : SparseCost
        Squared Euclidean costs (:func:`~surfwbn.transport.cost.euclidean_cost`) of the samples and
        (a subset of) the quadrature points.
    samples : (n, 3) float array
    sample_normals : (n, 3) float array
    quad_index : (m_i,) int array, optional
        Quadrature index of each row of the cost when it covers a subset.

    Returns
    -------
    GeodesicCost
    """
    anchors = sample_anchors(table, samples, sample_normals)
    pairs = cost.table
    targets = pairs.rows if quad_index is None else quad_index[pairs.rows]
    hit, position = table.lookup(anchors.primary[pairs.indices], targets)
    stretched = np.zeros(len(cost.cost), dtype=bool)
    if not hit.any():
        return GeodesicCost(cost=cost, stretched=stretched, toward=np.zeros((0, 3)), length=np.zeros(0))
    values = cost.cost.copy()
    # pairs that stay beyond the search radius whichever anchor the way in takes (across
    # a gap): by the triangle inequality d >= D(a, j) / kappa - |x - y_a| for any anchor
    pair = np.flatnonzero(hit)
    sample = pairs.indices[pair]
    floor = (
        table.distance[position[pair]] / table.kappa
        - anchors.distance[sample, np.argmax(anchors.valid[sample], axis=1)]
    )
    far = floor >= table.reach - table.anchor_reach
    values[pair[far]] = np.maximum(values[pair[far]], np.square(floor[far]).astype(values.dtype))
    pair, sample = pair[~far], sample[~far]
    target = targets[pair]
    quad_points = table.quad_tree.data
    best = np.full(len(pair), np.inf)
    best_anchor = anchors.primary[sample]
    for slot in range(anchors.index.shape[1]):
        anchor = anchors.index[sample, slot]
        found, position = table.lookup(anchor, target)
        chord = np.linalg.norm(quad_points[anchor] - quad_points[target], axis=1)
        way_in = anchors.distance[sample, slot] + np.where(found, table.distance[position], chord)
        better = anchors.valid[sample, slot] & (way_in < best)
        best = np.where(better, way_in, best)
        best_anchor = np.where(better, anchor, best_anchor)
    raised = np.maximum(values[pair], np.square(best).astype(values.dtype))
    stretch = raised > values[pair]
    stretched[pair[stretch]] = True
    # the first step from the anchor: the node before the anchor on the path from the target
    found, position = table.lookup(target[stretch], best_anchor[stretch])
    step = np.where(found, table.previous[np.maximum(position, 0)], -1)
    step = np.where(step >= 0, step, target[stretch])
    values[pair] = raised
    return GeodesicCost(
        cost=SparseCost(table=pairs, cost=values, radius=cost.radius),
        stretched=stretched,
        toward=quad_points[step],
        length=np.sqrt(raised[stretch].astype(np.float64)),
    )


def tangent_pull(
    plan_values: np.ndarray,
    cost: GeodesicCost,
    samples: np.ndarray,
    sample_normals: np.ndarray,
    quad_points: np.ndarray,
) -> np.ndarray:
    """Plan-weighted displacements towards the quadrature points, along the surface.

    The barycentric update moves a sample by sum_j P_jk v_jk / sum_j P_jk with
    v_jk = y_j - x_k. For a stretched pair (y_j beyond a tight fold or a crease) that
    straight displacement points off the surface, into the gap; it is replaced by an
    approximation of the logarithmic map: the geodesic length, in the direction (within
    the sample's tangent plane) of the first step of the shortest path.

    Parameters
    ----------
    plan_values : (n_pairs,) float array
        Plan entries P_jk of the cost's pairs.
    cost : GeodesicCost
    samples : (n, 3) float array
    sample_normals : (n, 3) float array
    quad_points : (m_i, 3) float array
        Quadrature points of the cost's rows.

    Returns
    -------
    (n, 3) float array
        sum_j P_jk v_jk per sample.
    """
    pairs = cost.cost.table
    displacement = quad_points[pairs.rows] - samples[pairs.indices]
    stretched = cost.stretched
    owner = pairs.indices[stretched]
    normal = sample_normals[owner]
    way = cost.toward - samples[owner]
    way -= np.einsum("ij,ij->i", way, normal)[:, None] * normal
    norm = np.linalg.norm(way, axis=1)
    usable = norm > 0
    way[usable] *= (cost.length[usable] / norm[usable])[:, None]
    displacement[stretched] = way
    return np.column_stack(
        [
            np.bincount(pairs.indices, weights=plan_values * displacement[:, axis], minlength=len(samples))
            for axis in range(3)
        ]
    )
