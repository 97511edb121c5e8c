"""Surface reconstruction from oriented samples: screened Poisson, then clean-up.

The paper's first application (Section 5, Fig. 14): blue-noise samples of a noisy scan are
smooth and even, and a surface reconstructed from them inherits that. Open3D's screened
Poisson reconstruction (Kazhdan and Hoppe 2013) fits an indicator function to the oriented
points and always returns a closed surface: where the scan is open (a border, a hole) it
lays a skin over empty space. Each vertex carries a Poisson density, the octree depth of the
samples that support it (a log2 scale); on the data it varies little (all of a closed
scan's vertices lie within about 8 median absolute deviations (MAD) of the median) and over
a skin it falls by 20 MAD or more within one sample spacing of the data's edge. The trimming
therefore removes

- vertices whose density lies more than ``density_cut`` MAD below the median, which leaves a
  closed scan's surface closed and cuts a skin where the data ends;
- faces farther than ``max_distance`` from every sample;
- non-manifold edges and degenerate faces, which those cuts can leave;
- connected pieces with less than ``min_component`` of the total area.

:class:`Reconstruction` counts the faces each of these removed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..mesh.surface import Surface
from ..pointcloud import PointSurface, make_point_surface
from ..progress import stage

__all__ = ["Reconstruction", "poisson_reconstruct", "density_threshold", "scan_size", "scan_of"]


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
        Whether every edge of the result has exactly two faces, consistently oriented
        (trimesh's ``is_watertight`` and ``is_winding_consistent``).
    seconds : dict
        Wall time of each stage (``poisson``, ``trim``).
    trimmed : dict
        Faces removed by each trimming step, in order: ``density`` (at vertices below the
        density threshold), ``distance`` (far from every sample), ``non-manifold`` (at
        non-manifold edges, and degenerate faces) and ``pieces`` (small pieces).
    density_threshold : float
        The Poisson density below which vertices were removed (``-inf`` with no density
        trimming).
    """

    vertices: np.ndarray
    faces: np.ndarray
    raw_faces: int
    raw_components: int
    components: int
    watertight: bool
    seconds: dict
    trimmed: dict
    density_threshold: float

    @property
    def trimmed_faces(self) -> int:
        """Faces removed by the trimming in all."""
        return int(sum(self.trimmed.values()))

    def trim_summary(self) -> str:
        """What the trimming removed, in words: ``"nothing trimmed"`` or, for example,
        ``"trimmed 1687 faces (1650 at low density, 37 far from the samples)"``."""
        words = {
            "density": "at low density",
            "distance": "far from the samples",
            "non-manifold": "at non-manifold edges or degenerate",
            "pieces": "in small pieces",
        }
        parts = [f"{count} {words.get(step, step)}" for step, count in self.trimmed.items() if count]
        if not parts:
            return "nothing trimmed"
        return f"trimmed {self.trimmed_faces} faces ({', '.join(parts)})"


def density_threshold(density: np.ndarray, cut: float) -> float:
    """The Poisson density ``cut`` median absolute deviations below the median.

    Parameters
    ----------
    density : (n_v,) float array
        Poisson density of each vertex.
    cut : float
        How many MAD below the median the threshold lies; 0 means no threshold (``-inf``).

    Returns
    -------
    float
        Vertices whose density is below this are where the data ends. Where the MAD is zero
        (more than half the vertices share one density) the mean absolute deviation stands
        in for it.

    Examples
    --------
    >>> density = np.array([5.0, 5.1, 5.2, 5.3, 5.4, 2.0])  # the last vertex on a skin
    >>> round(density_threshold(density, 10), 2)  # the median less ten median absolute deviations
    3.65
    >>> density < density_threshold(density, 10)
    array([False, False, False, False, False,  True])
    >>> density_threshold(np.array([5.0, 5.1]), 0)
    -inf
    """
    density = np.asarray(density, dtype=np.float64)
    if cut == 0 or density.size == 0:
        return -np.inf
    median = float(np.median(density))
    spread = float(np.median(np.abs(density - median))) or float(np.mean(np.abs(density - median)))
    return median - cut * spread


def _component_count(mesh) -> int:
    clusters, _, _ = mesh.cluster_connected_triangles()
    return int(np.asarray(clusters).max()) + 1 if len(clusters) else 0


def _check_settings(depth: int, density_cut: float, min_component: float) -> None:
    if isinstance(depth, bool) or not isinstance(depth, (int, np.integer)) or not 1 <= depth <= 16:
        raise ValueError(f"depth must be an integer in [1, 16], got {depth!r}")
    if not (np.isfinite(density_cut) and density_cut >= 0):
        raise ValueError(
            f"density_cut must be a finite number >= 0 (0: no density trimming), got {density_cut!r}"
        )
    if not 0 <= min_component < 1:
        raise ValueError(f"min_component must lie in [0, 1), got {min_component!r}")


