"""Reading surfaces and images, writing samples: the only module that knows file formats.

Meshes are read through trimesh (OBJ, PLY, STL, OFF, GLB). Point clouds are read from a
PLY or mesh file without faces (trimesh; PLY normals ``nx ny nz`` are kept), from PCD
(open3d) and from XYZ text (``x y z`` or ``x y z nx ny nz`` per line). Samples are written as

- ``.npz``: arrays ``points`` (n, 3), ``normals`` (n, 3), ``face_index`` (n,), optionally
  ``classes`` (n,), and ``settings`` (a JSON string of the run's parameters);
- ``.ply``: binary little-endian vertices with ``x y z`` (double), ``nx ny nz`` (float),
  ``face_index`` (int) and optionally ``class`` (int); settings in a header comment;
- ``.xyz``: text, one ``x y z nx ny nz`` line per sample;
- ``.csv``: text with a header ``x,y,z,nx,ny,nz,face_index[,class]``;
- ``.pcd``: binary PCD with fields ``x y z normal_x normal_y normal_z`` (float, the PCD
  convention that Open3D's legacy reader needs), ``face_index`` and optionally ``class``
  (int); settings in a header comment;
- ``.vtp``: VTK XML PolyData of vertex cells with point data ``Normals``, ``face_index``
  and optionally ``class``; settings in an XML comment.

Every write goes to a temporary file in the target folder, renamed into place only when
complete, so a failed run never leaves a partial file.
"""

from __future__ import annotations

import base64
import json
import os
from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .exchange.atomic import atomic_write, check_destination
from .mesh.surface import Surface, make_surface
from .pointcloud import PointSurface, make_point_surface

__all__ = [
    "MESH_SUFFIXES",
    "VTK_SUFFIXES",
    "POINT_SUFFIXES",
    "load_point_surface",
    "save_mesh",
    "check_mesh_output_path",
    "SAMPLE_SUFFIXES",
    "SampleSet",
    "load_surface",
    "save_samples",
    "load_samples",
    "check_output_path",
    "bundled_mesh_path",
    "load_vertex_attribute",
    "load_vertex_density",
    "read_image",
    "save_arrays",
    "load_scatter_csv",
    "save_scatter_csv",
    "save_mesh",
    "check_suffix",
]

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb")
#: Read through PyVista (the ``viewer`` extra): legacy VTK and VTK XML PolyData.
VTK_SUFFIXES = (".vtk", ".vtp")
POINT_SUFFIXES = (".ply", ".pcd", ".xyz", ".obj", ".off")
SAMPLE_SUFFIXES = (".npz", ".ply", ".xyz", ".csv", ".pcd", ".vtp")


def bundled_mesh_path() -> Path:
    """Path of the bundled default mesh (Keenan Crane's "spot", CC0)."""
    return Path(__file__).parent / "data" / "spot.obj"


def _readable_file(path: Path, what: str) -> None:
    if not path.exists():
        raise FileNotFoundError(f"{what} not found: {path}")
    if not path.is_file():
        raise ValueError(f"{what} is not a file: {path}")
    if not os.access(path, os.R_OK):
        raise PermissionError(f"{what} is not readable: {path}")


def _vertex_normals(surface: Surface) -> tuple[np.ndarray, np.ndarray]:
    # the distinct vertex positions used by faces, with the area-weighted normals of all
    # the faces around them (copies of a vertex along a seam are merged)
    positions, slot = np.unique(surface.vertices[surface.faces.ravel()], axis=0, return_inverse=True)
    weighted = np.repeat(surface.face_normals * surface.face_areas[:, None], 3, axis=0)
    sums = np.zeros_like(positions)
    np.add.at(sums, slot.ravel(), weighted)
    return positions, sums


def _read_points(path: Path, suffix: str) -> tuple[np.ndarray, np.ndarray | None]:
    if suffix == ".xyz":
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
    try:
        import open3d as o3d
    except ImportError:
        raise ValueError(f"{path}: reading PCD files needs open3d (pip install 'surfwbn[open3d]')") from None
    cloud = o3d.io.read_point_cloud(str(path), remove_nan_points=False, remove_infinite_points=False)
    points = np.asarray(cloud.points, dtype=np.float64)
    return points, (np.asarray(cloud.normals, dtype=np.float64) if cloud.has_normals() else None)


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


