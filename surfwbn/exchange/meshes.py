"""Reading triangle meshes (and the clouds of files without faces), their vertex densities; writing meshes.

Meshes are read through trimesh (OBJ, PLY, STL, OFF, GLB) or PyVista (VTK and VTK XML
PolyData); a file without faces, a PCD or an XYZ file is a point cloud
(:func:`surfwbn.exchange.pointclouds.load_point_surface`). Meshes are written by trimesh,
atomically (:mod:`surfwbn.exchange.atomic`).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..convert import as_surface, trimesh_colours
from ..mesh.surface import Surface, make_surface
from ..pointcloud import PointSurface
from ._readers import MESH_SUFFIXES, VTK_SUFFIXES, load_trimesh, load_vtk, read_ply_vertices
from .atomic import atomic_write, check_destination
from .paths import readable_file
from .pointclouds import load_point_surface

__all__ = [
    "MESH_SUFFIXES",
    "VTK_SUFFIXES",
    "MESH_OUTPUT_SUFFIXES",
    "MESH_READERS",
    "bundled_mesh_path",
    "load_surface",
    "load_vertex_attribute",
    "load_vertex_density",
    "check_mesh_output_path",
    "save_mesh",
]


#: The extensions meshes are written in (by trimesh).
MESH_OUTPUT_SUFFIXES = (".ply", ".obj", ".off", ".stl", ".glb")


def bundled_mesh_path() -> Path:
    """Path of the bundled default mesh (Keenan Crane's "spot", CC0)."""
    return Path(__file__).parents[1] / "data" / "spot.obj"


def load_surface(path: str | os.PathLike, *, points: bool = False) -> Surface | PointSurface:
    """Read a triangle mesh, or a point cloud, into a surface.

    Parameters
    ----------
    path : str or path-like
        An OBJ, PLY, STL, OFF, GLB or glTF mesh (scenes are merged into one mesh; vertex
        or face colours, or a base-colour texture, are kept as ``Surface.colours``), or a VTK
        ``.vtk``/``.vtp`` PolyData through PyVista (the ``viewer`` extra); a PLY, OBJ, OFF,
        VTK file without faces, a PCD or an XYZ file is read as a point cloud
        (:func:`load_point_surface`).
    points : bool
        Read the file as a point cloud even if it has faces (its vertices, with the
        faces' area-weighted normals).

    Returns
    -------
    Surface or PointSurface

    Raises
    ------
    FileNotFoundError, PermissionError
        If the file is missing or unreadable.
    ValueError
        If the format is unsupported, the file holds no triangle mesh nor points, zero
        area, or NaN/infinite vertices (and see :func:`load_point_surface`). The message
        starts with the path.
    """
    path = Path(path)
    readable_file(path, "mesh file")
    suffix = path.suffix.lower()
    if points and suffix not in VTK_SUFFIXES:
        return load_point_surface(path)
    reader = MESH_READERS.get(suffix)
    if reader is None:
        raise ValueError(
            f"{path}: unsupported mesh format {suffix!r} (expected one of {', '.join(MESH_READERS)})"
        )
    return reader(path, points)


def _read_trimesh(path: Path, points: bool) -> Surface | PointSurface:
    # a mesh file through trimesh; one without faces is a point cloud
    import trimesh

    loaded = load_trimesh(path, trimesh, scene=True)
    if isinstance(loaded, trimesh.Scene):  # its meshes merged, each keeping its colours
        try:
            return as_surface(loaded)
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None
    faces = getattr(loaded, "faces", None)
    if faces is None or len(faces) == 0:
        if len(getattr(loaded, "vertices", ())) == 0:
            raise ValueError(f"{path}: the file has neither faces nor points")
        return load_point_surface(path)
    try:
        return make_surface(np.asarray(loaded.vertices), np.asarray(faces), colours=trimesh_colours(loaded))
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def _read_vtk(path: Path, points: bool) -> Surface | PointSurface:
    return load_vtk(path, points=points)


def _read_cloud(path: Path, points: bool) -> PointSurface:
    return load_point_surface(path)


#: The reader of each surface format, by extension: ``reader(path, points) -> Surface or
#: PointSurface`` (``points``: a mesh as a cloud of its vertices).
MESH_READERS: dict[str, Callable[[Path, bool], Surface | PointSurface]] = {
    **dict.fromkeys(MESH_SUFFIXES, _read_trimesh),
    **dict.fromkeys(VTK_SUFFIXES, _read_vtk),
    ".pcd": _read_cloud,
    ".xyz": _read_cloud,
}


def load_vertex_attribute(path: str | os.PathLike, name: str) -> np.ndarray:
    """One scalar vertex property of a PLY mesh, in the vertex order of :func:`load_surface`.

    Parameters
    ----------
    path : str or path-like
        A ``.ply`` file.
    name : str
        The vertex property, e.g. ``density``.

    Returns
    -------
    (n_v,) float array

    Raises
    ------
    ValueError
        If the file is not a PLY or has no such vertex property (the message lists those
        it has).
    """
    path = Path(path)
    readable_file(path, "mesh file")
    if path.suffix.lower() != ".ply":
        raise ValueError(f"{path}: vertex attributes are read from PLY files only")
    columns, _ = read_ply_vertices(path)
    if name not in columns:
        present = ", ".join(c for c in columns if c not in ("x", "y", "z", "points")) or "none"
        raise ValueError(f"{path}: no vertex property {name!r} (it has: {present})")
    return np.asarray(columns[name], dtype=np.float64).ravel()


def load_vertex_density(
    spec: str, mesh: str | os.PathLike | None, n_classes: int = 1
) -> np.ndarray | list[np.ndarray]:
    """A target density per mesh vertex, from a ``.npy`` file or vertex properties of a PLY mesh.

    What ``surfwbn sample --density`` and each shape of ``surfwbn batch --density`` read.

    Parameters
    ----------
    spec : str
        A ``.npy`` file of one value per vertex, (n_v,) for every class or (k, n_v) one row
        per class; or the name of a vertex property of ``mesh``, or names separated by
        commas, one per class.
    mesh : str, path-like or None
        The mesh the density belongs to; a PLY file for property names.
    n_classes : int
        Number of classes k sampled.

    Returns
    -------
    (n_v,) float array, or a list of k of them
        For :func:`surfwbn.sample`'s ``density``; their length is checked there.

    Raises
    ------
    FileNotFoundError
        The ``.npy`` file does not exist.
    ValueError
        An unreadable or non-numeric array, one of other than 1 or 2 dimensions, a row count
        other than k, property names with a mesh that is not a PLY, a property the mesh lacks,
        or a name count other than 1 or k.
    """
    if spec.lower().endswith(".npy"):
        path = Path(spec)
        if not path.is_file():
            raise FileNotFoundError(f"density file not found: {path}")
        try:
            values = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as error:
            raise ValueError(f"{path}: could not read a .npy array ({error})") from None
        if not (np.issubdtype(values.dtype, np.number) or values.dtype == bool) or values.ndim not in (1, 2):
            raise ValueError(
                f"{path}: a density is a numeric (n_v,) or (k, n_v) array, got {values.dtype} {values.shape}"
            )
        if values.ndim == 2:
            if len(values) != n_classes:
                raise ValueError(f"{path}: {len(values)} density rows for {n_classes} classes")
            return list(values)
        return values
    if mesh is None or Path(mesh).suffix.lower() != ".ply":
        where = f"{mesh}: " if mesh is not None else ""
        raise ValueError(f"{where}density {spec!r}: a vertex property needs a PLY mesh (or give a .npy file)")
    names = [name.strip() for name in spec.split(",")]
    if len(names) not in (1, n_classes):
        raise ValueError(f"density names {len(names)} properties for {n_classes} classes")
    values = [load_vertex_attribute(mesh, name) for name in names]
    return values if len(values) > 1 else values[0]


def check_mesh_output_path(path: str | os.PathLike) -> Path:
    """Check that a mesh can be written to ``path`` (.ply, .obj, .off, .stl or .glb), before work starts.

    Raises
    ------
    ValueError, PermissionError, FileNotFoundError
        An unknown extension, a missing or unwritable folder, or a folder as the path.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_OUTPUT_SUFFIXES:
        raise ValueError(
            f"unknown mesh extension {suffix or '(none)'!r} for {path}"
            " (expected .ply, .obj, .off, .stl, .glb)"
        )
    return check_destination(path)


def save_mesh(
    path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray | None = None
) -> Path:
    """Write a triangle mesh (PLY, OBJ, OFF, STL or GLB, by the extension) atomically.

    Parameters
    ----------
    path : str or path-like
    vertices : (n_v, 3) float array
    faces : (n_f, 3) int array
    colours : (n_v, 3) float array, optional
        Vertex colours, RGB in [0, 1] (kept by PLY and GLB).

    Raises
    ------
    ValueError, PermissionError, FileNotFoundError
        As :func:`check_mesh_output_path`.

    Returns
    -------
    pathlib.Path
    """
    import trimesh

    path = check_mesh_output_path(path)
    mesh = trimesh.Trimesh(np.asarray(vertices), np.asarray(faces), process=False)
    if colours is not None:
        rgba = np.column_stack([np.clip(colours, 0, 1) * 255, np.full(len(colours), 255)])
        mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=rgba.astype(np.uint8))
    data = mesh.export(file_type=path.suffix.lower()[1:])
    with atomic_write(path) as handle:
        handle.write(data if isinstance(data, bytes) else data.encode("utf-8"))
    return path
