"""Meshes with colours whose colour at every point is known: for the samples' colours.

Shapes (a unit sphere, an icosphere; every generator is a plain function):

- ``textured``: texture coordinates ``u = (1 + x) / 2``, ``v = (1 + z) / 2`` (a planar
  projection, so that both are linear on every face) and a base-colour texture whose red
  is u and green is v at each texel's centre and whose blue is a smooth pattern,
  ``(1 + sin(8 pi u) cos(6 pi v)) / 2``; written as a GLB with a glTF PBR material (its
  ``baseColorFactor`` scales the texture) or as an OBJ with its MTL and PNG beside it;
- ``vertex``: vertex colours ``((1 + x) / 2, (1 + y) / 2, (1 + z) / 2)``, linear in the
  position, written as a PLY with ``red green blue`` vertex properties;
- ``face``: one colour per face from the position of its centroid, the same formula, as
  PLY face properties.

At a point of the surface the texture's red and green are therefore ``(1 + x) / 2`` and
``(1 + z) / 2`` (times the factor), and a vertex-coloured mesh's colour is ``(1 + p) / 2``,
up to the 8-bit rounding and the texel size: a reader that flips the texture or mixes up
the faces' corners shows at once. The same arguments write byte-identical files.

Examples
--------
::

    python -m data_gen.coloured textured -o sphere.glb --factor 1,0.75,1
    python -m data_gen.coloured textured -o sphere.obj
    python -m data_gen.coloured vertex -o sphere.ply
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from surfwbn.exchange import atomic_write, outputs

__all__ = ["textured_sphere", "vertex_coloured_sphere", "write_textured", "write_coloured_ply", "main"]


def textured_sphere(
    subdivisions: int = 3, width: int = 128, height: int = 64
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The unit icosphere with planar texture coordinates and its base-colour texture.

    Parameters
    ----------
    subdivisions : int
        Of the icosahedron (3: 1280 faces).
    width, height : int
        Texture size in texels.

    Returns
    -------
    vertices : (n_v, 3) float array
    faces : (n_f, 3) int array
    uv : (n_v, 2) float array
        ``((1 + x) / 2, (1 + z) / 2)``; (0, 0) is the image's lower left corner.
    image : (height, width, 3) uint8 array
        Row 0 at the top: texel (row j, column i) has its centre at u = (i + 1/2) / width,
        v = 1 - (j + 1/2) / height, red 255 u, green 255 v and blue
        255 (1 + sin(8 pi u) cos(6 pi v)) / 2, rounded.
    """
    from .meshes import sphere

    vertices, faces = sphere(1.0, subdivisions)
    uv = np.column_stack([(1 + vertices[:, 0]) / 2, (1 + vertices[:, 2]) / 2])
    u = (np.arange(width) + 0.5) / width
    v = 1 - (np.arange(height) + 0.5) / height
    uu, vv = np.meshgrid(u, v)
    blue = (1 + np.sin(8 * np.pi * uu) * np.cos(6 * np.pi * vv)) / 2
    image = np.round(255 * np.stack([uu, vv, blue], axis=2)).astype(np.uint8)
    return vertices, faces, uv, image


