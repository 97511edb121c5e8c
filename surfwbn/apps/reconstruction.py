"""Surface reconstruction from oriented samples: screened Poisson, then clean-up.

The paper's first application (Section 5, Fig. 14): blue-noise samples of a noisy scan are
smooth and even, and a surface reconstructed from them inherits that. Open3D's screened
Poisson reconstruction (Kazhdan and Hoppe 2013) fits an indicator function to the oriented
points; its raw output on noisy input carries hundreds of small pieces, a skin over empty
space where the octree has few points, and non-manifold edges. Those are trimmed here:
vertices whose Poisson density (samples supporting them) is in the lowest
``density_quantile``, faces farther than ``max_distance`` from every sample, connected
pieces smaller than ``min_component`` of the total area, and non-manifold edges.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["Reconstruction", "poisson_reconstruct"]


@dataclass(frozen=True)
class Reconstruction:
    """A reconstructed triangle mesh.

    Attributes
    ----------
    vertices : (n_v, 3) float array
    faces : (n_f, 3) int array
    raw_faces : int
        Faces of Poisson's output before trimming.
    raw_components : int
        Connected pieces of Poisson's output.
    components : int
        Connected pieces kept.
    watertight : bool
        Whether every edge of the result has exactly two faces, consistently oriented.
    seconds : dict
        Wall time of each stage (``poisson``, ``trim``).
    """

    vertices: np.ndarray
    faces: np.ndarray
    raw_faces: int
    raw_components: int
    components: int
    watertight: bool
    seconds: dict


def _component_count(mesh) -> int:
    clusters, _, _ = mesh.cluster_connected_triangles()
    return int(np.asarray(clusters).max()) + 1 if len(clusters) else 0


def poisson_reconstruct(
    points: np.ndarray,
    normals: np.ndarray,
    *,
    depth: int = 8,
    density_quantile: float = 0.05,
    max_distance: float | None = None,
    min_component: float = 0.01,
) -> Reconstruction:
    """Screened Poisson reconstruction of oriented points, trimmed to the data.

    Parameters
    ----------
    points : (n, 3) float array
    normals : (n, 3) float array
        Unit normals, consistently oriented (outwards).
    depth : int
        Octree depth (a grid of at most 2^depth cells a side).
    density_quantile : float
        Vertices whose Poisson density is below this quantile are removed, in [0, 1).
    max_distance : float, optional
        Faces whose centroid is farther than this from every point are removed; by
        default four times the points' mean nearest-neighbour distance.
    min_component : float
        Connected pieces with less than this fraction of the total area are removed.

    Returns
    -------
    Reconstruction

    Raises
    ------
    ValueError
        If open3d is missing, the arguments are out of range, or nothing is left.

    References
    ----------
    Kazhdan, Hoppe, "Screened Poisson surface reconstruction", ACM TOG 32(3), 2013.
    """
    try:
        import open3d as o3d
    except ImportError:
        raise ValueError("reconstruction needs open3d (pip install 'surfwbn[open3d]')") from None
    if isinstance(depth, bool) or not isinstance(depth, (int, np.integer)) or not 1 <= depth <= 16:
        raise ValueError(f"depth must be an integer in [1, 16], got {depth!r}")
    if not 0 <= density_quantile < 1:
        raise ValueError(f"density_quantile must lie in [0, 1), got {density_quantile!r}")
    if not 0 <= min_component < 1:
        raise ValueError(f"min_component must lie in [0, 1), got {min_component!r}")
    points = np.asarray(points, dtype=np.float64)
    tree = cKDTree(points)
    if max_distance is None:
        max_distance = 4.0 * float(tree.query(points, k=2)[0][:, 1].mean())
    seconds = {}
    start = time.perf_counter()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.normals = o3d.utility.Vector3dVector(np.asarray(normals, dtype=np.float64))
    mesh, density = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=int(depth))
    seconds["poisson"] = time.perf_counter() - start
    start = time.perf_counter()
    raw_faces = len(mesh.triangles)
    raw_components = _component_count(mesh)
    density = np.asarray(density)
    if density_quantile > 0:
        mesh.remove_vertices_by_mask(density < np.quantile(density, density_quantile))
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    far = tree.query(vertices[faces].mean(axis=1))[0] > max_distance
    mesh.remove_triangles_by_mask(far)
    mesh.remove_non_manifold_edges()
    mesh.remove_degenerate_triangles()
    clusters, _, cluster_area = mesh.cluster_connected_triangles()
    clusters, cluster_area = np.asarray(clusters), np.asarray(cluster_area)
    if len(cluster_area):
        mesh.remove_triangles_by_mask(cluster_area[clusters] < min_component * cluster_area.sum())
    mesh.remove_unreferenced_vertices()
    seconds["trim"] = time.perf_counter() - start
    if len(mesh.triangles) == 0:
        raise ValueError("the reconstruction is empty after trimming (too few samples, or depth too low)")
    return Reconstruction(
        vertices=np.asarray(mesh.vertices).copy(),
        faces=np.asarray(mesh.triangles).astype(np.int64),
        raw_faces=int(raw_faces),
        raw_components=int(raw_components),
        components=_component_count(mesh),
        watertight=bool(mesh.is_watertight()),
        seconds=seconds,
    )
