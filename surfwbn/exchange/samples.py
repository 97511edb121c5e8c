"""Samples in files: written in the format of the extension, read back with their classes and settings.

- ``.npz``: arrays ``points`` (n, 3), ``normals`` (n, 3), ``face_index`` (n,), optionally
  ``classes`` (n,) and ``colors`` (n, 3) uint8, and ``settings`` (a JSON string of the
  run's parameters);
- ``.ply``: binary little-endian vertices with ``x y z`` (double), ``nx ny nz`` (float),
  ``face_index`` (int) and optionally ``red green blue`` (uchar) and ``class`` (int);
  settings in a header comment;
- ``.xyz``: text, one ``x y z nx ny nz`` line per sample;
- ``.csv``: text with a header ``x,y,z,nx,ny,nz,face_index[,red,green,blue][,class]``;
- ``.pcd``: binary PCD with fields ``x y z normal_x normal_y normal_z`` (float, the PCD
  convention that Open3D's legacy reader needs), ``face_index``, optionally ``rgb`` (PCL's
  packed colour) and ``class`` (int); settings in a header comment;
- ``.vtp``: VTK XML PolyData of vertex cells with point data ``Normals``, ``face_index``
  and optionally ``RGB`` (uint8) and ``class``; the active scalars (what PyVista colours
  by) are ``class`` with several classes, else ``RGB``; settings in an XML comment.

Colours are written where the samples have them: the mesh's colours at the samples, or
else, with several classes, the class colours of the pictures
(:data:`~surfwbn.render.palette.CLASS_COLOURS`), so that the readers that know no
``class`` property (Open3D's legacy reader, VTK's PLY reader, trimesh's colours) still
show the classes. The class itself is always in its own property: where the samples have
the mesh's colours, the colours are the mesh's and the ``class`` property alone tells the
classes.

``.npy`` files are read too (not written): an (n, 2), (n, 3) or (n, 6) array of points (and
normals), as :func:`numpy.save` writes it.

Each format is one reader and one writer in :data:`SAMPLE_READERS` and
:data:`SAMPLE_WRITERS`, by extension. Every write goes to a temporary file in the target
folder, renamed into place only when complete, so a failed run never leaves a partial file.
"""

from __future__ import annotations

import base64
import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from ..render.palette import class_colours
from ._readers import read_ply_vertices
from .atomic import atomic_write, check_destination
from .paths import check_suffix, readable_file

