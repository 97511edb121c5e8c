"""Values on a mesh's surface: barycentric coordinates, vertex values interpolated, colours.

A point of the face (a, b, c) is w_a a + w_b b + w_c c, with barycentric weights w >= 0 that
sum to 1; a value given at the vertices takes the same weights there. The colour of a
surface point comes from its mesh's :class:`SurfaceColours`, face by face: a base-colour
texture read at the interpolated texture coordinates, the vertex colours interpolated, or
the colour of the face.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SurfaceColours",
    "check_colours",
    "merge_colours",
    "barycentric_coordinates",
    "interpolate_at",
    "colours_at",
    "texture_colours",
]


@dataclass(frozen=True)
class SurfaceColours:
    """The colour of a mesh's surface, face by face: from a texture, its vertices or itself.

    A face takes its texture where it has one (``face_image``), else the colours of its
    vertices where all three have one, else its own colour, else white (glTF's default base
    colour), so that the parts of a merged scene keep each their own kind of colour.

    Attributes
    ----------
    vertex : (n_v, 3) float array or None
        RGB in [0, 1] of each vertex; NaN rows for vertices without one.
    face : (n_f, 3) float array or None
        RGB in [0, 1] of each face of the input face list; NaN rows for faces without one.
    uv : (n_v, 2) float array or None
        Texture coordinates of each vertex: (0, 0) is an image's lower left corner, (1, 1)
        its upper right; coordinates outside [0, 1] repeat the image. NaN rows for
        vertices of no textured face.
    images : tuple of (h, w, 3) uint8 arrays
        The base-colour textures, RGB, row 0 at the top.
    face_image : (n_f,) int array or None
        Index into ``images`` of each face's texture; -1 for none.
    factors : (k, 3) float array or None
        Each texture's colours are multiplied by its row (glTF's ``baseColorFactor``);
        ones when None.
    """

    vertex: np.ndarray | None = None
    face: np.ndarray | None = None
    uv: np.ndarray | None = None
    images: tuple[np.ndarray, ...] = ()
    face_image: np.ndarray | None = None
    factors: np.ndarray | None = None

    @property
    def kind(self) -> str:
        """Where the colours come from: ``"texture"``, ``"vertex"``, ``"face"``, or ``"mixed"``."""
        kinds = [
            name
            for name, present in (
                ("texture", bool(self.images)),
                ("vertex", self.vertex is not None),
                ("face", self.face is not None),
            )
            if present
        ]
        return kinds[0] if len(kinds) == 1 else "mixed"


def check_colours(colours: SurfaceColours, n_vertices: int, faces: np.ndarray) -> SurfaceColours:
    """Check a mesh's colours against its vertices and faces; returns them as float arrays.

    Parameters
    ----------
    colours : SurfaceColours
    n_vertices : int
    faces : (n_f, 3) int array
        The input face list.

    Raises
    ------
    ValueError
        An array of the wrong shape, colours outside [0, 1], a texture that is no (h, w, 3)
        uint8 image, a face naming no texture, or a textured face whose vertices lack
        texture coordinates.
    """
    n_faces = len(faces)
    vertex = None if colours.vertex is None else _unit_rgb(colours.vertex, n_vertices, "vertex")
    face = None if colours.face is None else _unit_rgb(colours.face, n_faces, "face")
    images = tuple(np.asarray(image) for image in colours.images)
    if not images:
        return SurfaceColours(vertex=vertex, face=face)
    for image in images:
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8 or 0 in image.shape:
            raise ValueError(f"a texture must be an (h, w, 3) uint8 image, got {image.dtype} {image.shape}")
    uv = np.asarray(colours.uv, dtype=np.float64)
    if uv.shape != (n_vertices, 2):
        raise ValueError(f"texture coordinates must have shape ({n_vertices}, 2), got {uv.shape}")
    face_image = np.asarray(colours.face_image if colours.face_image is not None else np.zeros(n_faces))
    if face_image.shape != (n_faces,) or not np.issubdtype(face_image.dtype, np.integer):
        raise ValueError(
            f"face_image must be ({n_faces},) integers, got {face_image.dtype} {face_image.shape}"
        )
    if face_image.min(initial=0) < -1 or face_image.max(initial=0) >= len(images):
        raise ValueError(f"face_image must name one of the {len(images)} textures, or -1 for none")
    if not np.isfinite(uv[faces[face_image >= 0]]).all():
        raise ValueError("texture coordinates must be finite at the vertices of every textured face")
    return SurfaceColours(
        vertex=vertex,
        face=face,
        uv=uv,
        images=images,
        face_image=face_image.astype(np.int64),
        factors=None if colours.factors is None else _unit_rgb(colours.factors, len(images), "factor"),
    )


def _unit_rgb(values: object, rows: int, what: str) -> np.ndarray:
    # RGB as floats in [0, 1], NaN for none
    values = np.asarray(values, dtype=np.float64)
    if values.shape != (rows, 3):
        raise ValueError(f"{what} colours must have shape ({rows}, 3), got {values.shape}")
    given = values[~np.isnan(values)]
    if not (np.isfinite(given).all() and given.min(initial=0) >= 0 and given.max(initial=0) <= 1):
        raise ValueError(f"{what} colours must be RGB in [0, 1] (NaN for none)")
    return values


def merge_colours(
    parts: Sequence[SurfaceColours | None], n_vertices: Sequence[int], n_faces: Sequence[int]
) -> SurfaceColours | None:
    """The colours of meshes merged into one, their vertices and faces stacked in order.

    Parameters
    ----------
    parts : sequence of SurfaceColours or None
        Each part's colours (None for a part without).
    n_vertices, n_faces : sequence of int
        Each part's vertex and face counts.

    Returns
    -------
    SurfaceColours or None
        None when no part has colours; a part without colours is white, as in
        :class:`SurfaceColours`.
    """
    if all(part is None for part in parts):
        return None
    parts = [part or SurfaceColours() for part in parts]

    def stacked(name: str, counts: Sequence[int], width: int) -> np.ndarray | None:
        arrays = [getattr(part, name) for part in parts]
        if all(array is None for array in arrays):
            return None
        return np.concatenate(
            [
                np.full((count, width), np.nan) if a is None else np.asarray(a, float)
                for a, count in zip(arrays, counts, strict=True)
            ]
        )

    images, face_image, factors = [], [], []
    for part, count in zip(parts, n_faces, strict=True):
        if part.images:
            offset = len(images)
            indices = (
                np.zeros(count, dtype=np.int64) if part.face_image is None else np.asarray(part.face_image)
            )
            face_image.append(np.where(indices >= 0, indices + offset, -1))
            images += list(part.images)
            factors.append(
                np.ones((len(part.images), 3)) if part.factors is None else np.asarray(part.factors)
            )
        else:
            face_image.append(np.full(count, -1, dtype=np.int64))
    return SurfaceColours(
        vertex=stacked("vertex", n_vertices, 3),
        face=stacked("face", n_faces, 3),
        uv=stacked("uv", n_vertices, 2) if images else None,
        images=tuple(images),
        face_image=np.concatenate(face_image) if images else None,
        factors=np.concatenate(factors) if images else None,
    )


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
        Each point's face in the input face list.
    weights : (n, 3) float array
        Barycentric weights of each point in its face.

    Returns
    -------
    (n, 3) float array
        RGB in [0, 1]: the texture, else the vertices', else the face's colour, else white.
    """
    rgb = np.ones((len(faces), 3))
    done = np.zeros(len(faces), dtype=bool)
    if colours.images:
        texture = colours.face_image[faces]
        for index, image in enumerate(colours.images):
            on = np.flatnonzero(texture == index)
            if len(on):
                found = texture_colours(image, interpolate_at(colours.uv, corners[on], weights[on]))
                rgb[on] = found if colours.factors is None else found * colours.factors[index]
        done = texture >= 0
    if colours.vertex is not None:
        found = interpolate_at(colours.vertex, corners, weights)
        use = ~done & ~np.isnan(colours.vertex[corners]).any(axis=(1, 2))
        rgb[use] = np.clip(found[use], 0.0, 1.0)
        done |= use
    if colours.face is not None:
        found = colours.face[faces]
        use = ~done & ~np.isnan(found).any(axis=1)
        rgb[use] = found[use]
    return rgb
