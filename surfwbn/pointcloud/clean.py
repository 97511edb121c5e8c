"""Clean-up of a scan before its surface is built: exact duplicates, outliers, and its noise level."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..threads import query_workers

__all__ = ["first_copies", "outlier_mask", "noise_ratio"]

# noise ratios of a clean and of a noisy scan, between which the neighbourhoods grow and
# the neighbours' heights over the tangent plane stop counting as the surface's
_CLEAN_RATIO = 0.2
_NOISY_RATIO = 0.6


def first_copies(points: np.ndarray) -> np.ndarray:
    """Index of the first copy of each distinct point, in input order.

    Parameters
    ----------
    points : (n, 3) float array

    Returns
    -------
    (n_distinct,) int array
        Increasing; ``points[first_copies(points)]`` has no exact duplicates.

    Examples
    --------
    >>> first_copies(np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 0, 0]])).tolist()
    [0, 1]
    """
    _, first = np.unique(points, axis=0, return_index=True)
    return np.sort(first)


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