def _trim(
    mesh, density: np.ndarray, threshold: float, tree: cKDTree, max_distance: float, min_component: float
):
    """Apply the trimming steps to the open3d ``mesh`` in place; faces removed by each."""
    trimmed = {}

    def removed(step: str, before: int) -> None:
        trimmed[step] = before - len(mesh.triangles)

    before = len(mesh.triangles)
    low = density < threshold
    if low.any():
        mesh.remove_vertices_by_mask(low)
    removed("density", before)
    before = len(mesh.triangles)
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.triangles)
    if len(faces):
        mesh.remove_triangles_by_mask(tree.query(vertices[faces].mean(axis=1))[0] > max_distance)
    removed("distance", before)
    before = len(mesh.triangles)
    mesh.remove_non_manifold_edges()
    mesh.remove_degenerate_triangles()
    removed("non-manifold", before)
    before = len(mesh.triangles)
    clusters, _, cluster_area = mesh.cluster_connected_triangles()
    clusters, cluster_area = np.asarray(clusters), np.asarray(cluster_area)
    if len(cluster_area):
        mesh.remove_triangles_by_mask(cluster_area[clusters] < min_component * cluster_area.sum())
    removed("pieces", before)
    mesh.remove_unreferenced_vertices()
    return trimmed


def _is_watertight(vertices: np.ndarray, faces: np.ndarray) -> bool:
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    return bool(mesh.is_watertight and mesh.is_winding_consistent)


def poisson_reconstruct(
    points: np.ndarray,
    normals: np.ndarray,
    *,
    depth: int = 8,
    density_cut: float = 12.0,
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
    density_cut : float
        Vertices whose Poisson density lies more than this many median absolute deviations
        below the median are removed (see :func:`density_threshold`); at least 0, and 0
        turns this trimming off. The default 12 leaves closed scans closed (their lowest
        vertex lies within about 8) and cuts the skin over holes and past borders (20 and
        more).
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
    _check_settings(depth, density_cut, min_component)
    points = np.asarray(points, dtype=np.float64)
    tree = cKDTree(points)
    if max_distance is None:
        max_distance = 4.0 * float(tree.query(points, k=2)[0][:, 1].mean())
    seconds = {}
    start = time.perf_counter()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.normals = o3d.utility.Vector3dVector(np.asarray(normals, dtype=np.float64))
    with stage(f"poisson reconstruction at depth {depth}"):
        mesh, density = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=int(depth))
    seconds["poisson"] = time.perf_counter() - start
    start = time.perf_counter()
    raw_faces = len(mesh.triangles)
    raw_components = _component_count(mesh)
    density = np.asarray(density)
    threshold = density_threshold(density, density_cut)
    with stage("trimming"):
        trimmed = _trim(mesh, density, threshold, tree, max_distance, min_component)
    seconds["trim"] = time.perf_counter() - start
    if len(mesh.triangles) == 0:
        raise ValueError("the reconstruction is empty after trimming (too few samples, or depth too low)")
    vertices = np.asarray(mesh.vertices).copy()
    faces = np.asarray(mesh.triangles).astype(np.int64)
    return Reconstruction(
        vertices=vertices,
        faces=faces,
        raw_faces=int(raw_faces),
        raw_components=int(raw_components),
        components=_component_count(mesh),
        watertight=_is_watertight(vertices, faces),
        seconds=seconds,
        trimmed=trimmed,
        density_threshold=float(threshold),
    )


def scan_size(n: int) -> int:
    """The points of the scan :func:`scan_of` makes of a mesh for ``n`` samples: 8 n, at least 20,000."""
    return max(8 * n, 20000)


def scan_of(surface: Surface | PointSurface, n: int, *, seed: int = 0) -> PointSurface:
    """What to reconstruct from: a point cloud as it is, a mesh as a random scan of it.

    Parameters
    ----------
    surface : Surface or PointSurface
    n : int
        Blue-noise samples the scan is for; a mesh is sampled at :func:`scan_size` points,
        uniformly by area, with its faces' normals.
    seed : int
        Of the random points on a mesh.

    Returns
    -------
    PointSurface

    Raises
    ------
    ValueError
        Too many samples for the memory available (checked before the scan is made).
    """
    if isinstance(surface, PointSurface):
        return surface
    import trimesh

    from ..sampler.memory import check_memory

    check_memory(surface, n)  # before the point cloud of 8 n points is made
    count = scan_size(n)
    mesh = trimesh.Trimesh(surface.vertices, surface.faces, process=False)
    points, face = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return make_point_surface(points, surface.face_normals[np.asarray(face)])
