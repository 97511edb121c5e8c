"""Six-fold orientational order of point sets (Q6), in the plane and on a surface.

1 for a hexagonal lattice, about 0.3 for random points: how close each point's neighbours
come to a regular hexagon around it.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay, cKDTree

from .._geometry import tangent_frames

__all__ = ["bond_orientational_order", "orientational_order"]


def bond_orientational_order(points_2d: np.ndarray, *, mask: np.ndarray | None = None) -> float:
    """Mean local six-fold bond-orientational order |psi_6| over Delaunay neighbours.

    .. math::

        Q_6 = \\frac{1}{N} \\sum_i \\Big| \\frac{1}{k_i} \\sum_{j \\in N(i)} e^{6 i \\theta_{ij}} \\Big|

    with theta_ij the angle of the edge i -> j. It is 1 for a hexagonal lattice and about
    0.3-0.4 for random points.

    Parameters
    ----------
    points_2d : (n, 2) float array
    mask : (n,) bool array, optional
        Points to average over (neighbours still come from all points).

    Returns
    -------
    float
    """
    points_2d = np.asarray(points_2d, dtype=np.float64)[:, :2]
    triangulation = Delaunay(points_2d)
    simplices = triangulation.simplices
    edges = np.concatenate([simplices[:, [0, 1]], simplices[:, [1, 2]], simplices[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    both = np.concatenate([edges, edges[:, ::-1]])
    delta = points_2d[both[:, 1]] - points_2d[both[:, 0]]
    phase = np.exp(6j * np.arctan2(delta[:, 1], delta[:, 0]))
    n = len(points_2d)
    total = np.bincount(both[:, 0], weights=phase.real, minlength=n) + 1j * np.bincount(
        both[:, 0], weights=phase.imag, minlength=n
    )
    degree = np.bincount(both[:, 0], minlength=n)
    local = np.abs(total) / np.maximum(degree, 1)
    if mask is not None:
        local = local[mask]
    return float(local.mean())


def _link_order(points_2d: np.ndarray, indptr: np.ndarray, indices: np.ndarray, anchors: np.ndarray):
    """PSA's orientational order terms of the anchors of a Delaunay triangulation."""
    degree = np.diff(indptr)[anchors]
    owner = np.repeat(anchors, degree)
    first = np.repeat(np.cumsum(degree) - degree, degree)
    neighbour = indices[np.repeat(indptr[anchors], degree) + np.arange(len(owner)) - first].astype(np.int64)
    offset = points_2d[neighbour] - points_2d[owner]
    angle = np.arctan2(offset[:, 1], offset[:, 0])
    order = np.lexsort((angle, owner))  # neighbours of each anchor by angle around it
    owner, neighbour = owner[order], neighbour[order]
    start = np.repeat(np.cumsum(degree) - degree, degree)
    rank = np.arange(len(owner)) - start
    following = neighbour[start + (rank + 1) % np.repeat(degree, degree)]
    edge = points_2d[neighbour] - points_2d[following]
    phase = np.exp(6j * np.arctan2(edge[:, 1], edge[:, 0]))
    groups = np.repeat(np.arange(len(anchors)), degree)
    total = np.bincount(groups, weights=phase.real, minlength=len(anchors)) + 1j * np.bincount(
        groups, weights=phase.imag, minlength=len(anchors)
    )
    return np.abs(total), degree, owner, neighbour