def vertex_coloured_sphere(subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The unit icosphere with vertex colours ``(1 + p) / 2`` of each vertex p, 8-bit.

    Returns
    -------
    vertices : (n_v, 3) float array
    faces : (n_f, 3) int array
    colours : (n_v, 3) uint8 array
    """
    from .meshes import sphere

    vertices, faces = sphere(1.0, subdivisions)
    return vertices, faces, np.round(255 * (1 + vertices) / 2).astype(np.uint8)


def write_textured(
    path: str | Path, *, subdivisions: int = 3, factor: Sequence[float] = (1.0, 1.0, 1.0)
) -> Path:
    """Write :func:`textured_sphere` as a GLB (glTF PBR material) or an OBJ with MTL and PNG.

    Parameters
    ----------
    path : str or Path
        ``.glb``, or ``.obj`` (``<stem>.mtl`` and ``<stem>.png`` are written beside it).
    subdivisions : int
    factor : 3 floats in [0, 1]
        The glTF ``baseColorFactor`` (RGB; GLB only, an OBJ's ``Kd`` stays white).

    Returns
    -------
    Path
    """
    import trimesh
    from PIL import Image

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".glb", ".obj"):
        raise ValueError(f"a textured mesh is written as .glb or .obj, got {path}")
    factor = [float(f) for f in factor]
    if len(factor) != 3 or not all(0 <= f <= 1 for f in factor):
        raise ValueError(f"factor must be 3 numbers in [0, 1], got {factor}")
    if suffix == ".obj" and factor != [1.0, 1.0, 1.0]:
        raise ValueError("a base colour factor needs a .glb output")
    vertices, faces, uv, image = textured_sphere(subdivisions)
    texture = Image.fromarray(image)
    if suffix == ".glb":
        material = trimesh.visual.material.PBRMaterial(
            baseColorTexture=texture, baseColorFactor=[*factor, 1.0], metallicFactor=0.0, roughnessFactor=1.0
        )
    else:
        material = trimesh.visual.material.SimpleMaterial(image=texture, diffuse=[255, 255, 255, 255])
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.visual = trimesh.visual.TextureVisuals(uv=uv, material=material)
    if suffix == ".glb":
        with atomic_write(path) as handle:
            handle.write(trimesh.exchange.gltf.export_glb(mesh))
        return path
    text, files = trimesh.exchange.obj.export_obj(
        mesh, include_normals=False, return_texture=True, mtl_name=f"{path.stem}.mtl"
    )
    # trimesh names the image after the material: rename it to <stem>.png in the MTL
    (image_name,) = [name for name in files if name.lower().endswith(".png")]
    mtl = files[f"{path.stem}.mtl"].replace(image_name.encode(), f"{path.stem}.png".encode())
    beside = {"mesh": path, "material": path.with_suffix(".mtl"), "texture": path.with_suffix(".png")}
    with outputs(beside):
        for target, data in (
            (path, text.encode("utf-8")),
            (beside["material"], mtl),
            (beside["texture"], files[image_name]),
        ):
            with atomic_write(target) as handle:
                handle.write(data)
    return path


def write_coloured_ply(path: str | Path, *, subdivisions: int = 3, per_face: bool = False) -> Path:
    """Write the unit icosphere as a binary PLY with 8-bit vertex (or face) colours ``(1 + p) / 2``.

    Parameters
    ----------
    path : str or Path
        ``.ply``.
    subdivisions : int
    per_face : bool
        Colour each face from its centroid instead of each vertex.

    Returns
    -------
    Path
    """
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise ValueError(f"a coloured mesh is written as .ply, got {path}")
    vertices, faces, colours = vertex_coloured_sphere(subdivisions)
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(vertices)}"]
    header += [f"property double {axis}" for axis in "xyz"]
    rgb = [f"property uchar {channel}" for channel in ("red", "green", "blue")]
    header += [] if per_face else rgb
    header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    header += rgb if per_face else []
    header.append("end_header")
    vertex_record = [("x", "<f8"), ("y", "<f8"), ("z", "<f8")] + ([] if per_face else [("rgb", "u1", (3,))])
    face_record = [("count", "u1"), ("index", "<i4", (3,))] + ([("rgb", "u1", (3,))] if per_face else [])
    vertex_table = np.empty(len(vertices), dtype=np.dtype(vertex_record))
    for i, axis in enumerate("xyz"):
        vertex_table[axis] = vertices[:, i]
    face_table = np.empty(len(faces), dtype=np.dtype(face_record))
    face_table["count"], face_table["index"] = 3, faces
    if per_face:
        face_table["rgb"] = np.round(255 * (1 + vertices[faces].mean(axis=1)) / 2).astype(np.uint8)
    else:
        vertex_table["rgb"] = colours
    with atomic_write(path) as handle:
        handle.write(("\n".join(header) + "\n").encode("ascii"))
        handle.write(vertex_table.tobytes())
        handle.write(face_table.tobytes())
    return path


def _factor(text: str) -> list[float]:
    try:
        return [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 3 numbers like 1,0.75,1, got {text!r}") from None


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=f"python -m {__package__}.coloured", description="Write a unit sphere with known colours."
    )
    kinds = parser.add_subparsers(dest="kind", required=True)
    textured = kinds.add_parser("textured", help="base-colour texture: GLB (PBR) or OBJ with MTL and PNG")
    textured.add_argument("-o", "--output", type=Path, required=True, help="output .glb or .obj")
    textured.add_argument("--factor", type=_factor, default=[1.0, 1.0, 1.0], help="GLB baseColorFactor, RGB")
    for kind, help_text in (("vertex", "vertex colours, PLY"), ("face", "face colours, PLY")):
        sub = kinds.add_parser(kind, help=help_text)
        sub.add_argument("-o", "--output", type=Path, required=True, help="output .ply")
    for sub in kinds.choices.values():
        sub.add_argument("--subdivisions", type=int, default=3)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Command line; returns the exit status (0 ok, 1 bad values, 2 usage error)."""
    args = _parser().parse_args(argv)
    try:
        if args.kind == "textured":
            path = write_textured(args.output, subdivisions=args.subdivisions, factor=args.factor)
        else:
            path = write_coloured_ply(
                args.output, subdivisions=args.subdivisions, per_face=args.kind == "face"
            )
    except (ValueError, OSError) as error:
        print(f"{__package__}.coloured {args.kind}: error: {error}", file=sys.stderr)
        return 1
    print(f"{args.kind} sphere -> {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
