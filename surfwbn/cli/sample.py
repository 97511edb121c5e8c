"""``surfwbn sample MESH -n N -o OUT``: blue-noise samples on a mesh, a point cloud or the unit square."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from ._common import (
    Progress,
    add_count_option,
    add_metric_option,
    add_sampler_options,
    add_view_option,
    check_png,
    config_from_args,
    density_from_args,
    note_compile,
    samples_picture,
)
from ._parser import floats, ratio

__all__ = ["add_parser", "run"]


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``sample`` on the subcommand table ``commands``."""
    from fractions import Fraction

    from ..sampler import QUALITIES, SamplerConfig

    defaults = SamplerConfig()
    sample = commands.add_parser(
        "sample",
        help="put exactly N blue-noise samples on a mesh or a point cloud",
        description="Put exactly N blue-noise samples on the surface of a mesh or a point cloud "
        "(its MLS surface), or on the unit square.",
    )
    sample.add_argument(
        "mesh",
        nargs="?",
        type=Path,
        help="mesh file (OBJ, PLY, STL, OFF, GLB) or point cloud (PLY or OBJ without faces, PCD, XYZ); "
        "the bundled 'spot' if omitted",
    )
    sample.add_argument("--square", action="store_true", help="sample the planar unit square (z = 0) instead")
    sample.add_argument(
        "--points", action="store_true", help="read the file as a point cloud even if it has faces"
    )
    sample.add_argument(
        "--projection",
        choices=("closest", "mls"),
        help="back onto the surface by closest point (meshes, the default) or MLS (point clouds, always)",
    )
    add_count_option(sample, "number of samples, or per class: 1000,1000")
    sample.add_argument(
        "--combos",
        default="union",
        help="combined classes: union (default), all (every subset), none, or a list like 0+1,1+2",
    )
    sample.add_argument(
        "--weights", type=floats, help="weight per measure, classes then combos, e.g. 1,1,2 (normalised)"
    )
    sample.add_argument(
        "--random-weights", action="store_true", help="random factors r_i on the weights (Eq. 16)"
    )
    sample.add_argument(
        "--density",
        help="target density: a .npy of one value per mesh vertex, (n_v,) for all classes or (k, n_v); "
        "or the name of a vertex property of the PLY mesh (names separated by commas: one per class)",
    )
    sample.add_argument(
        "--density-image", type=Path, help="with --square: a grayscale image, dark = dense (stippling)"
    )
    sample.add_argument(
        "-o", "--output", type=Path, required=True, help="output file: .npz, .ply, .xyz, .csv, .pcd or .vtp"
    )
    add_sampler_options(sample)
    fast = QUALITIES["fast"]
    sample.add_argument(
        "--quality",
        choices=tuple(QUALITIES),
        default="default",
        help="settings the other options start from: default, or fast (n/m "
        f"{Fraction(fast.quad_ratio).limit_denominator()}, {fast.max_iter} iterations; about half the "
        "time, slightly less regular)",
    )
    quad_ratio = Fraction(defaults.quad_ratio).limit_denominator()
    sample.add_argument(
        "--quad-ratio", type=ratio, help=f"sampling ratio n/m, e.g. {quad_ratio} (the default)"
    )
    sample.add_argument(
        "--theta",
        type=float,
        help=f"barycentric step in (0, 2); above 1 over-relaxes (default {defaults.theta:g})",
    )
    add_metric_option(sample)
    sample.add_argument(
        "--feature-angle",
        type=float,
        help="mesh edges sharper than this many degrees hold a row of samples "
        f"(default {defaults.feature_angle:g}; 0: none)",
    )
    sample.add_argument(
        "--min-distance",
        type=float,
        help="push pairs closer than this many hexagonal spacings apart at the end "
        f"(default {defaults.min_distance:g}; 0: none)",
    )
    sample.add_argument("--png", type=Path, help="also write a PNG picture of the samples")
    add_view_option(sample)


def run(args: argparse.Namespace) -> int:
    """Run ``surfwbn sample``: the file (or the square) to :func:`surfwbn.sample`, the result
    to :meth:`~surfwbn.sampler.SampleResult.save`; returns the exit status."""
    from ..api import sample
    from ..exchange.atomic import outputs
    from ..exchange.meshes import bundled_mesh_path
    from ..exchange.samples import sample_path
    from ..mesh.surface import unit_square
    from ..transport.classes import class_spec

    if args.square and args.mesh is not None:
        raise ValueError("give either a mesh or --square, not both")
    if args.square and args.points:
        raise ValueError("--points reads a file: give a point cloud instead of --square")
    output, png = sample_path(args.output), check_png(args.png)
    config = config_from_args(args)
    spec = class_spec(
        args.count, combos=args.combos, weights=args.weights, random_weights=args.random_weights
    )
    mesh = None if args.square else (args.mesh if args.mesh is not None else bundled_mesh_path())
    name = "unit square" if mesh is None else str(mesh)
    # every output checked and reserved before any reading or sampling; none appears on a failure
    with outputs({"output": output, "--png picture": png}):
        density = density_from_args(args, spec.n_classes)
        note_compile(quiet=args.quiet)
        start = time.perf_counter()
        with Progress(config.iteration_cap(spec.n_classes), quiet=args.quiet) as progress:
            result = sample(
                unit_square() if mesh is None else mesh,
                spec,
                density=density,
                config=config,
                seed=args.seed,
                points=args.points,
                callback=progress.update,
            )
        if mesh is None:
            result = dataclasses.replace(result, source=name)
        result.save(output)
        if png is not None:
            classes = result.classes if spec.n_classes > 1 else None
            shown = (result.points, result.normals, classes, result.surface)
            samples_picture(png, Path(name).name, *shown, square=mesh is None, view=args.view)
    if not args.quiet:
        _summary(result, name, output, png, time.perf_counter() - start)
    return 0


def _summary(result, name: str, output: Path, png: Path | None, seconds: float) -> None:
    """What a run did, on stderr (a point cloud's clean-up) and stdout (the run)."""
    from ..pointcloud import PointSurface

    cloud = result.surface
    if isinstance(cloud, PointSurface):
        removed = [(cloud.duplicates_removed, "duplicates"), (cloud.outliers_removed, "outliers")]
        notes = [f"point cloud of {cloud.size} points", *(f"{k} {what} removed" for k, what in removed if k)]
        notes.append("normals estimated" if cloud.normals_estimated else "normals read")
        print(f"{name}: " + ", ".join(notes), file=sys.stderr)
    status = "converged" if result.converged else "iteration cap"
    extras = [f"{int(result.on_features.sum())} on feature lines"] if result.on_features.any() else []
    if result.separated:
        extras.append(f"{result.separated} pushed apart")
    if result.dropped_faces:
        share = result.dropped_area / (result.area + result.dropped_area)
        extras.append(f"{result.dropped_faces} degenerate faces dropped ({share:.2g} of the area)")
    print(
        f"{result.n} samples on {name} in {seconds:.2f} s, "
        f"{result.iterations} iterations ({status}), energy {result.energy_history[-1]:.5f}"
        + "".join(f", {extra}" for extra in extras)
        + f" -> {output}"
        + (f", {png}" if png is not None else "")
    )