def orientational_order(
    points: np.ndarray,
    normals: np.ndarray | None = None,
    *,
    periodic: bool = False,
    neighbours: int = 14,
    mask: np.ndarray | None = None,
) -> float:
    """Orientational order as the PSA tool and Table I compute it (Q6).

    .. math::

        Q_6 = \\frac{\\sum_i \\big| \\sum_{k} e^{6 i \\phi_{ik}} \\big|}{\\sum_i n_i}

    where, for each point i with n_i Delaunay neighbours taken in angular order, phi_ik is
    the angle of the edge between its consecutive neighbours k and k + 1 (the sides of
    its link polygon). 1 for a hexagonal lattice (the link is a regular hexagon, its
    sides differ by 60 degrees); about 0.3 for random points.

    Parameters
    ----------
    points : (n, 2) or (n, 3) float array
    normals : (n, 3) float array, optional
        For points on a surface: each point's link is taken from the Delaunay
        triangulation of its ``neighbours`` nearest points projected onto its tangent
        plane. Without normals the points are planar (their x, y).
    periodic : bool
        Planar points on the unit torus (the PSA convention): images of the points within
        4 / sqrt(n) of the border are added before triangulating.
    neighbours : int
        Size of the local patch on surfaces.
    mask : (n,) bool array, optional
        Points to average over (e.g. away from a border); links still use all points.

    Returns
    -------
    float

    Examples
    --------
    >>> from surfwbn.analysis import hex_lattice
    >>> round(orientational_order(hex_lattice(26, 30), periodic=True), 4)
    1.0
    """
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    if normals is None:
        xy = points[:, :2]
        if periodic:
            xy = np.mod(xy, 1.0)
            margin = 4.0 / np.sqrt(n)
            shifted = [xy]
            for u in (-1, 0, 1):
                for v in (-1, 0, 1):
                    if u or v:
                        copy = xy + (u, v)
                        keep = np.all((copy >= -margin) & (copy <= 1 + margin), axis=1)
                        shifted.append(copy[keep])
            xy = np.vstack(shifted)
        indptr, indices = Delaunay(xy).vertex_neighbor_vertices
        anchors = np.arange(n) if mask is None else np.flatnonzero(mask)
        total, degree, _, _ = _link_order(xy, indptr, indices, anchors)
        return float(total.sum() / degree.sum())
    # surfaces: each point's Voronoi neighbours among its nearest points in its tangent plane
    k = int(min(neighbours, n - 1))
    _, near = cKDTree(points).query(points, k=k + 1)
    t1, t2 = tangent_frames(np.asarray(normals, dtype=np.float64), reference="x")
    delta = points[near[:, 1:]] - points[:, None, :]
    local = np.stack([np.einsum("nkd,nd->nk", delta, t1), np.einsum("nkd,nd->nk", delta, t2)], axis=-1)
    linked, bounded = _voronoi_neighbours(local)
    angle = np.arctan2(local[..., 1], local[..., 0])
    angle = np.where(linked, angle, np.inf)
    order = np.argsort(angle, axis=1)
    ordered = np.take_along_axis(local, order[..., None], axis=1)
    degree = linked.sum(axis=1)
    rank = np.arange(k)[None, :]
    following = np.take_along_axis(ordered, ((rank + 1) % np.maximum(degree, 1)[:, None])[..., None], axis=1)
    edge = ordered - following
    phase = np.where(rank < degree[:, None], np.exp(6j * np.arctan2(edge[..., 1], edge[..., 0])), 0)
    inside = bounded & (degree >= 3)
    if mask is not None:
        inside &= np.asarray(mask, dtype=bool)
    if not inside.any():
        return float("nan")
    return float(np.abs(phase.sum(axis=1))[inside].sum() / degree[inside].sum())


def _voronoi_neighbours(local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which of each point's k planar neighbours share an edge of its Voronoi cell.

    Parameters
    ----------
    local : (n, k, 2) float array
        Neighbours relative to the point (at the origin).

    Returns
    -------
    linked : (n, k) bool array
        Neighbour j is a Delaunay neighbour of the point within its patch: the bisector
        x . p_j = |p_j|^2 / 2 keeps a segment inside every other half-plane
        x . p_l <= |p_l|^2 / 2.
    bounded : (n,) bool array
        The cell is bounded (the point is not on the hull of its patch).
    """
    p = local
    half = 0.5 * np.sum(p * p, axis=-1)  # (n, k)
    direction = np.stack([-p[..., 1], p[..., 0]], axis=-1)  # along each bisector
    # point of bisector j: p_j / 2 + t q_j; constraint l: t (q_j . p_l) <= |p_l|^2/2 - p_j/2 . p_l
    slope = np.einsum("njd,nld->njl", direction, p)
    room = half[:, None, :] - 0.5 * np.einsum("njd,nld->njl", p, p)
    k = p.shape[1]
    other = ~np.eye(k, dtype=bool)[None]
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = room / slope
    upper = np.where(other & (slope > 0), bound, np.inf).min(axis=2)
    lower = np.where(other & (slope < 0), bound, -np.inf).max(axis=2)
    blocked = np.any(other & (slope == 0) & (room < 0), axis=2)
    linked = (lower < upper) & ~blocked
    bounded = ~np.any(linked & (np.isinf(upper) | np.isinf(lower)), axis=1)
    return linked, bounded