__all__ = [
    "SAMPLE_SUFFIXES",
    "SAMPLE_READERS",
    "SAMPLE_WRITERS",
    "SampleSet",
    "load_samples",
    "save_samples",
    "sample_path",
    "check_output_path",
    "save_arrays",
]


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
    colors : (n, 3) uint8 array or None
        RGB colours where the file holds them.
    """

    points: np.ndarray
    normals: np.ndarray | None
    face_index: np.ndarray | None
    classes: np.ndarray | None
    settings: dict
    colors: np.ndarray | None = None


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
    colors = None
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
        if {"red", "green", "blue"} <= set(names):
            colors = _rgb8(path, np.column_stack([column(c) for c in ("red", "green", "blue")]))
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
    return SampleSet(points, normals, face_index, _integer_classes(path, classes), {}, colors)


def _rgb8(path: Path, values: np.ndarray | None) -> np.ndarray | None:
    """Colour columns as (n, 3) uint8: 8-bit integers, or floats in [0, 1] (Open3D's)."""
    if values is None:
        return None
    values = np.asarray(values)
    if values.ndim != 2 or values.shape[1] < 3:
        raise ValueError(f"{path}: colours must have 3 columns, got shape {values.shape}")
    values = values[:, :3]
    if values.dtype.kind == "f":
        if not np.isfinite(values).all():
            raise ValueError(f"{path}: the colour columns hold NaN or infinite values")
        if values.max(initial=0) <= 1:
            values = np.round(values * 255)
    return np.clip(values, 0, 255).astype(np.uint8)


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
        colors = columns.get("colors")
        settings = _stored_settings(path, "# surfwbn ", "")
    else:
        try:
            import pyvista
        except ImportError:
            raise ValueError("reading .vtp samples needs pyvista (pip install 'surfwbn[viewer]')") from None
        data = pyvista.read(path)
        columns = {name: np.asarray(data.point_data[name]) for name in data.point_data}
        points, normals = np.asarray(data.points), columns.get("Normals")
        colors = columns.get("RGB", columns.get("RGBA"))
        settings = _stored_settings(path, "<!-- surfwbn ", " -->")
    face_index = columns.get("face_index")
    return SampleSet(
        np.asarray(points, dtype=np.float64),
        None if normals is None else np.asarray(normals, dtype=np.float64),
        None if face_index is None else np.asarray(face_index).ravel().astype(np.int64),
        _integer_classes(path, columns.get("class")),
        settings,
        _rgb8(path, colors),
    )


def _read_npz(path: Path) -> SampleSet:
    with np.load(path, allow_pickle=False) as data:
        get = lambda key: np.asarray(data[key]) if key in data.files else None  # noqa: E731
        settings = json.loads(str(data["settings"])) if "settings" in data.files else {}
        if get("points") is None:
            raise ValueError(f"no 'points' array (it has: {', '.join(data.files) or 'none'})")
        classes = _integer_classes(path, get("classes"))
        colors = _rgb8(path, get("colors"))
        return SampleSet(get("points"), get("normals"), get("face_index"), classes, settings, colors)


def _read_npy(path: Path) -> SampleSet:
    try:
        table = np.load(path, allow_pickle=False)
    except ValueError as error:
        raise ValueError(f"not a numeric .npy array ({error})") from None
    if table.dtype.kind not in "iuf" or table.ndim != 2 or table.shape[1] not in (2, 3, 6):
        raise ValueError(
            f"a .npy of samples holds an (n, 2), (n, 3) or (n, 6) array of numbers "
            f"(points, and normals), got {table.dtype} {table.shape}"
        )
    table = table.astype(np.float64)
    points = table[:, :3] if table.shape[1] >= 3 else np.column_stack([table, np.zeros(len(table))])
    normals = table[:, 3:6] if table.shape[1] == 6 else None
    return SampleSet(points, normals, None, None, {})


def _read_ply(path: Path) -> SampleSet:
    try:
        columns, comment = read_ply_vertices(path)
    except Exception as error:  # trimesh raises many types for malformed files
        raise ValueError(f"{type(error).__name__}: {error}") from None
    if "x" not in columns:
        return SampleSet(columns["points"], None, None, None, {})
    points = np.column_stack([columns[a] for a in "xyz"]).astype(np.float64)
    normals = (
        np.column_stack([columns[f"n{a}"] for a in "xyz"]).astype(np.float64) if "nx" in columns else None
    )
    settings = {}
    if "surfwbn " in comment:
        settings = json.loads(comment.split("surfwbn ", 1)[1])
    classes = _integer_classes(path, columns.get("class"))
    colors = None
    if {"red", "green", "blue"} <= set(columns):
        colors = _rgb8(path, np.column_stack([columns[c] for c in ("red", "green", "blue")]))
    return SampleSet(points, normals, columns.get("face_index"), classes, settings, colors)


#: The reader of each sample format, by extension: ``reader(path) -> SampleSet``.
SAMPLE_READERS: dict[str, Callable[[Path], SampleSet]] = {
    ".npz": _read_npz,
    ".ply": _read_ply,
    ".xyz": partial(_read_text_samples, suffix=".xyz"),
    ".csv": partial(_read_text_samples, suffix=".csv"),
    ".pcd": partial(_read_library_samples, suffix=".pcd"),
    ".vtp": partial(_read_library_samples, suffix=".vtp"),
    ".npy": _read_npy,
}


def load_samples(path: str | os.PathLike) -> SampleSet:
    """Read samples written by :func:`save_samples` (or any point file in those formats).

    Other programs' files work too: a PLY with only ``x y z`` vertices (normals and faces
    are then None), a ``.xyz`` of 2 (x y, z = 0), 3 or 6 columns, a ``.csv`` whose header
    names its columns (``x``, ``y``, optional ``z``, ``nx ny nz``, ``face_index``,
    ``class``) or that has none (columns by position, as ``.xyz``), a ``.pcd`` (read by
    Open3D) or ``.vtp`` (read by PyVista) with point attributes ``normals``/``Normals``,
    ``face_index``, colours and ``class`` where present, a ``.npy`` of an (n, 2), (n, 3)
    or (n, 6) array.

    Parameters
    ----------
    path : str or path-like
        ``.npz``, ``.ply``, ``.xyz``, ``.csv``, ``.pcd``, ``.vtp`` or ``.npy``.

    Raises
    ------
    ValueError
        If the file cannot be parsed, or its class column is not integer.

    Returns
    -------
    SampleSet
    """
    path = Path(path)
    readable_file(path, "sample file")
    suffix = path.suffix.lower()
    reader = SAMPLE_READERS.get(suffix)
    if reader is None:
        raise ValueError(
            f"{path}: unsupported sample format {suffix!r} (expected one of {', '.join(SAMPLE_READERS)})"
        )
    try:
        return reader(path)
    except (OSError, ValueError, KeyError) as error:
        raise ValueError(f"{path}: could not read samples ({error})") from None


def _write_ply(handle, columns: Mapping[str, np.ndarray], comment: str) -> None:
    kinds = {
        np.dtype(np.float64): "double",
        np.dtype(np.float32): "float",
        np.dtype(np.int32): "int",
        np.dtype(np.uint8): "uchar",
    }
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
    handle, points: np.ndarray, normals: np.ndarray, faces: np.ndarray, classes, comment: str, colors=None
) -> None:
    # binary PCD v0.7; float32 positions and normals, as PCL writes them and Open3D reads them;
    # colours as PCL's rgb, the bytes 0x00RRGGBB of a little-endian float
    columns = {a: points[:, i].astype(np.float32) for i, a in enumerate("xyz")}
    columns.update({f"normal_{a}": normals[:, i].astype(np.float32) for i, a in enumerate("xyz")})
    columns["face_index"] = faces
    if colors is not None:
        rgb = colors.astype(np.uint32)
        packed = (rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]
        columns["rgb"] = packed.astype("<u4").view("<f4")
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


