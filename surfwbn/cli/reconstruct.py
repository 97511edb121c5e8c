"""``surfwbn reconstruct SCAN -n N -o MESH``: a surface from a noisy scan through WBN samples."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ._common import Progress

__all__ = ["add_parser", "run"]


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``reconstruct`` on the subcommand table ``commands``."""
    parser = commands.add_parser(
        "reconstruct",
        help="reconstruct a mesh from a (noisy) point cloud through blue-noise samples",
        description="Sample a point cloud with Wasserstein blue noise (normals from its MLS surface), "
        "reconstruct with screened Poisson (open3d), trim the parts far from the data and small pieces.",
    )
    parser.add_argument("cloud", type=Path, help="point cloud (PLY or OBJ without faces, PCD, XYZ) or a mesh")
    parser.add_argument("-n", "--count", type=int, required=True, help="number of blue-noise samples")
    parser.add_argument(
        "-o", "--output", type=Path, required=True, help="mesh file: .ply, .obj, .off or .stl"
    )
    parser.add_argument("--depth", type=int, default=8, help="Poisson octree depth (default 8)")
    parser.add_argument(
        "--trim", type=float, default=0.05, help="drop vertices below this quantile of Poisson density"
    )
    parser.add_argument("--keep-samples", type=Path, help="also write the samples (.npz, .ply, .xyz, .csv)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress and no summary")


def run(args: argparse.Namespace) -> int:
    """Run ``surfwbn reconstruct``; returns the exit status."""

    from ..apps.reconstruction import poisson_reconstruct
    from ..io import check_mesh_output_path, check_output_path, load_surface, save_mesh, save_samples
    from ..pointcloud import PointSurface, make_point_surface
    from ..sampler import SamplerConfig, sample_surface

    def say(text: str) -> None:
        if not args.quiet:
            print(text, file=sys.stderr)

    output = check_mesh_output_path(args.output)
    if args.keep_samples is not None:
        check_output_path(args.keep_samples)
    if not 1 <= args.depth <= 16:
        raise ValueError(f"--depth must lie in [1, 16], got {args.depth}")
    if not 0 <= args.trim < 1:
        raise ValueError(f"--trim must lie in [0, 1), got {args.trim}")
    if args.count <= 0:
        raise ValueError(f"n must be a positive integer, got {args.count}")
    times = {}
    start = time.perf_counter()
    surface = load_surface(args.cloud)
    if not isinstance(surface, PointSurface):
        import numpy as np
        import trimesh

        count = max(8 * args.count, 20000)
        mesh = trimesh.Trimesh(surface.vertices, surface.faces, process=False)
        points, face = trimesh.sample.sample_surface(mesh, count, seed=args.seed)
        say(f"{args.cloud}: a mesh, sampled into a point cloud of {count} points first")
        surface = make_point_surface(points, surface.face_normals[np.asarray(face)])
    times["reading and normals"] = time.perf_counter() - start
    say(
        f"{args.cloud}: {surface.size} points ({surface.outliers_removed} outliers removed), normals "
        f"{'estimated' if surface.normals_estimated else 'read'}, {times['reading and normals']:.1f} s"
    )
    start = time.perf_counter()
    with Progress(SamplerConfig().iteration_cap(1), quiet=args.quiet) as progress:
        result = sample_surface(surface, args.count, seed=args.seed, callback=progress.update)
    times["sampling"] = time.perf_counter() - start
    say(f"poisson reconstruction at depth {args.depth}")
    mesh = poisson_reconstruct(result.points, result.normals, depth=args.depth, density_quantile=args.trim)
    times.update(mesh.seconds)
    save_mesh(output, mesh.vertices, mesh.faces)
    if args.keep_samples is not None:
        save_samples(args.keep_samples, result.points, result.normals, settings=result.settings())
    if not args.quiet:
        stages = ", ".join(f"{name} {value:.1f} s" for name, value in times.items())
        print(
            f"{len(mesh.faces)} faces in {mesh.components} piece(s) (Poisson gave {mesh.raw_faces} in "
            f"{mesh.raw_components}), {'watertight' if mesh.watertight else 'not watertight'} -> {output}; "
            f"{stages}"
        )
    return 0
