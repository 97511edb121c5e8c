"""Projection of points back onto a surface: closest point on a mesh, or MLS.

The barycentric update moves samples to weighted means of quadrature points, which lie off
a curved surface; each sample is then moved back onto the surface. On a mesh that is the
closest point: the candidate faces of a point are the faces under its nearest pieces of a
fine refinement (a KD-tree over the pieces' centroids, built once). On a point cloud, and
on a mesh when asked, it is the MLS projection onto the algebraic point set surface
(:func:`surfwbn.pointcloud.mls_project`); on a mesh the points of that surface are the
refinement's pieces with their faces' normals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..pointcloud import PointSurface, mls_project
from ..threads import query_workers
from . import _kernels
from .surface import RefinedSurface, Surface

__all__ = [
    "SurfaceProjector",
    "MLSProjector",
    "build_projector",
    "build_mls_projector",
    "project",
    "candidate_faces",
    "Projection",
    "barycentric",
]


@dataclass(frozen=True)
class SurfaceProjector:
    """Candidate search and per-face constants for closest-point queries, built once.

    Attributes
    ----------
    triangles : (n_f, 3, 3) float array
        Corners of the surface's faces.
    tree : scipy.spatial.cKDTree
        Over the centroids of the refinement's pieces.
    piece_face : (n_p,) int array
        Face under each piece.
    candidates : int
        Number of nearest pieces whose faces are examined per point.
    """

    triangles: np.ndarray
    tree: cKDTree
    piece_face: np.ndarray
    candidates: int = 6
    face_normals: np.ndarray | None = None


@dataclass(frozen=True)
class MLSProjector:
    """MLS projection onto a point-set surface.

    Attributes
    ----------
    surface : PointSurface
        The points, normals and KD-tree the MLS surface is fitted to.
    point_face : (n_p,) int array or None
        For a mesh, the face under each point (the projection reports the face under the
        nearest one); None for a point cloud (face index -1).
    iterations : int
        Fit-and-project rounds per projection.
    """

    surface: PointSurface
    point_face: np.ndarray | None = None
    iterations: int = 3


@dataclass(frozen=True)
class Projection:
    """Closest points on the surface.

    Attributes
    ----------
    points : (n, 3) float array
        Projected positions, on the surface.
    face_index : (n,) int array
        Index into ``Surface.faces`` of the face each point lies on.
    distance : (n,) float array
        Distance moved by each point.
    on_boundary : (n,) bool array
        Points that landed on an edge or corner of their face rather than its interior
        (always False for MLS).
    normals : (n, 3) float array
        Unit surface normal at each projected point: the face's normal on a mesh, the
        fitted sphere's with MLS.
    """

    points: np.ndarray
    face_index: np.ndarray
    distance: np.ndarray
    on_boundary: np.ndarray
    normals: np.ndarray


def build_projector(surface: Surface, refined: RefinedSurface, *, candidates: int = 6) -> SurfaceProjector:
    """Build the piece-centroid KD-tree of a refined surface.

    Parameters
    ----------
    surface : Surface
    refined : RefinedSurface
        A refinement of ``surface`` whose pieces are smaller than the sample spacing.
    candidates : int
        Pieces examined per query point (more is slower and safer near sharp folds).
    """
    return SurfaceProjector(
        triangles=surface.corners,
        tree=cKDTree(refined.centroids),
        piece_face=refined.parent_face,
        candidates=int(min(candidates, len(refined.areas))),
        face_normals=surface.face_normals,
    )


def build_mls_projector(
    surface: Surface | PointSurface, refined: RefinedSurface | None = None
) -> MLSProjector:
    """MLS projection onto a point cloud, or onto the pieces of a refined mesh.

    Parameters
    ----------
    surface : Surface or PointSurface
    refined : RefinedSurface
        For a mesh: its refinement, whose piece centroids and face normals become the
        points of the MLS surface.
    """
    if isinstance(surface, PointSurface):
        return MLSProjector(surface=surface)
    if refined is None:
        raise ValueError("MLS projection on a mesh needs its refinement")
    tree = cKDTree(refined.centroids)
    points = PointSurface(
        points=refined.centroids,
        normals=surface.face_normals[refined.parent_face],
        area_elements=refined.areas,
        area=surface.area,
        tree=tree,
        neighbours=int(min(32, len(refined.areas))),
    )
    return MLSProjector(surface=points, point_face=refined.parent_face)


def barycentric(corners: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric coordinates of the orthogonal projections of points onto triangles' planes.

    Parameters
    ----------
    corners : (..., 3, 3) float array
        Triangle corners a, b, c.
    points : (..., 3) float array
        Points, broadcast against the triangles.

    Returns
    -------
    beta, gamma : (...) float arrays
        The foot of each point is a + beta (b - a) + gamma (c - a); it lies inside the
        triangle when beta, gamma >= 0 and beta + gamma <= 1.
    """
    origin = corners[..., 0, :]
    edge1 = corners[..., 1, :] - origin
    edge2 = corners[..., 2, :] - origin
    offset = points - origin
    d11 = np.einsum("...d,...d->...", edge1, edge1)
    d12 = np.einsum("...d,...d->...", edge1, edge2)
    d22 = np.einsum("...d,...d->...", edge2, edge2)
    r1 = np.einsum("...d,...d->...", offset, edge1)
    r2 = np.einsum("...d,...d->...", offset, edge2)
    determinant = d11 * d22 - d12 * d12
    return (d22 * r1 - d12 * r2) / determinant, (d11 * r2 - d12 * r1) / determinant


