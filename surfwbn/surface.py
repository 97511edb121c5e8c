"""The sampling domain: a triangle surface, its areas and normals, and its refinement."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _kernels
from ._validate import points_array, positive_float

__all__ = [
    "Surface",
    "RefinedSurface",
    "make_surface",
    "planar_rectangle",
    "unit_square",
    "refine",
    "principal_frame",
]


@dataclass(frozen=True)
class Surface:
    """A triangle surface with its non-degenerate faces.

    Attributes
    ----------
    vertices : (n_v, 3) float array
        Vertex positions (any unit; every statistic is reported relative to the area).
    faces : (n_f, 3) int array
        Vertex indices of the faces of positive area.
    face_areas : (n_f,) float array
        Area of each face.
    face_normals : (n_f, 3) float array
        Unit normal of each face (right-hand rule on the vertex order).
    source_face : (n_f,) int array
        Index of each face in the input face list (degenerate input faces are dropped,
        so this maps back to the caller's numbering).
    area : float
        Total area.
    planar_extent : (float, float) or None
        Width and height of a planar rectangle [0, w] x [0, h] at z = 0 made by
        :func:`planar_rectangle` (or :func:`unit_square`), which then gets a regular grid
        quadrature; None for any other surface.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_areas: np.ndarray
    face_normals: np.ndarray
    source_face: np.ndarray
    area: float
    planar_extent: tuple[float, float] | None = None

    @property
    def planar_square(self) -> bool:
        """Whether this is the unit square of :func:`unit_square`."""
        return self.planar_extent == (1.0, 1.0)


def _triangle_cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    corners = vertices[faces]
    return np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])


def make_surface(
    vertices: object, faces: object, *, planar_extent: tuple[float, float] | None = None
) -> Surface:
    """Validate a triangle mesh and build a :class:`Surface`.

    Parameters
    ----------
    vertices : (n_v, 3) float array_like
        Vertex positions; all must be finite.
    faces : (n_f, 3) int array_like
        Triangles as vertex indices. Faces of zero area (repeated or collinear vertices)
        are dropped; duplicate vertices and several connected components are fine.
    planar_extent : (float, float), optional
        Set by :func:`planar_rectangle` only (see :class:`Surface`).

    Returns
    -------
    Surface

    Raises
    ------
    ValueError
        If there are no faces, an index is out of range, a coordinate is NaN or infinite,
        or the total area is zero.
    """
    vertex_array = points_array(vertices, "vertices")
    face_array = np.asarray(faces)
    if face_array.size == 0:
        raise ValueError("the mesh has no faces (is it a point cloud?)")
    if face_array.ndim != 2 or face_array.shape[1] != 3:
        raise ValueError(f"faces must have shape (n_f, 3) (triangles), got {face_array.shape}")
    if not np.issubdtype(face_array.dtype, np.integer):
        raise ValueError(f"faces must hold integer vertex indices, got dtype {face_array.dtype}")
    face_array = face_array.astype(np.int64)
    if face_array.min() < 0 or face_array.max() >= len(vertex_array):
        raise ValueError(
            f"face indices must lie in [0, {len(vertex_array) - 1}], "
            f"got [{face_array.min()}, {face_array.max()}]"
        )
    cross = _triangle_cross(vertex_array, face_array)
    double_area = np.linalg.norm(cross, axis=1)
    scale = np.abs(vertex_array).max()
    keep = double_area > (np.finfo(np.float64).eps * 16) * max(scale, np.finfo(float).tiny) ** 2
    if not keep.any():
        raise ValueError("the mesh has zero area: every face is degenerate")
    areas = 0.5 * double_area[keep]
    return Surface(
        vertices=vertex_array,
        faces=face_array[keep],
        face_areas=areas,
        face_normals=cross[keep] / double_area[keep, None],
        source_face=np.flatnonzero(keep),
        area=float(areas.sum()),
        planar_extent=planar_extent,
    )


def planar_rectangle(width: float, height: float) -> Surface:
    """The planar rectangle [0, width] x [0, height] at z = 0 (an image's domain).

    Parameters
    ----------
    width, height : float
        Side lengths, positive.

    Returns
    -------
    Surface
        Two triangles, normal +z, with ``planar_extent=(width, height)``: its quadrature
        is a regular grid of square cells.

    Examples
    --------
    >>> planar_rectangle(2.0, 0.5).area
    1.0
    """
    width, height = positive_float(width, "width"), positive_float(height, "height")
    vertices = np.array([[0, 0, 0], [width, 0, 0], [width, height, 0], [0, height, 0]], dtype=np.float64)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    return make_surface(vertices, faces, planar_extent=(width, height))


