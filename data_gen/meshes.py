"""Synthetic test meshes with known geometry, written as OBJ or PLY.

Shapes (all lengths in the file's units; every generator is a plain function returning
``(vertices, faces[, vertex_values])`` so tests can use them without files):

- ``sphere``: an icosphere of a given radius (geodesics are great circles);
- ``torus``: a regular parametric torus;
- ``bumpy-plane``: a square height field with random Gaussian bumps (the only shape whose
  geometry depends on the seed);
- ``folded-sheet``: two parallel squares a small gap apart, joined along one edge by a
  half cylinder: close in space, far apart along the surface;
- ``thin-shell``: a closed thin slab (a box much thinner than it is wide);
- ``touching-boxes``: separate boxes on a slab, touching it and each other: creases of
  separate parts that lie on one another or a hair apart, and short creases;
- ``ramp-square``: the unit square with a per-vertex ``density`` that ramps linearly in x,
  written as a PLY vertex property (for density-adapted sampling).

Output is deterministic: the same arguments and seed give byte-identical files (fixed
number formatting, no timestamps), written atomically.

Examples
--------
::

    python -m data_gen.meshes folded-sheet -o sheet.obj --gap 0.02 --resolution 80
    python -m data_gen.meshes bumpy-plane -o bumps.ply --seed 3
    python -m data_gen.meshes ramp-square -o ramp.ply --low 0.1 --high 1
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from surfwbn.exchange import atomic_write

__all__ = [
    "sphere",
    "torus",
    "bumpy_plane",
    "folded_sheet",
    "thin_shell",
    "touching_boxes",
    "ramp_square",
    "write_mesh",
    "main",
]


def _grid_faces(rows: int, cols: int, *, wrap_rows: bool = False, wrap_cols: bool = False) -> np.ndarray:
    # two triangles per cell of a (rows x cols) vertex grid numbered row-major, counter-
    # clockwise about d(row) x d(col), the parametrisation's normal
    cell_rows = rows if wrap_rows else rows - 1
    cell_cols = cols if wrap_cols else cols - 1
    i, j = np.meshgrid(np.arange(cell_rows), np.arange(cell_cols), indexing="ij")
    i, j = i.ravel(), j.ravel()
    a = i * cols + j
    b = i * cols + (j + 1) % cols
    c = ((i + 1) % rows) * cols + (j + 1) % cols
    d = ((i + 1) % rows) * cols + j
    return np.concatenate([np.column_stack([a, d, c]), np.column_stack([a, c, b])]).astype(np.int64)


def sphere(radius: float = 1.0, subdivisions: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Icosphere: vertices (20 * 4**s / 2 + 2, 3) on the sphere, faces outward.

    Parameters
    ----------
    radius : float
    subdivisions : int
        Loop subdivisions of the icosahedron (4: 5120 faces).
    """
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def torus(major: float = 1.0, minor: float = 0.3, resolution: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Torus around the z axis: ``resolution`` segments around the ring, a third as many
    (at least 8) around the tube; faces outward.

    Parameters
    ----------
    major, minor : float
        Ring and tube radii, ``minor < major``.
    resolution : int
    """
    if not 0 < minor < major:
        raise ValueError(f"need 0 < minor < major, got minor={minor}, major={major}")
    ring, tube = resolution, max(8, resolution // 3)
    u = 2 * np.pi * np.arange(ring) / ring
    v = 2 * np.pi * np.arange(tube) / tube
    uu, vv = np.meshgrid(u, v, indexing="ij")
    radial = major + minor * np.cos(vv)
    vertices = np.column_stack(
        [(radial * np.cos(uu)).ravel(), (radial * np.sin(uu)).ravel(), (minor * np.sin(vv)).ravel()]
    )
    return vertices, _grid_faces(ring, tube, wrap_rows=True, wrap_cols=True)


def bumpy_plane(
    size: float = 1.0, resolution: int = 64, bumps: int = 8, height: float = 0.08, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Square height field on [0, size]^2 with ``bumps`` random Gaussian bumps.

    Each bump has a centre uniform in the square, a width uniform in [0.05, 0.15] * size and
    a signed height uniform in [-height, height] * size; the only random shape here.

    Parameters
    ----------
    size : float
    resolution : int
        Cells per side.
    bumps : int
    height : float
        Largest bump height relative to ``size``.
    seed : int
    """
    rng = np.random.default_rng(seed)
    centres = rng.random((bumps, 2)) * size
    widths = (0.05 + 0.1 * rng.random(bumps)) * size
    heights = (2 * rng.random(bumps) - 1) * height * size
    t = np.linspace(0.0, size, resolution + 1)
    x, y = np.meshgrid(t, t, indexing="ij")
    xy = np.column_stack([x.ravel(), y.ravel()])
    square = ((xy[:, None, :] - centres[None]) ** 2).sum(axis=2)
    z = (heights * np.exp(-square / (2 * widths**2))).sum(axis=1)
    return np.column_stack([xy, z]), _grid_faces(resolution + 1, resolution + 1)


def folded_sheet(size: float = 1.0, gap: float = 0.02, resolution: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """Two parallel squares ``gap`` apart joined along one edge: a sheet folded over.

    The lower sheet is [0, size]^2 at z = 0 (normal -z), the upper one the same square at
    z = gap (normal +z); they are joined along x = size by a half cylinder of radius
    gap / 2. Points facing each other across the gap are ``gap`` apart in space and about
    2 (size - x) + pi gap / 2 apart along the surface.

    Parameters
    ----------
    size : float
    gap : float
        Distance between the sheets, ``0 < gap``.
    resolution : int
        Cells along each side of a square; the fold gets enough cells for edges of about
        the same length.

    Returns
    -------
    vertices : (n_v, 3) float array
    faces : (n_f, 3) int array
        One connected, consistently oriented surface.
    """
    if not gap > 0:
        raise ValueError(f"gap must be positive, got {gap}")
    step = size / resolution
    fold = max(4, int(np.ceil(np.pi * gap / 2 / step)))
    along = np.linspace(0.0, size, resolution + 1)
    angle = np.linspace(-np.pi / 2, np.pi / 2, fold + 1)[1:-1]
    radius = gap / 2
    # the cross-section as a path: lower sheet out to the fold, around it, upper sheet back
    path_x = np.concatenate([along, size + radius * np.cos(angle), along[::-1]])
    path_z = np.concatenate(
        [np.zeros(resolution + 1), radius + radius * np.sin(angle), np.full(resolution + 1, gap)]
    )
    width = np.linspace(0.0, size, resolution + 1)
    rows, cols = len(path_x), len(width)
    vertices = np.column_stack([np.repeat(path_x, cols), np.tile(width, rows), np.repeat(path_z, cols)])
    # (path, width) runs so that the lower sheet's normal is -z and the upper's +z
    return vertices, _grid_faces(rows, cols)[:, ::-1].copy()


def thin_shell(
    size: float = 1.0, thickness: float = 0.02, resolution: int = 16
) -> tuple[np.ndarray, np.ndarray]:
    """Closed thin slab [0, size]^2 x [0, thickness]: the boundary of a box, faces outward.

    Parameters
    ----------
    size : float
    thickness : float
        ``0 < thickness``; the two large faces are this far apart.
    resolution : int
        Cells per side of the large faces (the rim is one cell high).
    """
    import trimesh

    if not thickness > 0:
        raise ValueError(f"thickness must be positive, got {thickness}")
    box = trimesh.creation.box(extents=[size, size, thickness])
    box.apply_translation([size / 2, size / 2, thickness / 2])
    vertices, faces = trimesh.remesh.subdivide_to_size(
        box.vertices, box.faces, max_edge=size / resolution * 1.5, max_iter=20
    )
    return np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)


# (min corner, extents) of the boxes of ``touching_boxes`` at size 1: a slab; on it two
# blocks side by side, touching; and small cubes, two of them touching
_TOUCHING_BOXES = (
    ((0.0, 0.0, 0.0), (1.0, 0.6, 0.1)),
    ((0.05, 0.05, 0.1), (0.3, 0.3, 0.2)),
    ((0.35, 0.05, 0.1), (0.25, 0.3, 0.25)),
    ((0.1, 0.42, 0.1), (0.08, 0.08, 0.08)),
    ((0.18, 0.42, 0.1), (0.06, 0.06, 0.06)),
    ((0.3, 0.42, 0.1), (0.12, 0.12, 0.04)),
)


def _subdivided(vertices: np.ndarray, faces: np.ndarray, max_edge: float) -> tuple[np.ndarray, np.ndarray]:
    # every face split in four until no edge is longer than ``max_edge`` (a conforming
    # mesh: each edge split the same way on both its faces)
    import trimesh

    vertices, faces = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    while np.linalg.norm(vertices[faces] - vertices[np.roll(faces, 1, axis=1)], axis=2).max() > max_edge:
        vertices, faces = trimesh.remesh.subdivide(vertices, faces)
    return np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)


