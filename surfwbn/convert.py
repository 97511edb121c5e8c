"""Surfaces from whatever a user holds in memory: a mesh or point cloud of another library, arrays.

:func:`as_surface` turns any accepted object into a :class:`~surfwbn.mesh.surface.Surface` (a
triangle mesh) or a :class:`~surfwbn.pointcloud.PointSurface` (a point cloud) through the
one validating builder of each, :func:`~surfwbn.mesh.surface.make_surface` and
:func:`~surfwbn.pointcloud.make_point_surface`.

The other way, :func:`samples_to_trimesh`, :func:`samples_to_open3d` and
:func:`samples_to_pyvista` (``SampleResult.to_trimesh()`` and so on) hand samples to those
libraries, with their normals, classes and faces, and as colours the mesh's colours at the
samples (``SampleResult.colors``) where it has them, else the class colours
(:data:`surfwbn.render.palette.CLASS_COLOURS`).

Accepted inputs (:func:`surfwbn.as_surface` and :func:`surfwbn.sample` take a path too, read
by :func:`surfwbn.exchange.load_surface`):

- a ``Surface`` or ``PointSurface``: returned as it is;
- ``trimesh.Trimesh``, ``trimesh.PointCloud``, ``trimesh.Scene`` (its geometry merged);
- Open3D ``TriangleMesh`` and ``PointCloud``, legacy (``open3d.geometry``) or tensor
  (``open3d.t.geometry``);
- ``pyvista.PolyData``: polygons and triangle strips are split into triangles; without
  polygons its points are a point cloud;
- a pair ``(V, F)``: (n_v, 3) float vertices and (n_f, 3) *integer* faces, a mesh;
- a pair ``(P, N)``: (n, 3) points and (n, 3) *float* normals, a point cloud (the second
  array's dtype tells a pair of faces from one of normals);
- an (n, 3) array: a point cloud whose normals are estimated; an (n, 6) array: points and
  normals, ``x y z nx ny nz`` per row, as in an XYZ file.

Point clouds keep the normals they carry (Open3D normals, PyVista's active point normals or
``Normals``, a trimesh cloud's ``metadata["normals"]`` or PLY ``nx ny nz``). Meshes keep
their colours (:class:`~surfwbn.mesh.attributes.SurfaceColours`): a trimesh's vertex or
face colours or base-colour texture (:func:`trimesh_colours`), an Open3D mesh's vertex
colours, a PolyData's ``RGB`` or ``RGBA`` point data. The
libraries are recognised by the module of the object's type, so none of them is imported
unless such an object is passed.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from .mesh.attributes import SurfaceColours, merge_colours
from .mesh.surface import Surface, make_surface, vertex_normals
from .pointcloud import PointSurface, make_point_surface
from .render.palette import class_colours

__all__ = [
    "as_surface",
    "ACCEPTED",
    "ply_vertex_properties",
    "ply_normals",
    "trimesh_colours",
    "samples_to_trimesh",
    "samples_to_open3d",
    "samples_to_pyvista",
]

#: What :func:`as_surface` accepts, as its TypeError lists it.
ACCEPTED = (
    "a path (str or os.PathLike), a surfwbn Surface or PointSurface, a trimesh Trimesh, PointCloud "
    "or Scene, an open3d (legacy or tensor) TriangleMesh or PointCloud, a pyvista PolyData, a pair "
    "(V, F) of (n_v, 3) vertices and (n_f, 3) integer faces, a pair (points, normals), or an "
    "(n, 3) or (n, 6) array of points [and normals]; build other meshes with surfwbn.make_surface"
)


def as_surface(obj: Any, *, points: bool = False) -> Surface | PointSurface:
    """Any accepted mesh or point cloud as a :class:`Surface` or :class:`PointSurface`.

    Parameters
    ----------
    obj : Surface, PointSurface, trimesh, open3d or pyvista object, pair or array
        See the module docstring for the full list and how pairs and arrays are read.
    points : bool
        Take a mesh as a point cloud: its vertices, with the area-weighted normals of the
        faces around them (as :func:`surfwbn.exchange.load_surface` does with ``points=True``).

    Returns
    -------
    Surface or PointSurface

    Raises
    ------
    TypeError
        If ``obj`` is of none of the accepted types (the message lists them), or a path.
    ValueError
        If the mesh or points fail the builders' checks (shapes, NaN, zero area, ...).

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    >>> as_surface((V, np.array([[0, 1, 2]]))).area
    0.5
    """
    if isinstance(obj, (str, os.PathLike)):
        raise TypeError(
            f"as_surface takes objects, not the path {obj}: read a file with "
            "surfwbn.exchange.load_surface, or give it to surfwbn.as_surface or surfwbn.sample"
        )
    if isinstance(obj, (Surface, PointSurface)):
        return _as_points(obj) if points and isinstance(obj, Surface) else obj
    library = _library_of(obj)
    colours = None
    if library == "trimesh":
        obj, colours = _trimesh_with_colours(obj)
    elif library is not None:
        colours = _COLOURS[library](obj)
    if library is not None:
        vertices, faces, normals = _READERS[library](obj)
    else:
        vertices, faces, normals = _arrays_of(obj)
    if faces is None:
        return make_point_surface(vertices, normals)
    if points:
        return _as_points(make_surface(vertices, faces))
    return make_surface(vertices, faces, colours=colours)


def _library_of(obj: object) -> str | None:
    # the library an object comes from, by the modules of its type and its bases (a
    # subclass defined elsewhere still counts), without importing any library
    for klass in type(obj).__mro__:
        root = klass.__module__.split(".", 1)[0]
        if root in _READERS:
            return root
    return None


def _as_points(surface: Surface) -> PointSurface:
    # a mesh's distinct vertices with the area-weighted normals of the faces around them
    positions, normals = vertex_normals(surface)
    return make_point_surface(positions, normals)


def _rejected(obj: object) -> TypeError:
    kind = type(obj)
    return TypeError(f"cannot make a surface of a {kind.__module__}.{kind.__qualname__}: expected {ACCEPTED}")


def _arrays_of(obj: object) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    # a (V, F) or (points, normals) pair, or an (n, 3) / (n, 6) array
    if isinstance(obj, (tuple, list)) and len(obj) == 2:
        first, second = (np.asarray(part) for part in obj)
        if first.ndim == 2 and second.ndim == 2 and first.dtype != object and second.dtype != object:
            if np.issubdtype(second.dtype, np.integer):
                return first, second, None
            if np.issubdtype(second.dtype, np.floating):
                if len(second) != len(first):
                    raise ValueError(
                        f"a pair (points, normals) needs one normal per point, got {len(first)} points "
                        f"and {len(second)} normals (the faces of a pair (V, F) are an integer array)"
                    )
                return first, None, second
            raise TypeError(
                "the second array of a pair must hold integer faces (V, F) or float normals "
                f"(points, normals), got dtype {second.dtype}"
            )
    if not isinstance(obj, (np.ndarray, tuple, list)):
        raise _rejected(obj)
    try:
        array = np.asarray(obj, dtype=np.float64)
    except (TypeError, ValueError):
        raise _rejected(obj) from None
    if array.ndim == 2 and array.shape[1] == 6:
        return array[:, :3], None, array[:, 3:]
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(
            f"an array of points must have shape (n, 3), or (n, 6) with normals, got {array.shape}"
        )
    return array, None, None


def _from_trimesh(obj: Any) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    # a Trimesh or PointCloud (a Scene is merged first, by _trimesh_with_colours)
    vertices = np.asarray(obj.vertices, dtype=np.float64)
    faces = getattr(obj, "faces", None)
    if faces is not None and len(faces):
        return vertices, np.asarray(faces), None
    normals = getattr(obj, "metadata", {}).get("normals")  # as samples_to_trimesh keeps them
    if normals is None:
        normals = ply_normals(obj)
    return vertices, None, None if normals is None else np.asarray(normals, dtype=np.float64)


def _trimesh_with_colours(obj: Any) -> tuple[Any, SurfaceColours | None]:
    # a trimesh object, a Scene merged into one mesh (or one cloud if it holds only clouds),
    # and the colours of its meshes, each part keeping its own
    import trimesh

    if not isinstance(obj, trimesh.Scene):
        return obj, trimesh_colours(obj) if isinstance(obj, trimesh.Trimesh) else None
    parts = list(obj.dump())
    clouds = [part for part in parts if isinstance(part, trimesh.PointCloud)]
    if parts and len(clouds) == len(parts):
        return trimesh.PointCloud(np.vstack([np.asarray(c.vertices) for c in clouds])), None
    meshes = [part for part in parts if isinstance(part, trimesh.Trimesh)]
    if not meshes:
        raise ValueError("the trimesh Scene holds neither triangle meshes nor point clouds")
    return _concatenated(meshes, trimesh), merge_colours(
        [trimesh_colours(mesh) for mesh in meshes],
        [len(mesh.vertices) for mesh in meshes],
        [len(mesh.faces) for mesh in meshes],
    )


def _concatenated(meshes: list, trimesh: Any) -> Any:
    # the meshes' vertices and faces stacked in order, as trimesh.util.concatenate stacks
    # them, without merging their materials into one (which blurs several textures)
    offsets = np.cumsum([0] + [len(mesh.vertices) for mesh in meshes[:-1]])
    vertices = np.vstack([np.asarray(mesh.vertices, dtype=np.float64) for mesh in meshes])
    faces = np.vstack([np.asarray(mesh.faces) + offset for mesh, offset in zip(meshes, offsets, strict=True)])
    return trimesh.Trimesh(vertices, faces, process=False)


def _from_open3d(obj: Any) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    name = type(obj).__name__
    if ".t." in type(obj).__module__ + ".":  # tensor geometry: attributes by name
        if name == "TriangleMesh":
            return obj.vertex.positions.numpy(), obj.triangle.indices.numpy(), None
        if name == "PointCloud":
            normals = obj.point.normals.numpy() if "normals" in obj.point else None
            return obj.point.positions.numpy(), None, normals
    elif name == "TriangleMesh":
        return np.asarray(obj.vertices), np.asarray(obj.triangles), None
    elif name == "PointCloud":
        normals = np.asarray(obj.normals) if obj.has_normals() else None
        return np.asarray(obj.points), None, normals
    raise _rejected(obj)


def _from_pyvista(obj: Any) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    import pyvista

    if not isinstance(obj, pyvista.PolyData):
        raise _rejected(obj)
    if obj.n_strips or (len(obj.faces) and not obj.is_all_triangles):
        obj = obj.triangulate()
    cells = np.asarray(obj.faces)
    points = np.asarray(obj.points, dtype=np.float64)
    if len(cells):
        return points, cells.reshape(-1, 4)[:, 1:], None
    normals = obj.point_data.active_normals
    if normals is None and "Normals" in obj.point_data:
        normals = obj.point_data["Normals"]
    return points, None, None if normals is None else np.asarray(normals, dtype=np.float64)


_READERS = {"trimesh": _from_trimesh, "open3d": _from_open3d, "pyvista": _from_pyvista}


def trimesh_colours(mesh: Any) -> SurfaceColours | None:
    """The colours of a ``trimesh.Trimesh``: its vertex or face colours, or its base-colour texture.

    A texture is a glTF PBR material's ``baseColorTexture`` times its ``baseColorFactor``, or
    the image of a simple material (an OBJ's ``map_Kd``, whose ``Kd`` is left out as most
    viewers do); a material without an image colours every face with its base colour
    (``baseColorFactor`` or ``Kd``). Alpha is dropped; the grey placeholder trimesh makes for
    texture coordinates without a material (an OBJ with no ``mtllib``) is no colour. A
    scene's meshes keep each their own (:func:`as_surface` merges them).

    Returns
    -------
    SurfaceColours or None
        None where the mesh has no colours of its own (trimesh's default grey).
    """
    visual = getattr(mesh, "visual", None)
    kind = getattr(visual, "kind", None)
    if kind == "vertex":
        return SurfaceColours(vertex=np.asarray(visual.vertex_colors)[:, :3] / 255.0)
    if kind == "face":
        return SurfaceColours(face=np.asarray(visual.face_colors)[:, :3] / 255.0)
    if kind != "texture":
        return None
    material = visual.material
    image = getattr(material, "baseColorTexture", None)
    factor = _unit_colour(getattr(material, "baseColorFactor", None))
    if image is None and not hasattr(material, "baseColorTexture"):
        image, factor = getattr(material, "image", None), None
        if _is_placeholder(image):  # texture coordinates without a material: no colour
            return None
        if image is None:
            factor = _unit_colour(getattr(material, "diffuse", None))
    if image is None or visual.uv is None:
        colour = np.ones(3) if factor is None else factor
        return SurfaceColours(face=np.tile(colour, (len(mesh.faces), 1)))
    pixels = np.asarray(image.convert("RGB") if hasattr(image, "convert") else image, dtype=np.uint8)
    return SurfaceColours(
        uv=np.asarray(visual.uv, dtype=np.float64),
        images=(pixels,),
        face_image=np.zeros(len(mesh.faces), dtype=np.int64),
        factors=None if factor is None else factor[None],
    )


def _is_placeholder(image: Any) -> bool:
    # the image trimesh makes up for texture coordinates that come without a material (an
    # OBJ with vt lines and no mtllib)
    from trimesh.visual.material import color_image

    return image is not None and np.array_equal(np.asarray(image), np.asarray(color_image()))


def _unit_colour(colour: Any) -> np.ndarray | None:
    # an RGB(A) colour as RGB in [0, 1] (trimesh keeps 8-bit ones), None for none
    if colour is None:
        return None
    colour = np.asarray(colour)
    rgb = colour[:3].astype(np.float64)
    return rgb / 255.0 if colour.dtype.kind in "ui" or rgb.max() > 1 else rgb


def _open3d_colours(obj: Any) -> SurfaceColours | None:
    if ".t." in type(obj).__module__ + ".":
        if type(obj).__name__ == "TriangleMesh" and "colors" in obj.vertex:
            return SurfaceColours(vertex=np.clip(obj.vertex.colors.numpy(), 0, 1))
        return None
    if type(obj).__name__ == "TriangleMesh" and obj.has_vertex_colors():
        return SurfaceColours(vertex=np.clip(np.asarray(obj.vertex_colors), 0, 1))
    return None


def _pyvista_colours(obj: Any) -> SurfaceColours | None:
    # 8-bit RGB(A) point data, as VTK's PLY reader names it
    for name in ("RGB", "RGBA"):
        if name in obj.point_data:
            values = np.asarray(obj.point_data[name])
            if values.ndim == 2 and values.shape[1] in (3, 4) and values.dtype == np.uint8:
                return SurfaceColours(vertex=values[:, :3] / 255.0)
    return None


_COLOURS = {"open3d": _open3d_colours, "pyvista": _pyvista_colours}


def _sample_rgb8(result: Any) -> np.ndarray:
    # (n, 3) uint8: the mesh's colours at the samples where it has them, else the class colours
    if getattr(result, "colors", None) is not None:
        return np.round(np.clip(result.colors, 0, 1) * 255).astype(np.uint8)
    return class_colours(result.classes)


def ply_vertex_properties(loaded: object) -> dict[str, np.ndarray] | None:
    """The per-vertex properties of a PLY file as trimesh read it (``x``, ``nx``, ``class``, ...).

    trimesh keeps them in ``metadata['_ply_raw']``: a structured array for a binary file, a
    dict of arrays for an ASCII one. None where the object came from no PLY file.
    """
    vertex = getattr(loaded, "metadata", {}).get("_ply_raw", {}).get("vertex", {}).get("data")
    if vertex is None:
        return None
    if isinstance(vertex, Mapping):  # ASCII PLY: one array per property
        return {name: np.asarray(values).ravel() for name, values in vertex.items()}
    return {name: np.asarray(vertex[name]).ravel() for name in vertex.dtype.names}


def ply_normals(loaded: object) -> np.ndarray | None:
    """The (n, 3) vertex normals a PLY file holds (``nx ny nz``), or None."""
    properties = ply_vertex_properties(loaded)
    if properties is None or not {"nx", "ny", "nz"} <= set(properties):
        return None
    return np.column_stack([properties[f"n{a}"].astype(np.float64) for a in "xyz"])


def samples_to_trimesh(result: Any) -> Any:
    """Samples as a ``trimesh.PointCloud``, coloured by the mesh or by class.

    Parameters
    ----------
    result : SampleResult

    Returns
    -------
    trimesh.PointCloud
        Vertex colours ``result.colors`` where the mesh has colours, else those of the
        classes (:data:`~surfwbn.render.palette.CLASS_COLOURS`); ``metadata`` holds
        ``normals`` (n, 3), ``classes`` (n,), ``face_index`` (n,) and ``settings`` (a dict).
    """
    import trimesh

    colours = np.column_stack([_sample_rgb8(result), np.full(result.n, 255, dtype=np.uint8)])
    metadata = {
        "normals": np.asarray(result.normals),
        "classes": np.asarray(result.classes),
        "face_index": np.asarray(result.face_index),
        "settings": result.settings(),
    }
    return trimesh.PointCloud(np.asarray(result.points), colors=colours, metadata=metadata)


def samples_to_open3d(result: Any, *, tensor: bool = False) -> Any:
    """Samples as an Open3D point cloud with normals, coloured by the mesh or by class.

    Parameters
    ----------
    result : SampleResult
    tensor : bool
        A tensor ``open3d.t.geometry.PointCloud`` (float64 ``positions`` and ``normals``,
        ``colors`` in [0, 1], and int32 (n, 1) attributes ``class`` and ``face_index``)
        instead of a legacy ``open3d.geometry.PointCloud``, which holds only points,
        normals and colours, so its classes are the colours of
        :data:`~surfwbn.render.palette.CLASS_COLOURS`. The colours are ``result.colors``
        instead where the mesh has colours.

    Returns
    -------
    open3d.geometry.PointCloud or open3d.t.geometry.PointCloud
    """
    import open3d as o3d

    colours = _sample_rgb8(result) / 255.0
    if tensor:
        cloud = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.asarray(result.points, dtype=np.float64)))
        cloud.point.normals = o3d.core.Tensor(np.asarray(result.normals, dtype=np.float64))
        cloud.point.colors = o3d.core.Tensor(colours)
        cloud.point["class"] = o3d.core.Tensor(np.asarray(result.classes, dtype=np.int32)[:, None])
        cloud.point["face_index"] = o3d.core.Tensor(np.asarray(result.face_index, dtype=np.int32)[:, None])
        return cloud
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(result.points, dtype=np.float64)))
    cloud.normals = o3d.utility.Vector3dVector(np.asarray(result.normals, dtype=np.float64))
    cloud.colors = o3d.utility.Vector3dVector(colours)
    return cloud


def samples_to_pyvista(result: Any) -> Any:
    """Samples as a ``pyvista.PolyData`` of vertex cells.

    Parameters
    ----------
    result : SampleResult

    Returns
    -------
    pyvista.PolyData
        Point data ``Normals`` (the active normals), ``class`` (the active scalars),
        ``face_index`` and ``RGB`` (uint8: the mesh's colours at the samples where it has
        them, else the class colours; ``plotter.add_mesh(cloud, scalars="RGB", rgb=True)``
        shows them); field data ``settings`` (one JSON string).
    """
    import json

    import pyvista

    cloud = pyvista.PolyData(np.asarray(result.points, dtype=np.float64))
    cloud.point_data["Normals"] = np.asarray(result.normals, dtype=np.float64)
    cloud.point_data.active_normals_name = "Normals"
    cloud.point_data["class"] = np.asarray(result.classes, dtype=np.int32)
    cloud.point_data["face_index"] = np.asarray(result.face_index, dtype=np.int32)
    cloud.point_data["RGB"] = _sample_rgb8(result)
    cloud.point_data.active_scalars_name = "class"
    cloud.field_data["settings"] = [json.dumps(result.settings(), sort_keys=True, default=str)]
    return cloud