def unit_square() -> Surface:
    """The planar unit square [0, 1]^2 at z = 0, the paper's 2D setting.

    Returns
    -------
    Surface
        ``planar_rectangle(1, 1)``.

    Examples
    --------
    >>> unit_square().area
    1.0
    """
    return planar_rectangle(1.0, 1.0)


@dataclass(frozen=True)
class RefinedSurface:
    """A fine, exact partition of a :class:`Surface` into small equal-area pieces.

    Each face is split into k^2 congruent sub-triangles (a regular barycentric lattice) with
    k chosen per face so that no sub-triangle edge is longer than ``max_edge``; each piece
    is represented by its centroid and area.

    Attributes
    ----------
    centroids : (n_p, 3) float array
        Centroid of each piece.
    areas : (n_p,) float array
        Area of each piece; they sum to the surface area.
    parent_face : (n_p,) int array
        Index into ``Surface.faces`` of the face each piece lies in.
    max_edge : float
        The edge-length bound used.
    """

    centroids: np.ndarray
    areas: np.ndarray
    parent_face: np.ndarray
    max_edge: float


def _lattice_centroids(k: int) -> np.ndarray:
    # barycentric (b1, b2) of the centroids of the k^2 sub-triangles of a k-lattice
    i, j = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    up = (i + j) <= k - 1
    down = (i + j) <= k - 2
    upward = np.column_stack([i[up] + 1 / 3, j[up] + 1 / 3])
    downward = np.column_stack([i[down] + 2 / 3, j[down] + 2 / 3])
    return np.vstack([upward, downward]) / k


def refine(surface: Surface, max_edge: float) -> RefinedSurface:
    """Split every face into k^2 equal sub-triangles with edges at most ``max_edge``.

    Parameters
    ----------
    surface : Surface
    max_edge : float
        Edge-length bound, in the surface's units.

    Returns
    -------
    RefinedSurface

    Examples
    --------
    >>> r = refine(unit_square(), 0.25)  # diagonal sqrt(2): k = 6, 36 pieces a triangle
    >>> len(r.areas), round(float(r.areas.sum()), 12)
    (72, 1.0)
    """
    corners = surface.vertices[surface.faces]
    edge1 = corners[:, 1] - corners[:, 0]
    edge2 = corners[:, 2] - corners[:, 0]
    longest = np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), axis=1)
    divisions = np.maximum(np.ceil(longest / max_edge - 1e-9), 1).astype(np.int64)
    if _kernels.AVAILABLE:
        # the same pieces in the same order (faces grouped by k), in one compiled pass
        order = np.argsort(divisions, kind="stable")
        k = divisions[order]
        return RefinedSurface(
            centroids=_kernels.lattice_pieces(corners, order, k),
            areas=np.repeat(surface.face_areas[order] / k**2, k**2),
            parent_face=np.repeat(order, k**2),
            max_edge=float(max_edge),
        )
    centroids, areas, parents = [], [], []
    for k in np.unique(divisions):
        faces = np.flatnonzero(divisions == k)
        lattice = _lattice_centroids(int(k))
        points = (
            corners[faces, None, 0]
            + lattice[None, :, 0, None] * edge1[faces, None]
            + lattice[None, :, 1, None] * edge2[faces, None]
        )
        centroids.append(points.reshape(-1, 3))
        areas.append(np.repeat(surface.face_areas[faces] / k**2, k**2))
        parents.append(np.repeat(faces, k**2))
    return RefinedSurface(
        centroids=np.concatenate(centroids),
        areas=np.concatenate(areas),
        parent_face=np.concatenate(parents),
        max_edge=float(max_edge),
    )


def principal_frame(points: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A frame attached to a weighted point set: its centroid and principal axes.

    Grids and space-filling curves laid in this frame move with the surface, so that
    rotating or translating a mesh rotates or translates the samples with it.

    Parameters
    ----------
    points : (m, 3) float array
    weights : (m,) float array
        Non-negative, not all zero (e.g. areas).

    Returns
    -------
    origin : (3,) float array
        Weighted centroid.
    axes : (3, 3) float array
        Rows are the principal axes, by decreasing variance, each oriented so that the
        weighted third moment along it is positive; ``(points - origin) @ axes.T`` gives
        coordinates in the frame.
    """
    weights = weights / weights.sum()
    origin = weights @ points
    centred = points - origin
    covariance = (centred * weights[:, None]).T @ centred
    _, vectors = np.linalg.eigh(covariance)
    axes = vectors[:, ::-1].T.copy()
    local = centred @ axes.T
    skew = weights @ (local * local * local)
    axes[skew < 0] *= -1
    if np.linalg.det(axes) < 0:
        axes[2] *= -1
    return origin, axes
