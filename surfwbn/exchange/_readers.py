"""trimesh's and PyVista's file readers, their failures as one line that names the file.

The readers of meshes (:mod:`surfwbn.exchange.meshes`), point clouds
(:mod:`surfwbn.exchange.pointclouds`) and samples (:mod:`surfwbn.exchange.samples`) share them.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..convert import as_surface, ply_vertex_properties
from ..mesh.surface import Surface
from ..pointcloud import PointSurface

__all__ = [
    "MESH_SUFFIXES",
    "VTK_SUFFIXES",
    "load_trimesh",
    "load_vtk",
    "read_ply_vertices",
]

#: Read through trimesh: OBJ, PLY, STL, OFF, GLB and glTF (a scene's meshes merged into one).
MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
#: Read through PyVista (the ``viewer`` extra): legacy VTK and VTK XML PolyData.
VTK_SUFFIXES = (".vtk", ".vtp")


def load_trimesh(path: Path, trimesh, *, scene: bool = False):
    # the file as one trimesh object; a scene's meshes merged into one (``scene``: the Scene
    # as it is, for convert.as_surface to merge with each mesh's colours)
    try:
        loaded = trimesh.load(path, process=False)
        if isinstance(loaded, trimesh.Scene):
            clouds = [g for g in loaded.geometry.values() if isinstance(g, trimesh.PointCloud)]
            if clouds and len(clouds) == len(loaded.geometry):
                return trimesh.PointCloud(np.vstack([np.asarray(c.vertices) for c in clouds]))
            if scene and any(isinstance(g, trimesh.Trimesh) for g in loaded.geometry.values()):
                return loaded
            loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as error:  # trimesh raises many types for malformed files
        problem = _face_index_problem(path, error) if isinstance(error, IndexError) else None
        raise ValueError(
            f"{path}: {problem or f'could not read a mesh ({type(error).__name__}: {error})'}"
        ) from None
    return loaded


def _face_index_problem(path: Path, error: IndexError) -> str | None:
    # trimesh's "index i is out of bounds for axis 0 with size n" (a face naming a vertex the
    # file does not have), in the file's own numbering; None for another index error
    import re

    found = re.search(r"index (-?\d+) is out of bounds for axis \d+ with size (\d+)", str(error))
    if found is None:
        return None
    index, size = int(found.group(1)), int(found.group(2))
    if path.suffix.lower() == ".obj":  # 1-based, negative counting back from the last vertex
        shown = index + 1 if index >= 0 else index
        return (
            f"a face refers to vertex {shown}, but the file has {size} vertices "
            f"(OBJ face indices lie in 1..{size}, or -{size}..-1 counting from the end)"
        )
    return f"a face refers to vertex {index}, but the file has {size} vertices (indices 0..{size - 1})"


@contextmanager
def _quiet_vtk(pyvista):
    # VTK's messages off, and pyvista's copies of them (warnings, and records on the root logger,
    # which would also give the root logger a stderr handler for good): the error raised says it
    import logging
    import warnings

    root = logging.getLogger()
    placeholder, drop = logging.NullHandler(), lambda record: False
    root.addHandler(placeholder)
    root.addFilter(drop)
    try:
        with pyvista.vtk_verbosity("off"), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        root.removeFilter(drop)
        root.removeHandler(placeholder)


def load_vtk(path: Path, *, points: bool) -> Surface | PointSurface:
    # a .vtk or .vtp file through pyvista.read and the PolyData conversion of as_surface: its
    # polygons (triangulated) as a mesh, or its points (with point data Normals) as a cloud
    try:
        import pyvista
    except ImportError:
        raise ValueError(
            f"{path}: reading {path.suffix.lower()} files needs pyvista (pip install 'surfwbn[viewer]')"
        ) from None
    with path.open("rb") as file:
        head = file.read(64).lstrip()
    if not head.startswith((b"# vtk DataFile", b"<?xml", b"<VTKFile")):
        # checked here: VTK's own reader logs a page of errors on stderr before it fails
        raise ValueError(f"{path}: not a VTK file (no '# vtk DataFile' or XML header)")
    try:
        with _quiet_vtk(pyvista):
            data = pyvista.read(path)
        if not isinstance(data, pyvista.PolyData) and hasattr(data, "extract_surface"):
            data = data.extract_surface(algorithm="dataset_surface")  # a grid: its outer faces
    except Exception as error:  # VTK's readers raise many types for malformed files
        raise ValueError(f"{path}: could not read a VTK file ({type(error).__name__}: {error})") from None
    if not isinstance(data, pyvista.PolyData) or data.n_points == 0:
        raise ValueError(f"{path}: the file has neither faces nor points")
    try:
        return as_surface(data, points=points)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: {error}") from None


def read_ply_vertices(path: Path) -> tuple[dict[str, np.ndarray], str]:
    import trimesh

    with open(path, "rb") as handle:
        head = handle.read(65536)
    header = head.split(b"end_header", 1)[0].decode("ascii", errors="replace")
    comment = " ".join(line[8:] for line in header.splitlines() if line.startswith("comment "))
    loaded = trimesh.load(path, process=False)
    properties = ply_vertex_properties(loaded)
    if properties is None:
        return {"points": np.asarray(loaded.vertices)}, comment
    return properties, comment
