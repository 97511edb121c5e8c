"""Values on a mesh's surface: barycentric coordinates, vertex values interpolated, colours.

A point of the face (a, b, c) is w_a a + w_b b + w_c c, with barycentric weights w >= 0 that
sum to 1; a value given at the vertices takes the same weights there. The colour of a
surface point comes from its mesh's :class:`SurfaceColours`: vertex colours interpolated,
the colour of its face, or a base-colour texture read at the interpolated texture
coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "COLOUR_KINDS",
    "SurfaceColours",
    "check_colours",
    "barycentric_coordinates",
    "interpolate_at",
    "colours_at",
    "texture_colours",
]

#: Where a mesh's colours come from: its vertices, its faces or a texture image.
COLOUR_KINDS = ("vertex", "face", "texture")


@dataclass(frozen=True)
class SurfaceColours:
    """The colour of a mesh's surface: one per vertex, one per face, or a texture.

    Attributes
    ----------
    kind : {"vertex", "face", "texture"}
    values : (n_v, 3) or (n_f, 3) float array, or None
        RGB in [0, 1] of each vertex (``"vertex"``) or of each face of the input face list
        (``"face"``); None for a texture.
    uv : (n_v, 2) float array or None
        Texture coordinates of each vertex (``"texture"``): (0, 0) is the image's lower
        left corner, (1, 1) its upper right; coordinates outside [0, 1] repeat the image.
    image : (h, w, 3) uint8 array or None
        The base-colour texture, RGB, row 0 at the top.
    factor : (3,) float array or None
        The texture's colours are multiplied by it (glTF's ``baseColorFactor``); None for 1.
    """

    kind: str
    values: np.ndarray | None = None
    uv: np.ndarray | None = None
    image: np.ndarray | None = None
    factor: np.ndarray | None = None


def check_colours(colours: SurfaceColours, n_vertices: int, n_faces: int) -> SurfaceColours:
    """Check a mesh's colours against its vertex and face counts; returns them as float arrays.

    Raises
    ------
    ValueError
        An unknown kind, an array of the wrong shape, values outside [0, 1] or not finite.
    """
    if colours.kind not in COLOUR_KINDS:
        raise ValueError(f"colours kind must be one of {', '.join(COLOUR_KINDS)}, got {colours.kind!r}")
    if colours.kind == "texture":
        uv = np.asarray(colours.uv, dtype=np.float64)
        image = np.asarray(colours.image)
        if uv.shape != (n_vertices, 2) or not np.isfinite(uv).all():
            raise ValueError(f"texture coordinates must be finite, shape ({n_vertices}, 2), got {uv.shape}")
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8 or 0 in image.shape:
            raise ValueError(f"a texture must be an (h, w, 3) uint8 image, got {image.dtype} {image.shape}")
        factor = None if colours.factor is None else _unit_rgb(np.asarray(colours.factor), (3,), "factor")
        return SurfaceColours("texture", uv=uv, image=image, factor=factor)
    rows = n_vertices if colours.kind == "vertex" else n_faces
    return SurfaceColours(colours.kind, values=_unit_rgb(np.asarray(colours.values), (rows, 3), colours.kind))


def _unit_rgb(values: np.ndarray, shape: tuple[int, ...], what: str) -> np.ndarray:
    # RGB as floats in [0, 1]
    values = np.asarray(values, dtype=np.float64)
    if values.shape != shape:
        raise ValueError(f"{what} colours must have shape {shape}, got {values.shape}")
    if not (np.isfinite(values).all() and values.min(initial=0) >= 0 and values.max(initial=0) <= 1):
        raise ValueError(f"{what} colours must be RGB in [0, 1]")
    return values


def barycentric_coordinates(corners: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The barycentric coordinates of points in their triangles.

    Parameters
    ----------
    corners : (n, 3, 3) float array
        The corners a, b, c of each point's triangle.
    points : (n, 3) float array

    Returns
    -------
    (n, 3) float array
        Weights (w_a, w_b, w_c), non-negative, summing to 1: those of the point itself where
        it lies in its triangle, else of its projection onto the triangle's plane, clipped
        into the triangle (a point off its face by rounding keeps its weights).

    Examples
    --------
    >>> corners = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    >>> barycentric_coordinates(corners, np.array([[0.25, 0.5, 0.0]])).tolist()
    [[0.25, 0.25, 0.5]]
    """
    a = corners[:, 0]
    e1, e2, d = corners[:, 1] - a, corners[:, 2] - a, points - a
    d11, d12, d22 = (np.einsum("ij,ij->i", x, y) for x, y in ((e1, e1), (e1, e2), (e2, e2)))
    d1, d2 = np.einsum("ij,ij->i", d, e1), np.einsum("ij,ij->i", d, e2)
    # the Gram determinant of a face of positive area is positive
    determinant = d11 * d22 - d12 * d12
    wb = (d22 * d1 - d12 * d2) / determinant
    wc = (d11 * d2 - d12 * d1) / determinant
    weights = np.clip(np.column_stack([1.0 - wb - wc, wb, wc]), 0.0, None)
    return weights / weights.sum(axis=1, keepdims=True)