def _load_vtk(path: Path, *, points: bool) -> Surface | PointSurface:
    # a .vtk or .vtp file through pyvista.read and the PolyData conversion of as_surface: its
    # polygons (triangulated) as a mesh, or its points (with point data Normals) as a cloud
    try:
        import pyvista
    except ImportError:
        raise ValueError(
            f"{path}: reading {path.suffix.lower()} files needs pyvista (pip install 'surfwbn[viewer]')"
        ) from None
    from .convert import as_surface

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
    import trimesh

    path = Path(path)
    _readable_file(path, "point cloud file")
    suffix = path.suffix.lower()
    if suffix in VTK_SUFFIXES:
        return _load_vtk(path, points=True)
    if suffix not in POINT_SUFFIXES + MESH_SUFFIXES:
        raise ValueError(
            f"{path}: unsupported point cloud format {suffix!r} "
            f"(expected one of {', '.join(sorted(set(POINT_SUFFIXES + MESH_SUFFIXES + VTK_SUFFIXES)))})"
        )
    normals = None
    if suffix in (".pcd", ".xyz"):
        points, normals = _read_points(path, suffix)
    else:
        loaded = _load_trimesh(path, trimesh)
        faces = getattr(loaded, "faces", None)
        if faces is not None and len(faces):
            try:
                points, normals = _vertex_normals(
                    make_surface(np.asarray(loaded.vertices), np.asarray(faces))
                )
            except ValueError as error:
                raise ValueError(f"{path}: {error}") from None
        else:
            points = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64)
            normals = ply_normals(loaded)
    if len(points) == 0:
        raise ValueError(f"{path}: the file has neither faces nor points")
    try:
        return make_point_surface(points, normals)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def _load_trimesh(path: Path, trimesh):
    try:
        loaded = trimesh.load(path, process=False)
        if isinstance(loaded, trimesh.Scene):
            clouds = [g for g in loaded.geometry.values() if isinstance(g, trimesh.PointCloud)]
            if clouds and len(clouds) == len(loaded.geometry):
                return trimesh.PointCloud(np.vstack([np.asarray(c.vertices) for c in clouds]))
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


def load_surface(path: str | os.PathLike, *, points: bool = False) -> Surface | PointSurface:
    """Read a triangle mesh, or a point cloud, into a surface.

    Parameters
    ----------
    path : str or path-like
        An OBJ, PLY, STL, OFF or GLB mesh (scenes are merged into one mesh), or a VTK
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
    import trimesh

    path = Path(path)
    _readable_file(path, "mesh file")
    suffix = path.suffix.lower()
    if suffix in VTK_SUFFIXES:
        return _load_vtk(path, points=points)
    if points or suffix in (".pcd", ".xyz"):
        return load_point_surface(path)
    if suffix not in MESH_SUFFIXES:
        raise ValueError(
            f"{path}: unsupported mesh format {suffix!r} (expected one of "
            f"{', '.join(MESH_SUFFIXES + VTK_SUFFIXES + ('.pcd', '.xyz'))})"
        )
    loaded = _load_trimesh(path, trimesh)
    faces = getattr(loaded, "faces", None)
    if faces is None or len(faces) == 0:
        if len(getattr(loaded, "vertices", ())) == 0:
            raise ValueError(f"{path}: the file has neither faces nor points")
        return load_point_surface(path)
    try:
        return make_surface(np.asarray(loaded.vertices), np.asarray(faces))
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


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
    _readable_file(path, "mesh file")
    if path.suffix.lower() != ".ply":
        raise ValueError(f"{path}: vertex attributes are read from PLY files only")
    columns, _ = _read_ply_vertices(path)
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


@dataclass(frozen=True)
class SampleSet:
    """Samples read back from a file.

    Attributes
    ----------
    points : (n, 3) float array
    normals : (n, 3) float array or None
    face_index : (n,) int array or None
    classes : (n,) int array or None
    settings : dict
        The parameters stored with the samples (empty for text formats).
    """

    points: np.ndarray
    normals: np.ndarray | None
    face_index: np.ndarray | None
    classes: np.ndarray | None
    settings: dict


def read_image(path: str | os.PathLike, *, what: str = "image") -> np.ndarray:
    """An image as RGB values in [0, 1], top row first.

    Parameters
    ----------
    path : str or path-like
        Any image matplotlib can read (PNG; JPEG with Pillow). Grayscale is repeated over
        the three channels; an alpha channel is composited onto white.
    what : str
        How errors name the file.

    Returns
    -------
    (rows, cols, 3) float array

    Raises
    ------
    FileNotFoundError, ValueError
        A missing or unreadable image.
    """
    import matplotlib.image

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what} not found: {path}")
    try:
        pixels = np.asarray(matplotlib.image.imread(path), dtype=np.float64)
    except Exception as error:  # matplotlib and Pillow raise many types
        raise ValueError(f"{path}: could not read an image ({type(error).__name__})") from None
    if pixels.ndim not in (2, 3) or min(pixels.shape[:2]) < 1:
        raise ValueError(f"{path}: not a 2D image (shape {pixels.shape})")
    if pixels.max() > 1:
        pixels = pixels / 255.0
    if pixels.ndim == 2:
        pixels = np.repeat(pixels[..., None], 3, axis=2)
    if pixels.shape[2] == 4:
        alpha = pixels[..., 3:]
        pixels = pixels[..., :3] * alpha + (1 - alpha)
    return np.clip(pixels[..., :3], 0.0, 1.0)


def check_output_path(path: str | os.PathLike) -> Path:
    """Check that samples can be written to ``path``, before any work is done.

    Raises
    ------
    ValueError
        If the extension is not a sample format.
    PermissionError, FileNotFoundError
        If the folder does not exist or is not writable.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SAMPLE_SUFFIXES:
        raise ValueError(
            f"unknown output extension {suffix or '(none)'!r} for {path} "
            f"(expected one of {', '.join(SAMPLE_SUFFIXES)})"
        )
    return check_destination(path)


