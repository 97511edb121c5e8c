"""Small geometric formulas shared across the package: the hexagonal spacing and tangent frames."""

from __future__ import annotations

from typing import Literal

import numpy as np

__all__ = ["hex_spacing", "tangent_frames"]


def hex_spacing(area: float, n: int | np.ndarray) -> float | np.ndarray:
    """Nearest-neighbour distance of ``n`` points in a hexagonal lattice covering ``area``.

    d_hex = sqrt(2 A / (sqrt(3) n)): the spacing every statistic of the package is measured in.

    Parameters
    ----------
    area : float
        Surface area, in squared length units.
    n : int or (k,) int array
        Number of points (one count per class for an array).

    Returns
    -------
    float, or (k,) float array for an array ``n``
        In length units.

    Examples
    --------
    >>> round(hex_spacing(np.sqrt(3.0) / 2.0, 1), 12)
    1.0
    """
    # as sqrt(2 / sqrt(3)) times the square grid's spacing sqrt(A / n): the sampler's
    # geodesic runs follow the last bit of this radius, so its rounding is kept fixed
    if np.ndim(n) == 0:
        return float(np.sqrt(2.0 / np.sqrt(3.0)) * float(np.sqrt(area / n)))
    return np.sqrt(2.0 / np.sqrt(3.0)) * np.sqrt(area / np.asarray(n, dtype=np.float64))


def tangent_frames(
    normals: np.ndarray, *, reference: Literal["least-aligned", "x"] = "least-aligned"
) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents per normal, completing a right-handed orthonormal frame (t1 x t2 = n).

    Parameters
    ----------
    normals : (n, 3) float array
        Unit normals.
    reference : {"least-aligned", "x"}
        Which axis t1 comes from. ``"least-aligned"``: t1 = n x e, with e the coordinate axis
        least aligned with the normal (well conditioned everywhere). ``"x"``: t1 is the x axis
        projected onto the tangent plane (y where the normal is within about 25 degrees of x),
        so that a flat mesh in the x-y plane gets t1 = x, t2 = y, and a spectrum measured in
        these frames lines up with the planar one.

    Returns
    -------
    t1, t2 : (n, 3) float arrays
    """
    normals = np.asarray(normals, dtype=np.float64)
    if reference == "least-aligned":
        axis = np.zeros_like(normals)
        axis[np.arange(len(normals)), np.argmin(np.abs(normals), axis=1)] = 1.0
        t1 = np.cross(normals, axis)
    elif reference == "x":
        axis = np.zeros_like(normals)
        along_x = np.abs(normals[:, 0]) > 0.9
        axis[~along_x, 0] = 1.0
        axis[along_x, 1] = 1.0
        t1 = axis - np.sum(axis * normals, axis=1, keepdims=True) * normals
    else:
        raise ValueError(f"reference must be 'least-aligned' or 'x', got {reference!r}")
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(normals, t1)
