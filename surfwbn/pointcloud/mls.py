"""Moving least squares projection onto the algebraic point set surface (APSS) of a point cloud."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..threads import query_workers
from .surface import PointSurface

__all__ = ["MLSProjection", "mls_project"]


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
    # would lose to overflow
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
    >>> from surfwbn.pointcloud import make_point_surface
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