def check_mesh_output_path(path: str | os.PathLike) -> Path:
    """Check that a mesh can be written to ``path`` (.ply, .obj, .off, .stl or .glb), before work starts.

    Raises
    ------
    ValueError, PermissionError, FileNotFoundError
        An unknown extension, a missing or unwritable folder, or a folder as the path.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".ply", ".obj", ".off", ".stl", ".glb"):
        raise ValueError(
            f"unknown mesh extension {suffix or '(none)'!r} for {path}"
            " (expected .ply, .obj, .off, .stl, .glb)"
        )
    return check_destination(path)


def _write_ply(handle, columns: Mapping[str, np.ndarray], comment: str) -> None:
    kinds = {np.dtype(np.float64): "double", np.dtype(np.float32): "float", np.dtype(np.int32): "int"}
    n = len(next(iter(columns.values())))
    header = ["ply", "format binary_little_endian 1.0", f"comment {comment}", f"element vertex {n}"]
    header += [f"property {kinds[array.dtype]} {name}" for name, array in columns.items()]
    header.append("end_header")
    handle.write(("\n".join(header) + "\n").encode("ascii"))
    record = np.dtype([(name, array.dtype.newbyteorder("<")) for name, array in columns.items()])
    table = np.empty(n, dtype=record)
    for name, array in columns.items():
        table[name] = array
    handle.write(table.tobytes())


def _write_pcd(
    handle, points: np.ndarray, normals: np.ndarray, faces: np.ndarray, classes, comment: str
) -> None:
    # binary PCD v0.7; float32 positions and normals, as PCL writes them and Open3D reads them
    columns = {a: points[:, i].astype(np.float32) for i, a in enumerate("xyz")}
    columns.update({f"normal_{a}": normals[:, i].astype(np.float32) for i, a in enumerate("xyz")})
    columns["face_index"] = faces
    if classes is not None:
        columns["class"] = np.asarray(classes, dtype=np.int32)
    header = [
        "# .PCD v0.7 - Point Cloud Data file format",
        f"# {comment}",
        "VERSION 0.7",
        "FIELDS " + " ".join(columns),
        "SIZE " + " ".join("4" for _ in columns),
        "TYPE " + " ".join("F" if array.dtype.kind == "f" else "I" for array in columns.values()),
        "COUNT " + " ".join("1" for _ in columns),
        f"WIDTH {len(points)}",
        "HEIGHT 1",
        "VIEWPOINT 0 0 0 1 0 0 0",
        f"POINTS {len(points)}",
        "DATA binary",
    ]
    handle.write(("\n".join(header) + "\n").encode("ascii"))
    record = np.dtype([(name, array.dtype.newbyteorder("<")) for name, array in columns.items()])
    table = np.empty(len(points), dtype=record)
    for name, array in columns.items():
        table[name] = array
    handle.write(table.tobytes())


_VTK_TYPES = {"f8": "Float64", "f4": "Float32", "i4": "Int32", "i8": "Int64"}


def _vtk_array(array: np.ndarray, name: str | None = None) -> str:
    # one inline binary DataArray: base64 of its byte count (UInt64) then the little-endian data
    array = np.ascontiguousarray(array, dtype=array.dtype.newbyteorder("<"))
    data = base64.b64encode(np.uint64(array.nbytes).tobytes() + array.tobytes()).decode("ascii")
    components = f' NumberOfComponents="{array.shape[1]}"' if array.ndim == 2 else ""
    label = f' Name="{name}"' if name else ""
    kind = _VTK_TYPES[f"{array.dtype.kind}{array.dtype.itemsize}"]
    return f'<DataArray type="{kind}"{label}{components} format="binary">{data}</DataArray>'


def _write_vtp(
    handle, points: np.ndarray, normals: np.ndarray, faces: np.ndarray, classes, comment: str
) -> None:
    # VTK XML PolyData, one vertex cell per sample; "--" may not appear in an XML comment, and
    # in JSON it can only be inside a string, where the escape reads back the same
    n = len(points)
    point_data = {"Normals": normals, "face_index": faces}
    if classes is not None:
        point_data["class"] = np.asarray(classes, dtype=np.int32)
    lines = [
        '<?xml version="1.0"?>',
        "<!-- " + comment.replace("--", "-\\u002d") + " -->",
        '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">',
        "<PolyData>",
        f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" '
        'NumberOfPolys="0">',
        '<PointData Normals="Normals">',
        *(_vtk_array(array, name) for name, array in point_data.items()),
        "</PointData>",
        "<Points>",
        _vtk_array(points),
        "</Points>",
        "<Verts>",
        _vtk_array(np.arange(n, dtype=np.int64), "connectivity"),
        _vtk_array(np.arange(1, n + 1, dtype=np.int64), "offsets"),
        "</Verts>",
        "</Piece>",
        "</PolyData>",
        "</VTKFile>",
    ]
    handle.write(("\n".join(lines) + "\n").encode("ascii"))


def save_samples(
    path: str | os.PathLike,
    points: np.ndarray,
    normals: np.ndarray,
    face_index: np.ndarray | None = None,
    *,
    classes: np.ndarray | None = None,
    settings: Mapping[str, object] | None = None,
) -> Path:
    """Write samples atomically in the format given by the extension.

    Parameters
    ----------
    path : str or path-like
        Target file: ``.npz``, ``.ply``, ``.xyz``, ``.csv``, ``.pcd`` or ``.vtp``.
    points : (n, 3) float array
    normals : (n, 3) float array
    face_index : (n,) int array, optional
        Face under each sample (omitted as -1 where not given).
    classes : (n,) int array, optional
        Class of each sample.
    settings : mapping, optional
        Parameters of the run, stored in ``.npz``, ``.ply``, ``.pcd`` and ``.vtp`` files.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    path = check_output_path(path)
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    normals = np.asarray(normals, dtype=np.float64)
    faces = np.full(n, -1, dtype=np.int32) if face_index is None else np.asarray(face_index, dtype=np.int32)
    settings_json = json.dumps(dict(settings or {}), sort_keys=True, default=str)
    suffix = path.suffix.lower()
    with atomic_write(path) as handle:
        if suffix == ".npz":
            arrays = dict(points=points, normals=normals, face_index=faces, settings=np.array(settings_json))
            if classes is not None:
                arrays["classes"] = np.asarray(classes, dtype=np.int32)
            np.savez(handle, **arrays)
        elif suffix == ".ply":
            columns = {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2]}
            columns.update({f"n{a}": normals[:, i].astype(np.float32) for i, a in enumerate("xyz")})
            columns["face_index"] = faces
            if classes is not None:
                columns["class"] = np.asarray(classes, dtype=np.int32)
            _write_ply(handle, columns, "surfwbn " + settings_json)
        elif suffix in (".pcd", ".vtp"):
            writer = _write_pcd if suffix == ".pcd" else _write_vtp
            writer(handle, points, normals, faces, classes, "surfwbn " + settings_json)
        elif suffix == ".xyz":
            np.savetxt(handle, np.column_stack([points, normals]), fmt="%.17g")
        else:  # .csv
            names = ["x", "y", "z", "nx", "ny", "nz", "face_index"]
            table = [points, normals, faces[:, None]]
            if classes is not None:
                names.append("class")
                table.append(np.asarray(classes)[:, None])
            fmt = ["%.17g"] * 6 + ["%d"] * (len(names) - 6)
            np.savetxt(
                handle, np.column_stack(table), fmt=fmt, delimiter=",", header=",".join(names), comments=""
            )
    return path