_VTK_TYPES = {"f8": "Float64", "f4": "Float32", "i4": "Int32", "i8": "Int64", "u1": "UInt8"}


def _vtk_array(array: np.ndarray, name: str | None = None) -> str:
    # one inline binary DataArray: base64 of its byte count (UInt64) then the little-endian data
    array = np.ascontiguousarray(array, dtype=array.dtype.newbyteorder("<"))
    data = base64.b64encode(np.uint64(array.nbytes).tobytes() + array.tobytes()).decode("ascii")
    components = f' NumberOfComponents="{array.shape[1]}"' if array.ndim == 2 else ""
    label = f' Name="{name}"' if name else ""
    kind = _VTK_TYPES[f"{array.dtype.kind}{array.dtype.itemsize}"]
    return f'<DataArray type="{kind}"{label}{components} format="binary">{data}</DataArray>'


def _write_vtp(
    handle,
    points: np.ndarray,
    normals: np.ndarray,
    faces: np.ndarray,
    classes,
    comment: str,
    colors=None,
    active: str | None = None,
) -> None:
    # VTK XML PolyData, one vertex cell per sample; "--" may not appear in an XML comment, and
    # in JSON it can only be inside a string, where the escape reads back the same
    n = len(points)
    point_data = {"Normals": normals, "face_index": faces}
    if colors is not None:
        point_data["RGB"] = colors
    if classes is not None:
        point_data["class"] = np.asarray(classes, dtype=np.int32)
    scalars = f' Scalars="{active}"' if active in point_data else ""
    lines = [
        '<?xml version="1.0"?>',
        "<!-- " + comment.replace("--", "-\\u002d") + " -->",
        '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" header_type="UInt64">',
        "<PolyData>",
        f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" '
        'NumberOfPolys="0">',
        f'<PointData Normals="Normals"{scalars}>',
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


def _save_npz(handle, points, normals, faces, classes, settings_json: str, colors=None) -> None:
    arrays = dict(points=points, normals=normals, face_index=faces, settings=np.array(settings_json))
    if classes is not None:
        arrays["classes"] = np.asarray(classes, dtype=np.int32)
    if colors is not None:
        arrays["colors"] = colors
    np.savez(handle, **arrays)


def _save_ply(handle, points, normals, faces, classes, settings_json: str, colors=None) -> None:
    columns = {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2]}
    columns.update({f"n{a}": normals[:, i].astype(np.float32) for i, a in enumerate("xyz")})
    columns["face_index"] = faces
    if colors is not None:
        columns.update({name: colors[:, i] for i, name in enumerate(("red", "green", "blue"))})
    if classes is not None:
        columns["class"] = np.asarray(classes, dtype=np.int32)
    _write_ply(handle, columns, "surfwbn " + settings_json)