def _stepped_block(low: np.ndarray, width: float, depth: float, height: float, step: float):
    # a block whose top has a step ``step`` high halfway across x: two creases ``step``
    # apart along y. Vertices of the profile in xz, extruded along y; faces outward
    half = 0.5 * width
    profile = np.array(
        [[0, 0], [width, 0], [width, height], [half, height], [half, height + step], [0, height + step]]
    )
    front = np.column_stack([profile[:, 0], np.zeros(6), profile[:, 1]])
    back = front + [0.0, depth, 0.0]
    vertices = np.vstack([front, back]) + low
    caps = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]]
    faces = [[a, c, b] for a, b, c in caps] + [[a + 6, b + 6, c + 6] for a, b, c in caps]
    for k in range(6):
        a, b = k, (k + 1) % 6
        faces += [[a, b, b + 6], [a, b + 6, a + 6]]
    return vertices, np.asarray(faces, dtype=np.int64)[:, ::-1]


def touching_boxes(size: float = 1.0, resolution: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Separate closed parts that touch: a slab with blocks, cubes, a stepped block and a disc on it.

    Two blocks touch side by side; the cubes' creases are short (a tenth of ``size`` or
    less); the stepped block's top has two parallel creases a two-hundredth of ``size``
    apart; the disc's rims are closed creases. A multi-part CAD model in small, whose
    feature lines must be sampled without doubling a row.

    Parameters
    ----------
    size : float
        Length of the slab (``0 < size``); the rest scales with it.
    resolution : int
        Longest triangle edge is at most ``size / resolution`` (``resolution >= 1``).
    """
    import trimesh

    if not size > 0:
        raise ValueError(f"size must be positive, got {size}")
    if resolution < 1:
        raise ValueError(f"resolution must be at least 1, got {resolution}")
    parts = []
    for low, extents in _TOUCHING_BOXES:
        box = trimesh.creation.box(extents=extents)
        box.apply_translation(np.asarray(low) + 0.5 * np.asarray(extents))
        parts.append((box.vertices, box.faces))
    parts.append(_stepped_block(np.array([0.65, 0.05, 0.1]), 0.3, 0.3, 0.15, 0.005))
    disc = trimesh.creation.cylinder(radius=0.12, height=0.05, sections=48)
    disc.apply_translation([0.75, 0.48, 0.125])
    parts.append((disc.vertices, disc.faces))
    vertices, faces, offset = [], [], 0
    for v, f in parts:
        v, f = _subdivided(v, f, 1.0 / resolution)
        vertices.append(v * size)
        faces.append(f + offset)
        offset += len(v)
    return np.vstack(vertices), np.vstack(faces)


def ramp_square(
    resolution: int = 32, low: float = 0.1, high: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit square mesh at z = 0 with a per-vertex density ``low + (high - low) x``.

    Parameters
    ----------
    resolution : int
        Cells per side.
    low, high : float
        Density at x = 0 and x = 1 (non-negative, not both zero).

    Returns
    -------
    vertices : (n_v, 3) float array
    faces : (n_f, 3) int array
    density : (n_v,) float array
    """
    if min(low, high) < 0 or max(low, high) <= 0:
        raise ValueError(f"densities must be non-negative and not both zero, got {low}, {high}")
    t = np.linspace(0.0, 1.0, resolution + 1)
    x, y = np.meshgrid(t, t, indexing="ij")
    vertices = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    return vertices, _grid_faces(resolution + 1, resolution + 1), low + (high - low) * vertices[:, 0]