def _read_ply_vertices(path: Path) -> tuple[dict[str, np.ndarray], str]:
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


def _integer_classes(path: Path, values: np.ndarray | None) -> np.ndarray | None:
    """The class column as integers; a column with fractions or NaN is an error."""
    if values is None:
        return None
    values = np.asarray(values).ravel()
    if np.issubdtype(values.dtype, np.integer):
        return values.astype(np.int64)
    numbers = values.astype(np.float64)
    bad = ~np.isfinite(numbers) | (numbers != np.round(numbers))
    if bad.any():
        raise ValueError(f"{path}: the class column is not integer (e.g. {numbers[bad][0]!r})")
    return numbers.astype(np.int64)


def _read_text_samples(path: Path, suffix: str) -> SampleSet:
    """``.xyz`` (``x y [z [nx ny nz]]`` by position) or ``.csv`` (columns by header name)."""
    names: list[str] = []
    if suffix == ".csv":
        with open(path) as handle:
            first = handle.readline()
        fields = [field.strip().lower() for field in first.split(",")]
        if fields and not all(_is_number(field) for field in fields):
            names = fields
    table = np.loadtxt(path, delimiter="," if suffix == ".csv" else None, skiprows=1 if names else 0, ndmin=2)
    if names:
        if len(names) != table.shape[1]:
            raise ValueError(f"the header names {len(names)} columns, the rows have {table.shape[1]}")
        missing = [axis for axis in ("x", "y") if axis not in names]
        if missing:
            raise ValueError(f"no {' and '.join(missing)} column in the header ({first.strip()})")
        column = lambda name: table[:, names.index(name)] if name in names else None  # noqa: E731
        z = column("z") if "z" in names else np.zeros(len(table))
        points = np.column_stack([column("x"), column("y"), z])
        normals = np.column_stack([column(a) for a in ("nx", "ny", "nz")]) if "nx" in names else None
        face_index = column("face_index")
        classes = column("class") if "class" in names else column("classes")
    else:
        if table.shape[1] not in (2, 3, 6, 7, 8):
            raise ValueError(
                f"expected 2 (x y), 3 (x y z), 6 (and nx ny nz), 7 (and face_index) or 8 (and class) "
                f"columns, got {table.shape[1]}"
            )
        points = table[:, :3] if table.shape[1] >= 3 else np.column_stack([table, np.zeros(len(table))])
        normals = table[:, 3:6] if table.shape[1] >= 6 else None
        face_index = table[:, 6] if table.shape[1] >= 7 else None
        classes = table[:, 7] if table.shape[1] >= 8 else None
    face_index = None if face_index is None else face_index.astype(np.int64)
    return SampleSet(points, normals, face_index, _integer_classes(path, classes), {})


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _stored_settings(path: Path, start: str, end: str) -> dict:
    # the settings save_samples wrote into a PCD or VTP header comment, {} if none
    with open(path, "rb") as handle:
        head = handle.read(65536).decode("ascii", errors="replace")
    for line in head.splitlines():
        if line.startswith(start) and line.rstrip().endswith(end):
            return json.loads(line.rstrip()[len(start) : len(line.rstrip()) - len(end)])
    return {}


