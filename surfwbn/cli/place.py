"""``surfwbn place MESH -n 200,1000,1000 -o OUT.npz``: objects of several sizes (Figs. 1, 15)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..progress import stage
from ._common import (
    Progress,
    add_count_option,
    add_sampler_options,
    add_view_option,
    check_png,
    config_from_args,
)

__all__ = ["add_parser", "run"]


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``place`` on the subcommand table ``commands``."""
    place = commands.add_parser(
        "place",
        help="place objects of several classes and sizes on a mesh",
        description="Multi-class, multi-size object placement: each class and the union blue noise, "
        "classes with fewer objects get larger ones. Writes class, position, normal, tangent frame and "
        "radius per object, and optionally the instanced objects as one mesh.",
    )
    place.add_argument("mesh", type=Path, help="mesh file (OBJ, PLY, STL, OFF, GLB)")
    add_count_option(place, "objects per class, e.g. 200,1000,1000 (--classes: its older name)", "--classes")
    place.add_argument("-o", "--output", type=Path, required=True, help=".npz file of the placement")
    place.add_argument(
        "--instances", help="one mesh per class, comma-separated (their +z is up); needs --out-scene"
    )
    place.add_argument(
        "--out-scene", type=Path, help="the surface and all objects as one mesh (.ply, .obj, .glb)"
    )
    place.add_argument(
        "--relative-radius",
        type=float,
        default=0.5,
        help="object radius over the class radius (default 0.5, the paper's no-overlap bound)",
    )
    place.add_argument("--png", type=Path, help="also write a PNG picture of the placement")
    add_view_option(place)
    add_sampler_options(place)


def run(args: argparse.Namespace) -> int:
    """Run ``surfwbn place``; returns the exit status."""
    import numpy as np

    from ..apps.placement import instance_geometry, place_objects
    from ..exchange.atomic import outputs
    from ..exchange.meshes import load_surface, save_mesh
    from ..exchange.paths import check_suffix
    from ..exchange.samples import save_arrays

    output = check_suffix(args.output, (".npz",), "output")
    png = check_png(args.png)
    if (args.instances is None) != (args.out_scene is None):
        raise ValueError("--instances and --out-scene go together")
    scene = (
        None
        if args.out_scene is None
        else check_suffix(args.out_scene, (".ply", ".obj", ".glb"), "--out-scene")
    )
    if not 0 < args.relative_radius <= 1:
        raise ValueError(f"--relative-radius must lie in (0, 1], got {args.relative_radius}")
    # every output checked and reserved before any mesh is read; none appears on a failure
    with outputs({"output": output, "--out-scene mesh": scene, "--png picture": png}):
        instances = []
        if args.instances is not None:
            paths = [Path(part.strip()) for part in args.instances.split(",")]
            if len(paths) != len(args.count):
                raise ValueError(f"--instances names {len(paths)} meshes for {len(args.count)} classes")
            for path in paths:
                mesh = load_surface(path)
                instances.append((mesh.vertices, mesh.faces))
        config = config_from_args(args)
        with stage(f"reading {args.mesh}"):
            surface = load_surface(args.mesh)
        start = time.perf_counter()
        with Progress(config.iteration_cap(len(args.count)), quiet=args.quiet) as progress:
            placement = place_objects(
                surface,
                args.count,
                relative_radius=args.relative_radius,
                config=config,
                seed=args.seed,
                callback=progress.update,
            )
        settings = dict(
            placement.result.settings(),
            source=str(Path(args.mesh).resolve()),
            relative_radius=placement.relative_radius,
            placement_class_radii=placement.class_radii.tolist(),
        )
        arrays = dict(
            classes=placement.classes,
            points=placement.points,
            normals=placement.normals,
            tangents=placement.tangents,
            bitangents=placement.bitangents,
            class_radius=placement.class_radii[placement.classes],
            radius=placement.radii,
            face_index=placement.face_index,
        )
        if scene is not None:
            vertices, faces, owner = instance_geometry(placement, instances)
            palette = _palette(len(args.count))
            colours = np.vstack([np.full((len(surface.vertices), 3), 0.8), palette[placement.classes[owner]]])
            save_mesh(
                scene,
                np.vstack([surface.vertices, vertices]),
                np.vstack([surface.faces, faces + len(surface.vertices)]),
                colours,
            )
        save_arrays(output, arrays, settings)
        if png is not None:
            from ..render.figures import render_samples_png

            stage("rendering")(render_samples_png)(
                png,
                placement.points,
                placement.normals,
                classes=placement.classes,
                radii=placement.radii,
                title=f"{args.mesh.name}: {'/'.join(map(str, args.count))} objects",
                vertices=surface.vertices,
                faces=surface.faces,
                view=args.view,
                noun="objects",
            )
    if not args.quiet:
        separation = placement.separation
        print(
            f"{len(placement.points)} objects on {args.mesh} in {time.perf_counter() - start:.2f} s, "
            f"{placement.result.iterations} iterations, "
            f"{separation.overlapping_before if separation else 0} overlapping objects pushed apart "
            f"({separation.overlapping_after if separation else 0} left) -> {output}"
            + (f", {scene}" if scene else "")
            + (f", {png}" if png else "")
        )
    return 0


def _palette(k: int):
    import numpy as np

    from ..render.palette import class_colours

    return class_colours(np.arange(k)) / 255.0