def candidate_faces(
    projector: SurfaceProjector, points: np.ndarray, workers: int | None = None
) -> np.ndarray:
    """The faces under each point's nearest pieces: the candidates of :func:`project`.

    Parameters
    ----------
    projector : SurfaceProjector
    points : (n, 3) float array
    workers : int, optional
        KD-tree query threads.

    Returns
    -------
    (n, k) int array
        Face indices, k = ``projector.candidates``.
    """
    k = projector.candidates
    workers = query_workers(len(points)) if workers is None else workers
    _, nearest_piece = projector.tree.query(points, k=k, workers=workers)
    return projector.piece_face[nearest_piece.reshape(len(points), k)]


def project(
    projector: SurfaceProjector | MLSProjector,
    points: np.ndarray,
    *,
    normals: np.ndarray | None = None,
    workers: int | None = None,
    candidates: np.ndarray | None = None,
) -> Projection:
    """Move each point onto the surface: its closest point on a mesh, or by MLS.

    Parameters
    ----------
    projector : SurfaceProjector or MLSProjector
    points : (n, 3) float array
    normals : (n, 3) float array, optional
        For MLS: the normals the points are expected to have (their normals before they
        moved), which keep each fit to its own side of a thin part.
    workers : int, optional
        KD-tree query threads.
    candidates : (n, k) int array, optional
        Candidate faces per point (:func:`candidate_faces`), e.g. those found for nearby
        positions; searched here when omitted (meshes only).

    Returns
    -------
    Projection

    Notes
    -----
    The candidate faces are those under the point's nearest pieces. For each candidate the
    orthogonal projection onto its plane is tested for lying inside the triangle; the
    nearest such projection is the exact closest point whenever the closest point lies
    inside a candidate face and no other candidate's plane is nearer. The remaining points
    (near edges and corners) get the full closest-point test on all candidates
    (:func:`trimesh.triangles.closest_point`). The result is the exact closest point of the
    candidate faces. With numba, a compiled loop runs the closest-point test on every
    candidate instead (the same result, to rounding).
    """
    from trimesh.triangles import closest_point

    points = np.asarray(points, dtype=np.float64)
    if isinstance(projector, MLSProjector):
        moved = mls_project(projector.surface, points, normals=normals, iterations=projector.iterations)
        face = (
            np.full(len(points), -1, dtype=np.int64)
            if projector.point_face is None
            else projector.point_face[moved.nearest]
        )
        return Projection(
            points=moved.points,
            face_index=face,
            distance=np.linalg.norm(moved.points - points, axis=1),
            on_boundary=np.zeros(len(points), dtype=bool),
            normals=moved.normals,
        )
    candidate = candidate_faces(projector, points, workers) if candidates is None else np.asarray(candidates)
    k = candidate.shape[1]
    if _kernels.AVAILABLE:
        closest = _kernels.closest_on_candidates(points, candidate, projector.triangles)
        points, face, distance, edge = closest
        normals = projector.face_normals[face] if projector.face_normals is not None else None
        return Projection(
            points=points, face_index=face, distance=distance, on_boundary=edge, normals=normals
        )
    corner = projector.triangles[candidate]  # (n, k, 3, 3)
    origin = corner[:, :, 0]
    edge1 = corner[:, :, 1] - origin
    edge2 = corner[:, :, 2] - origin
    beta, gamma = barycentric(corner, points[:, None, :])
    inside = (beta >= 0) & (gamma >= 0) & (beta + gamma <= 1)
    foot = origin + beta[..., None] * edge1 + gamma[..., None] * edge2
    plane_distance = np.linalg.norm(foot - points[:, None, :], axis=2)
    distance = np.where(inside, plane_distance, np.inf)
    best = np.argmin(distance, axis=1)
    rows = np.arange(len(points))
    result = foot[rows, best]
    face = candidate[rows, best]
    moved = distance[rows, best]
    # a triangle is never nearer than its plane: only where some other candidate's plane is
    # nearer than the best inside foot (or no foot is inside) can an edge or a corner be
    # the closest point; those rows get the full closest-point test on every candidate
    outside = np.any(~inside & (plane_distance < moved[:, None]), axis=1)
    on_boundary = np.zeros(len(points), dtype=bool)
    if outside.any():
        corners = corner[outside].reshape(-1, 3, 3)
        repeated = np.repeat(points[outside], k, axis=0)
        closest = closest_point(corners, repeated).reshape(-1, k, 3)
        gap = np.linalg.norm(closest - points[outside, None, :], axis=2)
        pick = np.argmin(gap, axis=1)
        sub = np.arange(len(pick))
        result[outside] = closest[sub, pick]
        face[outside] = candidate[outside][sub, pick]
        moved[outside] = gap[sub, pick]
        # the closest point of a triangle whose foot lies outside it is on its boundary
        on_boundary[outside] = ~inside[outside][sub, pick]
    normals = projector.face_normals[face] if projector.face_normals is not None else None
    return Projection(
        points=result, face_index=face, distance=moved, on_boundary=on_boundary, normals=normals
    )
