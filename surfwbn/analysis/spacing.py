"""Spacing and uniformity statistics of point sets (pure functions, no plotting).

Distances are reported relative to the hexagonal spacing
d_hex = sqrt(2 A / (sqrt(3) N)), the nearest-neighbour distance of N points in a perfect
hexagonal lattice on area A: delta_min = min_i d_i / d_hex and delta_avg = mean_i d_i / d_hex
with d_i the distance from point i to its nearest neighbour (Schlomer et al. 2011; the
paper's Table I).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from .._geometry import hex_spacing
from ..transport.quadrature import voronoi_centroids

if TYPE_CHECKING:
    from ..sampler import SamplerState, SamplingProblem

__all__ = [
    "SpacingStats",
    "hex_spacing",
    "spacing_stats",
    "nearest_distances",
    "same_sheet_stats",
    "capacity_stats",
    "captured_areas",
    "CapacityStats",
    "interior_mask_square",
    "conflicts_ratio",
    "centroid_conflicts_ratio",
    "plan_conflicts_ratio",
    "relative_radius",
    "coverage_radius",
]


@dataclass(frozen=True)
class SpacingStats:
    """Nearest-neighbour statistics relative to the hexagonal spacing.

    Attributes
    ----------
    delta_min, delta_avg : float
        Minimum and mean nearest-neighbour distance over d_hex.
    p01, p05 : float
        1st and 5th percentile of the same.
    d_hex : float
        The hexagonal spacing, in length units.
    count : int
        Points the statistics are taken over.
    """

    delta_min: float
    delta_avg: float
    p01: float
    p05: float
    d_hex: float
    count: int


def spacing_stats(points: np.ndarray, area: float, *, mask: np.ndarray | None = None) -> SpacingStats:
    """Nearest-neighbour spacing of a point set.

    Parameters
    ----------
    points : (n, d) float array
    area : float
        Area of the domain the n points cover.
    mask : (n,) bool array, optional
        Points to report on (e.g. away from a border); neighbours are searched among all.

    Returns
    -------
    SpacingStats

    Examples
    --------
    >>> g = np.stack(np.meshgrid(np.arange(10.0), np.arange(10.0)), -1).reshape(-1, 2)
    >>> round(spacing_stats(g, 100.0).delta_avg, 4)  # square grid: d = 1, d_hex = 1.0746
    0.9306
    """
    points = np.asarray(points, dtype=np.float64)
    return _relative_spacing(nearest_distances(points), area, len(points), mask)


def nearest_distances(points: np.ndarray) -> np.ndarray:
    """The distance from each point to its nearest neighbour.

    Parameters
    ----------
    points : (n, d) float array
        At least two points.

    Returns
    -------
    (n,) float array
        In the points' units.

    Examples
    --------
    >>> nearest_distances(np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.0]]))
    array([3., 1., 1.])
    """
    points = np.asarray(points, dtype=np.float64)
    distance, _ = cKDTree(points).query(points, k=2)
    return distance[:, 1]


def same_sheet_stats(
    points: np.ndarray, normals: np.ndarray, area: float, *, mask: np.ndarray | None = None
) -> SpacingStats:
    """Nearest-neighbour spacing within one sheet: among the points whose normals agree.

    Across a part thinner than the spacing (a cow's ear, two sides of a sheet) the
    nearest point in space lies on the other side, so the 3D statistics are bounded by
    the thickness however well each side is spread. Here each point's neighbour is the
    nearest point j with n_i . n_j > 0, which on a thin two-sided part is the nearest
    point of its own side. A point with no such point keeps its 3D nearest neighbour.

    Parameters
    ----------
    points : (n, 3) float array
    normals : (n, 3) float array
        Unit normals of the surface at the points, consistently oriented.
    area : float
        Area of the surface the n points cover.
    mask : (n,) bool array, optional
        Points to report on; neighbours are searched among all.

    Returns
    -------
    SpacingStats
        As :func:`spacing_stats`, over d_hex of all n points on ``area``.
    """
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    if normals.shape != points.shape:
        raise ValueError(f"normals must have the shape of points {points.shape}, got {normals.shape}")
    n = len(points)
    if n < 2:
        raise ValueError(f"need at least 2 points for a nearest neighbour, got {n}")
    nearest, _ = _nearest_agreeing(cKDTree(points), normals, points, normals, exclude=np.arange(n))
    return _relative_spacing(nearest, area, n, mask)


def _nearest_agreeing(
    tree: cKDTree,
    normals: np.ndarray,
    query_points: np.ndarray,
    query_normals: np.ndarray,
    *,
    exclude: np.ndarray | None = None,
    min_cosine: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    # for each query, the nearest point j of the tree whose normal agrees with the query's
    # (n_j . n_q > min_cosine), other than exclude[q]: (q,) distances and indices; where
    # none agrees, the nearest such point whatever its normal
    q, n = len(query_points), tree.n
    skip = 0 if exclude is None else 1
    distance_out, index_out = np.full(q, np.inf), np.zeros(q, dtype=np.int64)
    todo = np.arange(q)
    k = min(16, n)
    while len(todo):
        distance, index = tree.query(query_points[todo], k=k)
        distance, index = distance.reshape(len(todo), k), index.reshape(len(todo), k)
        agree = np.einsum("ij,ikj->ik", query_normals[todo], normals[index]) > min_cosine
        if exclude is not None:
            agree &= index != exclude[todo][:, None]
        found = agree.any(axis=1)
        first = np.argmax(agree, axis=1)
        distance_out[todo[found]] = distance[found, first[found]]
        index_out[todo[found]] = index[found, first[found]]
        if k == n:
            distance_out[todo[~found]] = distance[~found, skip]
            index_out[todo[~found]] = index[~found, skip]
            break
        todo, k = todo[~found], min(4 * k, n)
    return distance_out, index_out


def _relative_spacing(nearest: np.ndarray, area: float, n: int, mask: np.ndarray | None) -> SpacingStats:
    # each point's nearest-neighbour distance, (n,), as statistics relative to d_hex
    if mask is not None:
        nearest = nearest[mask]
    d_hex = hex_spacing(area, n)
    relative = nearest / d_hex
    return SpacingStats(
        delta_min=float(relative.min()),
        delta_avg=float(relative.mean()),
        p01=float(np.percentile(relative, 1)),
        p05=float(np.percentile(relative, 5)),
        d_hex=d_hex,
        count=int(len(relative)),
    )


def interior_mask_square(points: np.ndarray, margin: float = 0.05) -> np.ndarray:
    """Points of the unit square at least ``margin`` away from its border, shape (n,) bool."""
    xy = np.asarray(points)[:, :2]
    return np.all((xy >= margin) & (xy <= 1 - margin), axis=1)


@dataclass(frozen=True)
class CapacityStats:
    """Area captured by each sample under nearest-sample assignment.

    Attributes
    ----------
    cv : float
        Coefficient of variation (std / mean) of the captured areas.
    max_over_mean : float
        Largest captured area over the mean.
    min_over_mean : float
        Smallest captured area over the mean.
    """

    cv: float
    max_over_mean: float
    min_over_mean: float


# normals facing away more than this: the two sides of a thin part (a crease's two faces,
# at right angles or sharper than that, still count as one sheet for the capacity)
_FACING_AWAY = -0.5


def captured_areas(
    points: np.ndarray,
    quad_points: np.ndarray,
    quad_masses: np.ndarray,
    *,
    normals: np.ndarray | None = None,
    quad_normals: np.ndarray | None = None,
) -> np.ndarray:
    """Area (mass) each sample captures when every quadrature point goes to its nearest sample.

    With ``normals`` and ``quad_normals``, each quadrature point goes to the nearest sample
    on its own sheet, the nearest whose normal does not face away from its own
    (n_sample . n_quad > -1/2; the nearest of all where none does): on a part thinner than
    the spacing the nearest sample in space may sit on the other side, and the captured
    areas would measure the thickness rather than the spread.

    Parameters
    ----------
    points : (n, 3) float array
        Samples.
    quad_points : (m, 3) float array
        A dense area-weighted quadrature of the surface (m >> n).
    quad_masses : (m,) float array
        Its masses (areas).
    normals : (n, 3) float array, optional
        Unit normals at the samples, consistently oriented.
    quad_normals : (m, 3) float array, optional
        Unit normals at the quadrature points, oriented as ``normals``.

    Returns
    -------
    (n,) float array
        Captured mass per sample, in the units of ``quad_masses``; they sum to its total.

    Examples
    --------
    >>> grid = np.stack(np.meshgrid(np.arange(4.0), [0.0], [0.0]), -1).reshape(-1, 3)
    >>> captured_areas(np.array([[0.0, 0, 0], [3.0, 0, 0]]), grid, np.ones(4)).tolist()
    [2.0, 2.0]
    """
    if (normals is None) != (quad_normals is None):
        raise ValueError("give both normals and quad_normals, or neither")
    if normals is None:
        _, owner = cKDTree(points).query(quad_points, k=1)
    else:
        normals, quad_normals = np.asarray(normals, np.float64), np.asarray(quad_normals, np.float64)
        if normals.shape != np.shape(points) or quad_normals.shape != np.shape(quad_points):
            raise ValueError(
                f"normals must have the shape of points {np.shape(points)} and quad_normals that of "
                f"quad_points {np.shape(quad_points)}, got {normals.shape} and {quad_normals.shape}"
            )
        tree = cKDTree(points)
        _, owner = _nearest_agreeing(tree, normals, quad_points, quad_normals, min_cosine=_FACING_AWAY)
    return np.bincount(owner, weights=quad_masses, minlength=len(points))


def capacity_stats(
    points: np.ndarray,
    quad_points: np.ndarray,
    quad_masses: np.ndarray,
    *,
    normals: np.ndarray | None = None,
    quad_normals: np.ndarray | None = None,
) -> CapacityStats:
    """Capacity (Voronoi area) uniformity of samples, measured with a dense quadrature.

    With ``normals`` and ``quad_normals``, the same-sheet capacity (see :func:`captured_areas`).

    Parameters
    ----------
    points : (n, 3) float array
        Samples.
    quad_points : (m, 3) float array
        A dense area-weighted quadrature of the surface (m >> n).
    quad_masses : (m,) float array
        Its masses.
    normals, quad_normals : (n, 3) and (m, 3) float arrays, optional
        Unit normals at the samples and at the quadrature points.

    Returns
    -------
    CapacityStats
    """
    captured = captured_areas(points, quad_points, quad_masses, normals=normals, quad_normals=quad_normals)
    mean = captured.mean()
    return CapacityStats(
        cv=float(captured.std() / mean),
        max_over_mean=float(captured.max() / mean),
        min_over_mean=float(captured.min() / mean),
    )


def conflicts_ratio(
    points: np.ndarray, classes: np.ndarray, quad_points: np.ndarray, quad_masses: np.ndarray
) -> float:
    """How far apart the Voronoi centroids of a sample are in its class and in the union.

    .. math::

        R = \\frac{\\sum_{i, j} \\lVert C^I(x_i^j) - C^C(x_i^j) \\rVert}{\\sum_{i, j} D(x_i^j)}

    with C^I the centroid of the sample's Voronoi cell among its own class, C^C among all
    samples, and D the distance to its nearest neighbour among all samples (Qin et al.
    2017, Section 4, Fig. 9). Cells are measured on a dense quadrature.

    Parameters
    ----------
    points : (N, 3) float array
    classes : (N,) int array
    quad_points : (m, 3) float array
        A dense area-weighted quadrature of the domain (m >> N).
    quad_masses : (m,) float array

    Returns
    -------
    float
        0 when no class pulls a sample elsewhere than the union does.
    """
    points = np.asarray(points, dtype=np.float64)
    union = voronoi_centroids(points, quad_points, quad_masses)
    own = np.empty_like(points)
    for c in np.unique(classes):
        members = classes == c
        own[members] = voronoi_centroids(points[members], quad_points, quad_masses)
    return centroid_conflicts_ratio(points, own, union)


def centroid_conflicts_ratio(
    points: np.ndarray, own_centroids: np.ndarray, union_centroids: np.ndarray
) -> float:
    """The conflicts ratio R of Fig. 9 for given desired centroids.

    Parameters
    ----------
    points : (N, d) float array
        Samples of all classes.
    own_centroids, union_centroids : (N, d) float arrays
        Where each sample's own class and the union would move it: Voronoi centroids
        (:func:`conflicts_ratio`) or the barycentres of entropic transport plans
        (:func:`plan_conflicts_ratio`).

    Returns
    -------
    float
        sum ||own - union|| / sum D, D the nearest-neighbour distance among all samples.
    """
    points = np.asarray(points, dtype=np.float64)
    distance, _ = cKDTree(points).query(points, k=2)
    gap = np.linalg.norm(np.asarray(own_centroids) - np.asarray(union_centroids), axis=1)
    return float(gap.sum() / distance[:, 1].sum())


def plan_conflicts_ratio(problem: SamplingProblem, state: SamplerState) -> float:
    """The conflicts ratio R of Fig. 9 with the sampler's own desired centroids.

    In Wasserstein blue noise the place a measure asks of a sample is the barycentre of
    the mass its entropic plan sends there, not a Voronoi centroid; R compares the
    barycentre asked by the sample's class with the one asked by the union of all
    classes. A larger eps spreads the plans, so the two agree better and R falls (the
    paper's finding).

    Parameters
    ----------
    problem : SamplingProblem
        With several classes and the union among its measures.
    state : SamplerState
        Usually the final state of a run.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If the problem has one class, or no measure holds every class.
    """
    from ..sampler import desired_centroids

    n_classes = problem.spec.n_classes
    measures = problem.measures
    union_index = [i for i, m in enumerate(measures) if len(m.members) == n_classes]
    if n_classes < 2 or not union_index:
        raise ValueError("the conflicts ratio needs several classes and their union among the measures")
    centroids = desired_centroids(problem, state)
    own = np.empty_like(state.points)
    for i, measure in enumerate(measures):
        if len(measure.members) == 1:
            own[measure.samples] = centroids[i]
    union = np.empty_like(state.points)
    union[measures[union_index[0]].samples] = centroids[union_index[0]]
    return centroid_conflicts_ratio(state.points, own, union)


def relative_radius(points: np.ndarray, area: float) -> float:
    """Relative radius rho = r / r_max of Lagae & Dutre (2008).

    r is the Poisson-disk radius of the set, half its smallest pairwise distance, and
    r_max = sqrt(A / (2 sqrt(3) N)) the radius of the densest packing of N disks on area A,
    half the hexagonal spacing d_hex; so rho equals delta_min = d_min / d_hex.
    """
    distance, _ = cKDTree(np.asarray(points, dtype=np.float64)).query(points, k=2)
    return float(distance[:, 1].min() / hex_spacing(area, len(points)))


def coverage_radius(points: np.ndarray, area: float, probe_points: np.ndarray) -> float:
    """Largest distance from the domain to its nearest sample, over d_hex.

    Parameters
    ----------
    points : (n, d) float array
        Samples.
    area : float
        Area of the domain.
    probe_points : (m, d) float array
        A dense covering of the domain (e.g. the centroids of a fine refinement); the
        result is exact up to their spacing.

    Returns
    -------
    float
        1 / sqrt(3) = 0.577 for a hexagonal lattice (the circumradius of its triangles).

    Examples
    --------
    >>> g = (np.stack(np.meshgrid(np.arange(10.0), np.arange(10.0)), -1).reshape(-1, 2) + 0.5) / 10
    >>> probes = np.random.default_rng(0).random((20000, 2))
    >>> round(coverage_radius(g, 1.0, probes), 2)  # square grid: half a diagonal, 0.0707 / 0.1075
    0.66
    """
    distance, _ = cKDTree(np.asarray(points, dtype=np.float64)).query(probe_points, k=1)
    return float(distance.max() / hex_spacing(area, len(points)))