def interpolate_at(values: np.ndarray, corners: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Vertex values at surface points: sum_k w_k values[v_k].

    Parameters
    ----------
    values : (n_v, ...) float array
        One value (of any shape) per vertex.
    corners : (n, 3) int array
        The vertices of each point's face.
    weights : (n, 3) float array
        The point's barycentric weights in that face.

    Returns
    -------
    (n, ...) float array
    """
    return np.einsum("nk,nk...->n...", weights, values[corners])


def texture_colours(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """The colours of a texture image at texture coordinates, interpolated bilinearly.

    Parameters
    ----------
    image : (h, w, 3) uint8 array
        Row 0 at the top.
    uv : (n, 2) float array
        (0, 0) at the image's lower left corner, (1, 1) at its upper right; a coordinate
        outside [0, 1] repeats the image (its fractional part); texel centres sit at
        ((i + 1/2) / w, 1 - (j + 1/2) / h), and between the outer centres and the border
        the edge's texels hold.

    Returns
    -------
    (n, 3) float array
        RGB in [0, 1].
    """
    height, width = image.shape[:2]
    uv = np.where((uv < 0) | (uv > 1), uv - np.floor(uv), uv)
    x = uv[:, 0] * width - 0.5
    y = (1.0 - uv[:, 1]) * height - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    columns = np.clip([x0, x0 + 1], 0, width - 1)
    rows = np.clip([y0, y0 + 1], 0, height - 1)
    texels = image.astype(np.float64) / 255.0
    top = (1 - fx) * texels[rows[0], columns[0]] + fx * texels[rows[0], columns[1]]
    bottom = (1 - fx) * texels[rows[1], columns[0]] + fx * texels[rows[1], columns[1]]
    return (1 - fy) * top + fy * bottom


def colours_at(
    colours: SurfaceColours, corners: np.ndarray, faces: np.ndarray, weights: np.ndarray
) -> np.ndarray:
    """The colour of a mesh's surface at points given by their faces and barycentric weights.

    Parameters
    ----------
    colours : SurfaceColours
    corners : (n, 3) int array
        The vertices of each point's face.
    faces : (n,) int array
        Each point's face in the input face list (for face colours).
    weights : (n, 3) float array
        Barycentric weights of each point in its face.

    Returns
    -------
    (n, 3) float array
        RGB in [0, 1].
    """
    if colours.kind == "face":
        return colours.values[faces]
    if colours.kind == "vertex":
        return np.clip(interpolate_at(colours.values, corners, weights), 0.0, 1.0)
    rgb = texture_colours(colours.image, interpolate_at(colours.uv, corners, weights))
    return rgb if colours.factor is None else rgb * colours.factor