def write_mesh(
    path: str | Path, vertices: np.ndarray, faces: np.ndarray, *, density: np.ndarray | None = None
) -> Path:
    """Write a mesh as OBJ (text, 17 significant digits) or binary little-endian PLY.

    Parameters
    ----------
    path : str or Path
        ``.obj`` or ``.ply``; a per-vertex ``density`` needs ``.ply``.
    vertices : (n_v, 3) float array
    faces : (n_f, 3) int array
    density : (n_v,) float array, optional
        Written as the vertex property ``density`` (double).

    Returns
    -------
    Path
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".obj", ".ply"):
        raise ValueError(f"unknown mesh extension {suffix or '(none)'!r} for {path} (expected .obj or .ply)")
    if density is not None and suffix != ".ply":
        raise ValueError(f"a per-vertex density needs a .ply output, got {path}")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise FileNotFoundError(f"output folder does not exist: {folder}")
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    with atomic_write(path) as handle:
        if suffix == ".obj":
            lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in vertices]
            lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
            handle.write(("\n".join(lines) + "\n").encode("ascii"))
        else:
            header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(vertices)}"]
            header += [f"property double {axis}" for axis in "xyz"]
            if density is not None:
                header.append("property double density")
            header += [f"element face {len(faces)}", "property list uchar int vertex_indices", "end_header"]
            handle.write(("\n".join(header) + "\n").encode("ascii"))
            columns = [vertices] if density is None else [vertices, np.asarray(density, np.float64)[:, None]]
            handle.write(np.hstack(columns).astype("<f8").tobytes())
            record = np.dtype([("count", "u1"), ("index", "<i4", (3,))])
            table = np.empty(len(faces), dtype=record)
            table["count"] = 3
            table["index"] = faces
            handle.write(table.tobytes())
    return path


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=f"python -m {__package__}.meshes", description="Write a synthetic test mesh (OBJ or PLY)."
    )
    shapes = parser.add_subparsers(dest="shape", required=True)

    def shape(name: str, help_text: str) -> argparse.ArgumentParser:
        sub = shapes.add_parser(name, help=help_text, description=help_text)
        sub.add_argument("-o", "--output", type=Path, required=True, help="output .obj or .ply")
        return sub

    sub = shape("sphere", "icosphere")
    sub.add_argument("--radius", type=float, default=1.0)
    sub.add_argument("--subdivisions", type=int, default=4)
    sub = shape("torus", "parametric torus around the z axis")
    sub.add_argument("--major", type=float, default=1.0)
    sub.add_argument("--minor", type=float, default=0.3)
    sub.add_argument("--resolution", type=int, default=64)
    sub = shape("bumpy-plane", "square height field with random Gaussian bumps")
    sub.add_argument("--size", type=float, default=1.0)
    sub.add_argument("--resolution", type=int, default=64)
    sub.add_argument("--bumps", type=int, default=8)
    sub.add_argument("--height", type=float, default=0.08)
    sub.add_argument("--seed", type=int, default=0)
    sub = shape("folded-sheet", "two parallel squares a small gap apart, joined along one edge")
    sub.add_argument("--size", type=float, default=1.0)
    sub.add_argument("--gap", type=float, default=0.02)
    sub.add_argument("--resolution", type=int, default=64)
    sub = shape("thin-shell", "closed thin slab (boundary of a thin box)")
    sub.add_argument("--size", type=float, default=1.0)
    sub.add_argument("--thickness", type=float, default=0.02)
    sub.add_argument("--resolution", type=int, default=16)
    sub = shape("touching-boxes", "separate boxes on a slab, touching it and each other")
    sub.add_argument("--size", type=float, default=1.0)
    sub.add_argument("--resolution", type=int, default=40)
    sub = shape("ramp-square", "unit square with a per-vertex density ramp in x (PLY property 'density')")
    sub.add_argument("--resolution", type=int, default=32)
    sub.add_argument("--low", type=float, default=0.1)
    sub.add_argument("--high", type=float, default=1.0)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Command line; returns the exit status (0 ok, 1 bad values, 2 usage error)."""
    args = _parser().parse_args(argv)
    options = {k: v for k, v in vars(args).items() if k not in ("shape", "output")}
    makers = {
        "sphere": sphere,
        "torus": torus,
        "bumpy-plane": bumpy_plane,
        "folded-sheet": folded_sheet,
        "thin-shell": thin_shell,
        "touching-boxes": touching_boxes,
        "ramp-square": ramp_square,
    }
    try:
        made = makers[args.shape](**options)
        density = made[2] if len(made) == 3 else None
        path = write_mesh(args.output, made[0], made[1], density=density)
    except (ValueError, OSError) as error:
        print(f"{__package__}.meshes {args.shape}: error: {error}", file=sys.stderr)
        return 1
    print(f"{args.shape}: {len(made[0])} vertices, {len(made[1])} faces -> {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