def _read_library_samples(path: Path, suffix: str) -> SampleSet:
    """``.pcd`` through Open3D's tensor reader, ``.vtp`` through PyVista (VTK)."""
    if suffix == ".pcd":
        try:
            import open3d as o3d
        except ImportError:
            raise ValueError("reading .pcd samples needs open3d (pip install 'surfwbn[open3d]')") from None
        cloud = o3d.t.io.read_point_cloud(str(path))
        if "positions" not in cloud.point:
            raise ValueError("no points in the file")
        columns = {name: cloud.point[name].numpy() for name in cloud.point}
        points, normals = columns["positions"], columns.get("normals")
        settings = _stored_settings(path, "# surfwbn ", "")
    else:
        try:
            import pyvista
        except ImportError:
            raise ValueError("reading .vtp samples needs pyvista (pip install 'surfwbn[viewer]')") from None
        data = pyvista.read(path)
        columns = {name: np.asarray(data.point_data[name]) for name in data.point_data}
        points, normals = np.asarray(data.points), columns.get("Normals")
        settings = _stored_settings(path, "<!-- surfwbn ", " -->")
    face_index = columns.get("face_index")
    return SampleSet(
        np.asarray(points, dtype=np.float64),
        None if normals is None else np.asarray(normals, dtype=np.float64),
        None if face_index is None else np.asarray(face_index).ravel().astype(np.int64),
        _integer_classes(path, columns.get("class")),
        settings,
    )


