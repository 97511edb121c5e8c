"""Consistent orientation of unoriented normals over a spanning tree of the k-NN graph."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
from scipy.spatial import cKDTree

from ..threads import query_workers

__all__ = ["orient_normals"]

# a spanning-tree edge costs 1 - |n_i . n_j| (Hoppe et al. 1992) plus this much per mean
# neighbour distance: on a plane, where every cost is about 0, the tree keeps to near neighbours
_DISTANCE_WEIGHT = 1e-3


def orient_normals(points: np.ndarray, normals: np.ndarray, *, neighbours: int = 16) -> np.ndarray:
    """Flip unoriented normals so that neighbours agree, as far as a spanning tree can tell.

    The ``neighbours`` nearest points of each point are joined by edges costing
    ``1 - |n_i . n_j|`` (nearly parallel planes are cheap, after Hoppe et al. 1992); over a
    minimum spanning tree of that graph, each part's orientation is propagated from the
    point farthest from the part's centroid, whose normal is turned away from it, flipping
    a normal wherever it disagrees with its parent's (``n_i . n_j < 0``). It needs no
    triangulation, so it also holds where a Delaunay-based method fails on co-planar,
    co-circular or grid-like points.

    Parameters
    ----------
    points : (n, 3) float array
    normals : (n, 3) float array
        Unit normals, either sign.
    neighbours : int
        Neighbours per point in the graph.

    Returns
    -------
    (n, 3) float array
        The normals, some flipped.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> p = rng.normal(size=(500, 3))
    >>> p /= np.linalg.norm(p, axis=1, keepdims=True)
    >>> signs = np.where(rng.random(500) < 0.5, -1.0, 1.0)[:, None]
    >>> bool((np.einsum("ij,ij->i", orient_normals(p, signs * p), p) > 0).all())  # outwards
    True
    """
    n = len(points)
    k = int(min(neighbours, n - 1))
    if k < 1:
        return normals.copy()
    distance, index = cKDTree(points).query(points, k=k + 1, workers=query_workers())
    rows = np.repeat(np.arange(n), k)
    cols = index[:, 1:].ravel()
    scale = max(float(distance[:, 1:].mean()), np.finfo(float).tiny)
    agreement = np.abs(np.einsum("id,id->i", normals[rows], normals[cols]))
    # strictly positive: the spanning tree ignores zero-weight edges
    cost = np.clip(1.0 - agreement, 0.0, None) + _DISTANCE_WEIGHT * (distance[:, 1:].ravel() / scale) + 1e-12
    graph = coo_matrix((cost, (rows, cols)), shape=(n, n)).tocsr()
    tree = minimum_spanning_tree(graph)
    parts, label = connected_components(tree, directed=False)
    sign = np.ones(n)
    by_part = np.argsort(label, kind="stable")
    for members in np.split(by_part, np.cumsum(np.bincount(label, minlength=parts))[:-1]):
        offset = points[members] - points[members].mean(axis=0)
        root = int(members[np.argmax(np.einsum("id,id->i", offset, offset))])
        order, parent = breadth_first_order(tree, root, directed=False, return_predecessors=True)
        root_sign = 1.0 if normals[root] @ (points[root] - points[members].mean(axis=0)) >= 0 else -1.0
        _propagate(sign, order, parent, normals, root_sign)
    return normals * sign[:, None]


def _propagate(
    sign: np.ndarray, order: np.ndarray, parent: np.ndarray, normals: np.ndarray, root_sign: float
) -> None:
    # each node's sign from its parent's, in breadth-first order (parents first): flipped
    # where the two normals disagree; writes into ``sign``
    child = order[1:]
    agree = np.einsum("id,id->i", normals[child], normals[parent[child]]) >= 0
    flip = dict(zip(child.tolist(), agree.tolist(), strict=True))
    value = {int(order[0]): root_sign}
    for node, up in zip(child.tolist(), parent[child].tolist(), strict=True):
        value[node] = value[up] if flip[node] else -value[up]
    sign[np.fromiter(value.keys(), dtype=np.int64, count=len(value))] = np.fromiter(
        value.values(), dtype=np.float64, count=len(value)
    )
