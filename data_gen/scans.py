"""Noisy scans of a mesh with ground truth: noise, outliers, uneven density, holes.

A scan is a point cloud drawn from a triangle mesh the way a real scanner's output is
imperfect:

- **density**: points are drawn by area, ``density_ratio`` times more densely on one half
  of the mesh (the side of the plane through its area centroid, normal to its longest
  principal axis, that the axis points to: :func:`dense_faces`); ``density="subsample"``
  draws a uniform scan and keeps a random ``1 / density_ratio`` of the sparse half's points
  (the same law, drawn the way a user thins a scan), ``density="gradient"`` lets the
  density grow smoothly, exponentially along that axis, from 1 to ``density_ratio``;
- **holes**: ``holes`` discs of radius ``hole_radius`` (relative to the bounding-box
  diagonal) around random surface points are left empty;
- **noise**: every surface point is moved by isotropic Gaussian noise whose standard
  deviation per axis is ``noise`` times the bounding-box diagonal (so the distance to the
  surface has that RMS);
- **outliers**: a fraction ``outliers`` of the points is spread uniformly over the
  bounding box grown by 10 % on each side.

:func:`data_gen.range_scans.make_range_scan` scans the way a range scanner does instead: a
regular grid of rays from each of several views, the first surface each ray meets (none at
grazing angles), the views registered with a small rigid error and merged, so the grids
overlap.

The scan is written as a binary PLY with ``x y z`` (double), an ``outlier`` flag (uchar)
and, with ``normals=True``, the true normals of the faces the points came from
(``nx ny nz``, float); the ground-truth mesh is written beside it as ``<stem>_truth.ply``.
The parameters are stored in a header comment. Same seed, byte-identical files.

Example::

    python -m data_gen.scans bunny.obj -n 40000 --noise 0.005 --outliers 0.01 \\
        --density-ratio 10 --holes 2 -o scan.ply --seed 0
    python -m data_gen.scans bunny.obj --views 8 --pitch 0.005 --misregistration 0.001 -o range.ply
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "Scan",
    "make_scan",
    "dense_faces",
    "write_scan",
    "write_mesh",
    "read_scan",
    "truth_path",
    "noise_level",
    "checked_fraction",
    "face_geometry",
    "main",
]


@dataclass(frozen=True)
class Scan:
    """A synthetic scan of a mesh.

    Attributes
    ----------
    points : (n, 3) float array
        Scan points, surface points first, then outliers.
    normals : (n, 3) float array
        True normal of the face each surface point was drawn from (outliers: random).
    outlier : (n,) bool array
        Which points are outliers.
    face_index : (n,) int array
        Face each surface point was drawn from (-1 for outliers).
    diagonal : float
        Bounding-box diagonal of the mesh.
    settings : dict
        The parameters the scan was made with.
    """

    points: np.ndarray
    normals: np.ndarray
    outlier: np.ndarray
    face_index: np.ndarray
    diagonal: float
    settings: dict


def checked_fraction(value: float, name: str, upper: float = 1.0) -> float:
    """``value`` as a float, checked to lie in [0, ``upper``); the error names it ``name``."""
    value = float(value)
    if not (np.isfinite(value) and 0 <= value < upper):
        raise ValueError(f"{name} must lie in [0, {upper}), got {value!r}")
    return value


_DENSITIES = ("step", "subsample", "gradient")


def face_geometry(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each face's corners (n_f, 3, 3), twice its area (n_f,) and unit normal (n_f, 3).

    Raises
    ------
    ValueError
        A mesh of zero area.
    """
    corners = vertices[faces]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    double_area = np.linalg.norm(cross, axis=1)
    if double_area.sum() <= 0:
        raise ValueError("the mesh has zero area")
    return corners, double_area, cross / np.maximum(double_area, np.finfo(float).tiny)[:, None]