def load_samples(path: str | os.PathLike) -> SampleSet:
    """Read samples written by :func:`save_samples` (or any point file in those formats).

    Other programs' files work too: a PLY with only ``x y z`` vertices (normals and faces
    are then None), a ``.xyz`` of 2 (x y, z = 0), 3 or 6 columns, a ``.csv`` whose header
    names its columns (``x``, ``y``, optional ``z``, ``nx ny nz``, ``face_index``,
    ``class``) or that has none (columns by position, as ``.xyz``), a ``.pcd`` (read by
    Open3D) or ``.vtp`` (read by PyVista) with point attributes ``normals``/``Normals``,
    ``face_index`` and ``class`` where present.

    Parameters
    ----------
    path : str or path-like
        ``.npz``, ``.ply``, ``.xyz``, ``.csv``, ``.pcd`` or ``.vtp``.

    Raises
    ------
    ValueError
        If the file cannot be parsed, or its class column is not integer.

    Returns
    -------
    SampleSet
    """
    path = Path(path)
    _readable_file(path, "sample file")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                get = lambda key: np.asarray(data[key]) if key in data.files else None  # noqa: E731
                settings = json.loads(str(data["settings"])) if "settings" in data.files else {}
                if get("points") is None:
                    raise ValueError(f"no 'points' array (it has: {', '.join(data.files) or 'none'})")
                classes = _integer_classes(path, get("classes"))
                return SampleSet(get("points"), get("normals"), get("face_index"), classes, settings)
        if suffix in (".xyz", ".csv"):
            return _read_text_samples(path, suffix)
        if suffix in (".pcd", ".vtp"):
            return _read_library_samples(path, suffix)
        if suffix == ".ply":
            try:
                columns, comment = _read_ply_vertices(path)
            except Exception as error:  # trimesh raises many types for malformed files
                raise ValueError(f"{type(error).__name__}: {error}") from None
            if "x" not in columns:
                return SampleSet(columns["points"], None, None, None, {})
            points = np.column_stack([columns[a] for a in "xyz"]).astype(np.float64)
            normals = (
                np.column_stack([columns[f"n{a}"] for a in "xyz"]).astype(np.float64)
                if "nx" in columns
                else None
            )
            settings = {}
            if "surfwbn " in comment:
                settings = json.loads(comment.split("surfwbn ", 1)[1])
            classes = _integer_classes(path, columns.get("class"))
            return SampleSet(points, normals, columns.get("face_index"), classes, settings)
    except (OSError, ValueError, KeyError) as error:
        raise ValueError(f"{path}: could not read samples ({error})") from None
    raise ValueError(
        f"{path}: unsupported sample format {suffix!r} (expected one of {', '.join(SAMPLE_SUFFIXES)})"
    )


def check_suffix(path: str | os.PathLike, suffixes: tuple[str, ...], what: str) -> Path:
    """Check that ``path`` can be written and has one of ``suffixes``, before any work.

    Raises
    ------
    ValueError
        A wrong extension, or a folder as the path.
    FileNotFoundError, PermissionError
        A missing or read-only folder.
    """
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise ValueError(
            f"{what} {path} must end in {' or '.join(suffixes)}, not {path.suffix.lower() or '(none)'!r}"
        )
    return check_destination(path, what)


