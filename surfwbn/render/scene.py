"""What a 3D picture of samples shows: the samples as spheres, the surface's faces or a cloud's points."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "SPHERE_SCALE",
    "Scene",
    "surface_geometry",
    "sample_radius",
    "splat_radius",
]


#: Sample sphere radius over the median distance of a sample to its nearest neighbour.
SPHERE_SCALE = 0.28


@dataclass(frozen=True)
class Scene:
    # what a 3D picture shows, in the data's units
    points: np.ndarray  # (n, 3) samples
    colours: np.ndarray  # (n, 3) rgb in [0, 1]
    radii: np.ndarray  # (n,)
    normals: np.ndarray | None  # (n, 3)
    vertices: np.ndarray | None  # (n_v, 3) the surface, with faces
    faces: np.ndarray | None  # (n_f, 3)
    cloud: np.ndarray | None  # (m, 3) a point cloud's points, drawn grey

    def extent_points(self) -> np.ndarray:
        parts = [self.points] + [a for a in (self.vertices, self.cloud) if a is not None and len(a)]
        return np.vstack(parts)


def surface_geometry(surface) -> dict[str, np.ndarray]:
    """What :func:`render_samples_png` draws of a surface: a mesh's faces or a point cloud's points.

    Parameters
    ----------
    surface : surfwbn.mesh.surface.Surface or surfwbn.pointcloud.PointSurface

    Returns
    -------
    dict
        Keyword arguments of :func:`render_samples_png`; a cloud of more than 200,000 points
        is thinned evenly (every k-th point) to that many.
    """
    faces = getattr(surface, "faces", None)
    if faces is not None:
        return {"vertices": surface.vertices, "faces": faces}
    points = np.asarray(surface.points)
    return {"cloud": points[:: max(1, -(-len(points) // _MAX_CLOUD))]}


_MAX_CLOUD = 200_000


def sample_radius(points: np.ndarray) -> float:
    """Radius of the spheres that show samples: :data:`SPHERE_SCALE` times their median spacing.

    The spacing is the median distance of a sample to its nearest neighbour (the hexagonal
    spacing, for blue noise), so neighbouring spheres stay apart at any count.
    """
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=np.float64)
    if len(points) < 2:
        return _fallback_radius(points)
    distance, _ = cKDTree(points).query(points, k=2)
    spacing = float(np.median(distance[:, 1]))
    return SPHERE_SCALE * (spacing or 1e-3 * float(np.ptp(points, axis=0).max()))


def splat_radius(cloud: np.ndarray) -> float:
    """Radius of a cloud point's disc: the median distance to the 4th nearest neighbour.

    Discs this wide overlap everywhere (even where a random scan is sparse), so the cloud
    looks like an opaque surface that hides its far side.
    """
    from scipy.spatial import cKDTree

    cloud = np.asarray(cloud, dtype=np.float64)
    if len(cloud) < 5:
        return _fallback_radius(cloud)
    distance, _ = cKDTree(cloud).query(cloud, k=5)
    return float(np.median(distance[:, 4]))


def _fallback_radius(points: np.ndarray) -> float:
    # too few points to have a spacing: a small share of their extent, or of a unit one
    extent = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    return _FALLBACK_SHARE * (extent or 1.0)


#: The radius of a mark among too few points to have a spacing, relative to their extent.
_FALLBACK_SHARE = 0.01
