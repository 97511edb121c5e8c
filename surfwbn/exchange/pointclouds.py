"""Reading point clouds: PLY, OBJ or OFF vertices, PCD (Open3D) and XYZ text, into a PointSurface.

Normals are read where the file holds them (PLY ``nx ny nz``, PCD, the last three XYZ
columns; a mesh's faces give its vertices' normals) and estimated otherwise.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..convert import ply_normals
from ..mesh.surface import make_surface, vertex_normals
from ..pointcloud import PointSurface, make_point_surface
from ._readers import VTK_SUFFIXES, load_trimesh, load_vtk
from .paths import readable_file

__all__ = [
    "POINT_READERS",
    "POINT_SUFFIXES",
    "load_point_surface",
]


def _read_xyz(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    if not path.read_text(errors="replace").strip():
        return np.zeros((0, 3)), None
    try:
        table = np.loadtxt(path, ndmin=2)
    except ValueError as error:
        raise ValueError(f"{path}: could not read an XYZ file ({error})") from None
    if table.size == 0:
        return np.zeros((0, 3)), None
    if table.shape[1] not in (3, 6):
        raise ValueError(f"{path}: XYZ lines must hold 3 (x y z) or 6 (and nx ny nz) numbers")
    return table[:, :3], (table[:, 3:6] if table.shape[1] == 6 else None)


def _read_pcd(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    try:
        import open3d as o3d
    except ImportError:
        raise ValueError(f"{path}: reading PCD files needs open3d (pip install 'surfwbn[open3d]')") from None
    cloud = o3d.io.read_point_cloud(str(path), remove_nan_points=False, remove_infinite_points=False)
    points = np.asarray(cloud.points, dtype=np.float64)
    return points, (np.asarray(cloud.normals, dtype=np.float64) if cloud.has_normals() else None)


def _read_vertices(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    # a mesh file's vertices: with faces, the distinct ones and the faces' area-weighted
    # normals around them; without, the vertices and the PLY normals they carry
    import trimesh

    loaded = load_trimesh(path, trimesh)
    faces = getattr(loaded, "faces", None)
    if faces is not None and len(faces):
        try:
            return vertex_normals(make_surface(np.asarray(loaded.vertices), np.asarray(faces)))
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None
    points = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64)
    return points, ply_normals(loaded)


#: The reader of each point-cloud format, by extension: ``reader(path) -> (points, normals
#: or None)``; VTK files are read through PyVista instead (:data:`VTK_SUFFIXES`).
POINT_READERS: dict[str, Callable[[Path], tuple[np.ndarray, np.ndarray | None]]] = {
    ".ply": _read_vertices,
    ".pcd": _read_pcd,
    ".xyz": _read_xyz,
    ".obj": _read_vertices,
    ".off": _read_vertices,
    ".stl": _read_vertices,
    ".glb": _read_vertices,
    ".gltf": _read_vertices,
}

#: The point-cloud formats (a mesh file gives its vertices).
POINT_SUFFIXES = tuple(POINT_READERS)


def load_point_surface(path: str | os.PathLike) -> PointSurface:
    """Read a point cloud (or a mesh's vertices) into a :class:`~surfwbn.pointcloud.PointSurface`.

    Parameters
    ----------
    path : str or path-like
        A PLY, OBJ or OFF file (faces, if any, only give the vertices' normals), a PCD
        file (open3d) or an XYZ text file. Normals are read where present (PLY ``nx ny
        nz``, PCD, the last three XYZ columns) and estimated otherwise.

    Returns
    -------
    PointSurface

    Raises
    ------
    FileNotFoundError, PermissionError
        If the file is missing or unreadable.
    ValueError
        If the file holds no points, NaN coordinates, too few distinct points, collinear
        points, or normals that are bad or cannot be estimated. The message starts with
        the path.
    """
    path = Path(path)
    readable_file(path, "point cloud file")
    suffix = path.suffix.lower()
    if suffix in VTK_SUFFIXES:
        return load_vtk(path, points=True)
    if suffix not in POINT_READERS:
        raise ValueError(
            f"{path}: unsupported point cloud format {suffix!r} "
            f"(expected one of {', '.join(sorted(set(POINT_SUFFIXES + VTK_SUFFIXES)))})"
        )
    points, normals = POINT_READERS[suffix](path)
    if len(points) == 0:
        raise ValueError(f"{path}: the file has neither faces nor points")
    try:
        return make_point_surface(points, normals)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