def save_arrays(
    path: str | os.PathLike, arrays: Mapping[str, np.ndarray], settings: Mapping[str, object] | None = None
) -> Path:
    """Write named arrays and the run's settings (as JSON) to an ``.npz`` file, atomically.

    Parameters
    ----------
    path : str or path-like
        Target ``.npz`` file.
    arrays : mapping of str to array
        Plain numeric or string arrays (no objects).
    settings : mapping, optional
        Stored as the array ``settings``, a JSON string.

    Returns
    -------
    pathlib.Path
    """
    path = check_suffix(path, (".npz",), "array file")
    content = {name: np.asarray(value) for name, value in arrays.items()}
    content["settings"] = np.array(json.dumps(dict(settings or {}), sort_keys=True, default=str))
    with atomic_write(path) as handle:
        np.savez(handle, **content)
    return path


def load_scatter_csv(
    path: str | os.PathLike, label_column: str, x_column: str = "x", y_column: str = "y"
) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """A labelled 2D scatter from a CSV file with a header row.

    Parameters
    ----------
    path : str or path-like
    label_column : str
        The column holding each point's class (any text: names or numbers).
    x_column, y_column : str
        The coordinate columns.

    Returns
    -------
    points : (m, 2) float array
    labels : (m,) int array
        Class index of each point, 0..k-1, in the order of ``names``.
    names : tuple of str
        The class labels, sorted (numerically if they are all numbers).

    Raises
    ------
    FileNotFoundError, PermissionError
        A missing or unreadable file.
    ValueError
        A file that is not a CSV with a header, a missing column (the message lists the
        columns there are), a coordinate that is not a finite number, no rows.
    """
    import csv

    path = Path(path)
    _readable_file(path, "CSV file")
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except (UnicodeDecodeError, csv.Error) as error:
        raise ValueError(f"{path}: could not read a CSV file ({type(error).__name__})") from None
    if not rows:
        raise ValueError(f"{path}: the file is empty")
    header = [name.strip() for name in rows[0]]
    for column in (x_column, y_column, label_column):
        if column not in header:
            raise ValueError(f"{path}: no column {column!r} (it has: {', '.join(header) or 'none'})")
    body = [row for row in rows[1:] if any(cell.strip() for cell in row)]
    if not body:
        raise ValueError(f"{path}: no data rows")
    if any(len(row) != len(header) for row in body):
        line = next(i for i, row in enumerate(body) if len(row) != len(header))
        raise ValueError(f"{path}: row {line + 2} has {len(body[line])} fields, the header {len(header)}")
    table = np.array(body, dtype=object)
    try:
        points = table[:, [header.index(x_column), header.index(y_column)]].astype(np.float64)
    except ValueError:
        raise ValueError(f"{path}: columns {x_column!r} and {y_column!r} must hold numbers") from None
    if not np.all(np.isfinite(points)):
        raise ValueError(f"{path}: columns {x_column!r} and {y_column!r} hold NaN or infinite values")
    text = np.array([cell.strip() for cell in table[:, header.index(label_column)]])
    names = sorted(set(text.tolist()))
    try:
        names = sorted(names, key=float)
    except ValueError:
        pass
    lookup = {name: index for index, name in enumerate(names)}
    labels = np.array([lookup[t] for t in text], dtype=np.int64)
    return points, labels, tuple(names)


def save_scatter_csv(
    path: str | os.PathLike,
    points: np.ndarray,
    labels: np.ndarray,
    names: tuple[str, ...],
    *,
    header: tuple[str, str, str] = ("x", "y", "label"),
) -> Path:
    """Write a labelled 2D scatter as CSV (``x,y,label`` with the class names), atomically."""
    path = check_suffix(path, (".csv",), "CSV file")
    lines = [",".join(header)]
    lines += [f"{x:.17g},{y:.17g},{names[c]}" for (x, y), c in zip(np.asarray(points), labels, strict=True)]
    with atomic_write(path) as handle:
        handle.write(("\n".join(lines) + "\n").encode("utf-8"))
    return path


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