def _density_axis(corners: np.ndarray, double_area: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # each face's position along the mesh's longest principal axis through its area centroid
    # (the axis pointing to its largest component's positive side), and the axis
    centroids = corners.mean(axis=1)
    weights = double_area / double_area.sum()
    centre = weights @ centroids
    covariance = ((centroids - centre) * weights[:, None]).T @ (centroids - centre)
    axis = np.linalg.eigh(covariance)[1][:, -1]
    axis *= np.sign(axis[np.argmax(np.abs(axis))])
    return (centroids - centre) @ axis, axis


def dense_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The faces of the dense half of an uneven scan: beyond the area centroid along the
    longest principal axis.

    Parameters
    ----------
    vertices : (n_v, 3) float array
    faces : (n_f, 3) int array

    Returns
    -------
    (n_f,) bool array
        The faces :func:`make_scan` draws ``density_ratio`` times more densely; a surface
        point lies on the dense half when its face does.
    """
    corners = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    double_area = np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    return _density_axis(corners, double_area)[0] > 0


def _face_weights(
    corners: np.ndarray, double_area: np.ndarray, density_ratio: float, density: str
) -> tuple[np.ndarray, np.ndarray | None]:
    # the probability of drawing each face, and for a subsample the faces whose points are
    # all kept (None otherwise)
    along, _ = _density_axis(corners, double_area)
    dense = along > 0
    if density == "gradient":
        span = max(float(np.ptp(along)), np.finfo(float).tiny)
        factor = np.exp(np.log(density_ratio) * (along - along.min()) / span)
    elif density == "step":
        factor = np.where(dense, density_ratio, 1.0)
    else:
        factor = np.ones(len(along))
    weight = double_area * factor
    return weight / weight.sum(), (dense if density == "subsample" else None)


def make_scan(
    vertices: np.ndarray,
    faces: np.ndarray,
    n: int,
    *,
    noise: float = 0.0,
    outliers: float = 0.0,
    density_ratio: float = 1.0,
    density: str = "step",
    holes: int = 0,
    hole_radius: float = 0.05,
    seed: int | np.random.Generator | None = None,
) -> Scan:
    """Draw a noisy, uneven scan of ``n`` points from a triangle mesh.

    Parameters
    ----------
    vertices : (n_v, 3) float array
    faces : (n_f, 3) int array
    n : int
        Points in the scan, outliers included.
    noise : float
        Standard deviation of the Gaussian noise per axis, relative to the bounding-box
        diagonal.
    outliers : float
        Fraction of the points that are outliers, in [0, 1).
    density_ratio : float
        Density on the dense half over that on the other half (>= 1; 1: uniform).
    density : {"step", "subsample", "gradient"}
        How the density varies (:func:`dense_faces` gives the dense half): a step between
        the halves, drawn by area; the same step made by drawing uniformly and keeping a
        random ``1 / density_ratio`` of the sparse half's points; or a smooth ramp, the
        density growing exponentially along the axis from 1 at one end of the mesh to
        ``density_ratio`` at the other.
    holes : int
        Number of holes.
    hole_radius : float
        Radius of each hole, relative to the bounding-box diagonal.
    seed : None, int or numpy.random.Generator

    Returns
    -------
    Scan

    Examples
    --------
    >>> v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    >>> scan = make_scan(v, np.array([[0, 1, 2], [0, 2, 3]]), 1000, outliers=0.1, seed=0)
    >>> scan.points.shape, int(scan.outlier.sum())
    ((1000, 3), 100)
    """
    rng = np.random.default_rng(seed)
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n <= 0:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    noise = checked_fraction(noise, "noise")
    outliers = checked_fraction(outliers, "outliers")
    hole_radius = checked_fraction(hole_radius, "hole_radius")
    if not (np.isfinite(density_ratio) and density_ratio >= 1):
        raise ValueError(f"density_ratio must be at least 1, got {density_ratio!r}")
    if isinstance(holes, bool) or not isinstance(holes, (int, np.integer)) or holes < 0:
        raise ValueError(f"holes must be a non-negative integer, got {holes!r}")
    if density not in _DENSITIES:
        raise ValueError(f"density must be one of {', '.join(_DENSITIES)}, got {density!r}")
    corners, double_area, face_normals = face_geometry(vertices, faces)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    diagonal = float(np.linalg.norm(high - low))
    face_weight, keep_sparse = _face_weights(corners, double_area, density_ratio, density)

    def draw(count: int) -> tuple[np.ndarray, np.ndarray]:
        face = rng.choice(len(faces), size=count, p=face_weight)
        u, v = rng.random(count), rng.random(count)
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        c = corners[face]
        return c[:, 0] + u[:, None] * (c[:, 1] - c[:, 0]) + v[:, None] * (c[:, 2] - c[:, 0]), face

    hole_centres = draw(holes)[0] if holes else np.zeros((0, 3))
    n_out = int(round(outliers * n))
    n_in = n - n_out
    kept_points, kept_faces, have = [], [], 0
    while have < n_in:
        points, face = draw(2 * (n_in - have) + 16)
        if holes:
            gap = np.linalg.norm(points[:, None, :] - hole_centres[None], axis=2).min(axis=1)
            keep = gap > hole_radius * diagonal
            points, face = points[keep], face[keep]
        if keep_sparse is not None:
            # thinned after the draw, by draws of their own: a random subsample
            keep = keep_sparse[face] | (rng.random(len(face)) < 1.0 / density_ratio)
            points, face = points[keep], face[keep]
        kept_points.append(points)
        kept_faces.append(face)
        have += len(points)
    surface_points = np.concatenate(kept_points)[:n_in]
    surface_faces = np.concatenate(kept_faces)[:n_in]
    surface_points = surface_points + rng.normal(scale=noise * diagonal, size=surface_points.shape)
    margin = 0.1 * (high - low)
    outlier_points = rng.uniform(low - margin, high + margin, size=(n_out, 3))
    outlier_normals = rng.normal(size=(n_out, 3))
    outlier_normals /= np.linalg.norm(outlier_normals, axis=1, keepdims=True)
    settings = dict(
        n=int(n),
        noise=noise,
        outliers=outliers,
        density_ratio=float(density_ratio),
        density=density,
        holes=int(holes),
        hole_radius=hole_radius,
        seed=seed if isinstance(seed, (int, np.integer)) else None,
    )
    return Scan(
        points=np.vstack([surface_points, outlier_points]),
        normals=np.vstack([face_normals[surface_faces], outlier_normals]),
        outlier=np.concatenate([np.zeros(n_in, dtype=bool), np.ones(n_out, dtype=bool)]),
        face_index=np.concatenate([surface_faces, np.full(n_out, -1)]),
        diagonal=diagonal,
        settings=settings,
    )


def _write_ply(
    path: Path, columns: dict[str, np.ndarray], comment: str, faces: np.ndarray | None = None
) -> None:
    kinds = {"f8": "double", "f4": "float", "u1": "uchar", "i4": "int"}
    n = len(next(iter(columns.values())))
    header = ["ply", "format binary_little_endian 1.0", f"comment {comment}", f"element vertex {n}"]
    header += [f"property {kinds[array.dtype.str[1:]]} {name}" for name, array in columns.items()]
    if faces is not None:
        header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    header.append("end_header")
    record = np.dtype([(name, "<" + array.dtype.str[1:]) for name, array in columns.items()])
    table = np.empty(n, dtype=record)
    for name, array in columns.items():
        table[name] = array
    body = table.tobytes()
    if faces is not None:
        face_table = np.empty(len(faces), dtype=[("count", "u1"), ("index", "<i4", (3,))])
        face_table["count"] = 3
        face_table["index"] = faces
        body += face_table.tobytes()
    temporary = path.with_name(path.name + ".part")
    temporary.write_bytes(("\n".join(header) + "\n").encode("ascii") + body)
    temporary.replace(path)


def truth_path(scan_path: str | Path) -> Path:
    """Where the ground-truth mesh of a scan is written: ``<stem>_truth.ply`` beside it."""
    scan_path = Path(scan_path)
    return scan_path.with_name(scan_path.stem + "_truth.ply")


def write_mesh(
    path: str | Path, vertices: np.ndarray, faces: np.ndarray, comment: str = "ground truth"
) -> Path:
    """Write a triangle mesh as binary PLY (double vertices), deterministically."""
    path = Path(path)
    vertices = np.asarray(vertices, dtype=np.float64)
    columns = {axis: np.ascontiguousarray(vertices[:, i]) for i, axis in enumerate("xyz")}
    _write_ply(path, columns, comment, faces=np.asarray(faces, dtype=np.int32))
    return path


def write_scan(path: str | Path, scan: Scan, *, normals: bool = False) -> Path:
    """Write a scan as binary PLY: ``x y z``, ``outlier`` and optionally ``nx ny nz``."""
    path = Path(path)
    columns = {axis: np.ascontiguousarray(scan.points[:, i]) for i, axis in enumerate("xyz")}
    if normals:
        columns.update({f"n{a}": scan.normals[:, i].astype(np.float32) for i, a in enumerate("xyz")})
    columns["outlier"] = scan.outlier.astype(np.uint8)
    _write_ply(path, columns, "data_gen.scans " + json.dumps(scan.settings, sort_keys=True))
    return path


def read_scan(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Points and outlier flags of a scan written by :func:`write_scan`.

    Returns
    -------
    points : (n, 3) float array
    outlier : (n,) bool array
    """
    import trimesh

    loaded = trimesh.load(Path(path), process=False)
    vertex = loaded.metadata["_ply_raw"]["vertex"]["data"]
    points = np.column_stack([vertex[a] for a in "xyz"]).astype(np.float64)
    return points, np.asarray(vertex["outlier"]).ravel().astype(bool)


def noise_level(scan_path: str | Path, mesh_path: str | Path | None = None) -> float:
    """The noise of a scan measured back against its ground truth: RMS distance of the
    surface points to the mesh over the bounding-box diagonal.

    Parameters
    ----------
    scan_path : str or path
    mesh_path : str or path, optional
        The ground truth; :func:`truth_path` of the scan when omitted.

    Returns
    -------
    float
        Comparable to the ``noise`` the scan was made with.
    """
    from surfwbn.exchange import load_surface
    from surfwbn.mesh.projection import build_projector, project
    from surfwbn.mesh.surface import refine

    points, outlier = read_scan(scan_path)
    surface = load_surface(truth_path(scan_path) if mesh_path is None else mesh_path)
    diagonal = float(np.linalg.norm(np.ptp(surface.vertices, axis=0)))
    projector = build_projector(surface, refine(surface, np.sqrt(surface.area / 20000)), candidates=8)
    distance = project(projector, points[~outlier]).distance
    return float(np.sqrt(np.mean(distance**2)) / diagonal)


def main(argv: list[str] | None = None) -> int:
    """Command line: write a scan of a mesh and its ground truth; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog=f"python -m {__package__}.scans",
        description="Write a noisy, uneven scan of a mesh and its ground truth.",
    )
    parser.add_argument("mesh", type=Path, help="triangle mesh (OBJ, PLY, STL, OFF, GLB)")
    parser.add_argument("-n", "--count", type=int, default=0, help="points in the scan, outliers included")
    parser.add_argument("--noise", type=float, default=0.0, help="Gaussian noise per axis / bbox diagonal")
    parser.add_argument("--outliers", type=float, default=0.0, help="fraction of outliers (default 0)")
    parser.add_argument("--density-ratio", type=float, default=1.0, help="dense half over sparse half")
    parser.add_argument(
        "--density", choices=_DENSITIES, default="step", help="how the density varies (default step)"
    )
    parser.add_argument(
        "--views",
        type=int,
        default=0,
        help="range-scan the mesh from this many views instead (default 0: off)",
    )
    parser.add_argument("--pitch", type=float, default=0.01, help="range scans: ray spacing / bbox diagonal")
    parser.add_argument(
        "--misregistration", type=float, default=0.0, help="range scans: each view's rigid error (default 0)"
    )
    parser.add_argument("--holes", type=int, default=0, help="number of holes (default 0)")
    parser.add_argument("--hole-radius", type=float, default=0.05, help="hole radius / bbox diagonal")
    parser.add_argument("--normals", action="store_true", help="also write the true normals")
    parser.add_argument("-o", "--output", type=Path, required=True, help="scan file (.ply)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    args = parser.parse_args(argv)
    try:
        from surfwbn.exchange import load_surface

        if not args.views and args.count <= 0:
            raise ValueError(f"-n/--count must be a positive integer, got {args.count}")
        if args.output.suffix.lower() != ".ply":
            raise ValueError(f"the scan is written as PLY: {args.output} must end in .ply")
        if not (args.output.parent if str(args.output.parent) else Path(".")).is_dir():
            raise FileNotFoundError(f"output folder does not exist: {args.output.parent}")
        surface = load_surface(args.mesh)
        vertices, faces = surface.vertices, surface.faces
        if args.views:
            from .range_scans import make_range_scan

            scan = make_range_scan(
                vertices,
                faces,
                views=args.views,
                pitch=args.pitch,
                misregistration=args.misregistration,
                noise=args.noise,
                seed=args.seed,
            )
        else:
            scan = make_scan(
                vertices,
                faces,
                args.count,
                noise=args.noise,
                outliers=args.outliers,
                density_ratio=args.density_ratio,
                density=args.density,
                holes=args.holes,
                hole_radius=args.hole_radius,
                seed=args.seed,
            )
        truth = write_mesh(truth_path(args.output), vertices, faces)
        write_scan(args.output, scan, normals=args.normals)
    except (ValueError, OSError) as error:
        print(f"{__package__}.scans: error: {str(error).splitlines()[0]}", file=sys.stderr)
        return 1
    print(
        f"{len(scan.points)} points ({int(scan.outlier.sum())} outliers) -> {args.output}; truth -> {truth}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
