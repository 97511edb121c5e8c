"""``surfwbn reconstruct SCAN -n N -o MESH``: a surface from a noisy scan through WBN samples."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..progress import stage
from ._common import Progress, add_sampler_options, add_view_option, check_png, config_from_args

__all__ = ["add_parser", "run"]


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``reconstruct`` on the subcommand table ``commands``."""
    parser = commands.add_parser(
        "reconstruct",
        help="reconstruct a mesh from a (noisy) point cloud through blue-noise samples",
        description="Sample a point cloud with Wasserstein blue noise (normals from its MLS surface), "
        "reconstruct with screened Poisson (open3d), trim where the data ends (low Poisson density), "
        "the parts far from the samples and small pieces.",
    )
    parser.add_argument("cloud", type=Path, help="point cloud (PLY or OBJ without faces, PCD, XYZ) or a mesh")
    parser.add_argument("-n", "--count", type=int, required=True, help="number of blue-noise samples")
    parser.add_argument(
        "-o", "--output", type=Path, required=True, help="mesh file: .ply, .obj, .off or .stl"
    )
    parser.add_argument("--depth", type=int, default=8, help="Poisson octree depth (default 8)")
    parser.add_argument(
        "--trim",
        type=float,
        default=12.0,
        help="drop vertices whose Poisson density lies more than this many median absolute deviations "
        "below the median: where the data ends (default 12, which leaves a closed scan closed; 0: off)",
    )
    parser.add_argument(
        "--keep-samples", type=Path, help="also write the samples (.npz, .ply, .xyz, .csv, .pcd, .vtp)"
    )
    parser.add_argument("--png", type=Path, help="also write a PNG picture of the reconstructed mesh, shaded")
    parser.add_argument(
        "--png-samples",
        action="store_true",
        help="draw the blue-noise samples on the mesh in the --png picture",
    )
    add_view_option(parser)
    from ..apps.presets import RECONSTRUCTION_QUALITY
    from ..sampler.config import QUALITIES

    parser.add_argument(
        "--quality",
        choices=tuple(QUALITIES),
        default=RECONSTRUCTION_QUALITY,
        help=f"sampler settings the other options start from (default {RECONSTRUCTION_QUALITY}: "
        "Poisson smooths over the defaults' extra regularity, in half the time)",
    )
    add_sampler_options(parser, base=QUALITIES[RECONSTRUCTION_QUALITY], quiet_help="print nothing but errors")


def run(args: argparse.Namespace) -> int:
    """Run ``surfwbn reconstruct``; returns the exit status."""

    from ..apps.reconstruction import poisson_reconstruct, scan_of, scan_size
    from ..exchange.atomic import outputs
    from ..exchange.meshes import check_mesh_output_path, load_surface, save_mesh
    from ..exchange.samples import check_output_path, save_samples
    from ..sampler import sample_surface

    def say(text: str) -> None:
        if not args.quiet:
            print(text, file=sys.stderr)

    output = check_mesh_output_path(args.output)
    if args.keep_samples is not None:
        check_output_path(args.keep_samples)
    if not 1 <= args.depth <= 16:
        raise ValueError(f"--depth must lie in [1, 16], got {args.depth}")
    if not args.trim >= 0 or args.trim == float("inf"):
        raise ValueError(f"--trim must be a finite number >= 0 (0: no density trimming), got {args.trim}")
    if args.count <= 0:
        raise ValueError(f"n must be a positive integer, got {args.count}")
    png = check_png(args.png)
    if args.png_samples and png is None:
        raise ValueError("--png-samples draws on the --png picture: give --png too")
    # both outputs checked and reserved before the scan is read; neither appears on a failure
    with outputs({"output": output, "--keep-samples file": args.keep_samples, "--png picture": png}):
        times = {}
        start = time.perf_counter()
        with stage(f"reading {args.cloud}"):
            read = load_surface(args.cloud)
        surface = scan_of(read, args.count, seed=args.seed)
        if surface is not read:
            say(f"{args.cloud}: a mesh, sampled into a point cloud of {scan_size(args.count)} points first")
        times["reading and normals"] = time.perf_counter() - start
        say(
            f"{args.cloud}: {surface.size} points ({surface.outliers_removed} outliers removed), normals "
            f"{'estimated' if surface.normals_estimated else 'read'}, {times['reading and normals']:.1f} s"
        )
        start = time.perf_counter()
        config = config_from_args(args)
        with Progress(config.iteration_cap(1), quiet=args.quiet) as progress:
            result = sample_surface(surface, args.count, config, seed=args.seed, callback=progress.update)
        times["sampling"] = time.perf_counter() - start
        mesh = poisson_reconstruct(result.points, result.normals, depth=args.depth, density_cut=args.trim)
        times.update(mesh.seconds)
        save_mesh(output, mesh.vertices, mesh.faces)
        if args.keep_samples is not None:
            settings = dict(result.settings(), source=str(args.cloud.resolve()))
            save_samples(args.keep_samples, result.points, result.normals, settings=settings)
        if png is not None:
            _picture(png, args, mesh, result)
    if not args.quiet:
        stages = ", ".join(f"{name} {value:.1f} s" for name, value in times.items())
        print(
            f"{len(mesh.faces)} faces in {mesh.components} piece(s) (Poisson gave {mesh.raw_faces} in "
            f"{mesh.raw_components}; {mesh.trim_summary()}), "
            f"{'watertight' if mesh.watertight else 'not watertight'} -> {output}; "
            f"{stages}"
        )
    return 0


def _picture(png: Path, args: argparse.Namespace, mesh, result) -> None:
    """The reconstructed mesh shaded, with the samples on it where ``--png-samples`` asks."""
    import numpy as np

    from ..render.figures import render_samples_png

    points = result.points if args.png_samples else np.empty((0, 3))
    what = f", {result.n} samples" if args.png_samples else ""
    render_samples_png(
        png,
        points,
        result.normals if args.png_samples else None,
        vertices=mesh.vertices,
        faces=mesh.faces,
        view=args.view,
        title=f"{args.output.name}: {len(mesh.faces)} faces{what}",
    )