def _save_xyz(handle, points, normals, faces, classes, settings_json: str, colors=None) -> None:
    np.savetxt(handle, np.column_stack([points, normals]), fmt="%.17g")


def _save_csv(handle, points, normals, faces, classes, settings_json: str, colors=None) -> None:
    names = ["x", "y", "z", "nx", "ny", "nz", "face_index"]
    table = [points, normals, faces[:, None]]
    if colors is not None:
        names += ["red", "green", "blue"]
        table.append(colors)
    if classes is not None:
        names.append("class")
        table.append(np.asarray(classes)[:, None])
    fmt = ["%.17g"] * 6 + ["%d"] * (len(names) - 6)
    np.savetxt(handle, np.column_stack(table), fmt=fmt, delimiter=",", header=",".join(names), comments="")


def _save_pcd(handle, points, normals, faces, classes, settings_json: str, colors=None) -> None:
    _write_pcd(handle, points, normals, faces, classes, "surfwbn " + settings_json, colors)


def _save_vtp(handle, points, normals, faces, classes, settings_json: str, colors=None) -> None:
    # the class is what PyVista shows by default, else the colours
    active = "RGB" if classes is None else "class"
    _write_vtp(handle, points, normals, faces, classes, "surfwbn " + settings_json, colors, active)


#: The writer of each sample format, by extension: ``writer(handle, points, normals,
#: face_index, classes, settings_json, colors)`` onto an open binary file (``colors``: (n, 3)
#: uint8 or None).
SAMPLE_WRITERS: dict[str, Callable[..., None]] = {
    ".npz": _save_npz,
    ".ply": _save_ply,
    ".xyz": _save_xyz,
    ".csv": _save_csv,
    ".pcd": _save_pcd,
    ".vtp": _save_vtp,
}

#: The sample formats, in the order the messages list them.
SAMPLE_SUFFIXES = tuple(SAMPLE_WRITERS)


def save_samples(
    path: str | os.PathLike,
    points: np.ndarray,
    normals: np.ndarray,
    face_index: np.ndarray | None = None,
    *,
    classes: np.ndarray | None = None,
    settings: Mapping[str, object] | None = None,
    colors: np.ndarray | None = None,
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
    colors : (n, 3) array, optional
        The samples' own colours (the mesh's at the samples), RGB as floats in [0, 1] or
        8-bit integers; without them, the class colours are written where there are
        classes. Not written to ``.xyz``.

    Returns
    -------
    pathlib.Path
        The written file.

    Raises
    ------
    ValueError
        An unknown extension, or colours of another shape than (n, 3).
    """
    path = check_output_path(path)
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    normals = np.asarray(normals, dtype=np.float64)
    faces = np.full(n, -1, dtype=np.int32) if face_index is None else np.asarray(face_index, dtype=np.int32)
    if colors is not None:
        colors = np.asarray(colors)
        if colors.shape != (n, 3):
            raise ValueError(f"colors must have shape ({n}, 3), got {colors.shape}")
        colors = _rgb8(path, colors)
    elif classes is not None:
        colors = class_colours(classes)
    settings_json = json.dumps(dict(settings or {}), sort_keys=True, default=str)
    with atomic_write(path) as handle:
        SAMPLE_WRITERS[path.suffix.lower()](handle, points, normals, faces, classes, settings_json, colors)
    return path


def sample_path(path: str | os.PathLike) -> Path:
    """``path`` as a :class:`~pathlib.Path`, checked to end in a sample format's extension.

    Raises
    ------
    ValueError
        If the extension is not one of :data:`SAMPLE_SUFFIXES`.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SAMPLE_SUFFIXES:
        raise ValueError(
            f"unknown output extension {suffix or '(none)'!r} for {path} "
            f"(expected one of {', '.join(SAMPLE_SUFFIXES)})"
        )
    return path


def check_output_path(path: str | os.PathLike) -> Path:
    """Check that samples can be written to ``path``, before any work is done.

    Raises
    ------
    ValueError
        If the extension is not a sample format (:func:`sample_path`).
    PermissionError, FileNotFoundError
        If the folder does not exist or is not writable.
    """
    return check_destination(sample_path(path))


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
