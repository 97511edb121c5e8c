"""``surfwbn sample MESH -n N -o OUT``: blue-noise samples on a mesh, a point cloud or the unit square."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..progress import stage
from ._common import (
    Progress,
    add_count_option,
    add_metric_option,
    add_sampler_options,
    add_view_option,
    check_png,
    floats,
    note_compile,
    ratio,
    samples_picture,
)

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


def _config_from(args: argparse.Namespace):
    """The sampler settings the options ask for (those of ``--quality`` where an option is not given)."""
    import dataclasses

    from ..sampler import QUALITIES

    overrides = {
        name: value
        for name, value in (
            ("eps", args.eps),
            ("max_iter", args.max_iter),
            ("quad_ratio", args.quad_ratio),
            ("theta", args.theta),
            ("metric", args.metric),
            ("projection", args.projection),
        )
        if value is not None
    }
    if args.feature_angle is not None:
        if not 0 <= args.feature_angle < 180:
            raise ValueError(
                f"--feature-angle must lie in [0, 180) degrees (0: none), got {args.feature_angle:g}"
            )
        overrides["feature_angle"] = None if args.feature_angle == 0 else args.feature_angle
    if args.min_distance is not None:
        if not 0 <= args.min_distance < 1:
            raise ValueError(
                f"--min-distance must lie in [0, 1) spacings (0: none), got {args.min_distance:g}"
            )
        overrides["min_distance"] = None if args.min_distance == 0 else args.min_distance
    return dataclasses.replace(QUALITIES[args.quality], **overrides)


def _density_from(args: argparse.Namespace, n_classes: int):
    """The target density the options ask for, or None for uniform."""
    from ..api import image_density
    from ..exchange.meshes import load_vertex_density

    if args.density is not None and args.density_image is not None:
        raise ValueError("give either --density or --density-image, not both")
    if args.density_image is not None and not args.square:
        raise ValueError("--density-image applies to --square only; use --density with a mesh")
    if args.density_image is not None:
        return image_density(args.density_image)
    if args.density is not None:
        return load_vertex_density(args.density, args.mesh, n_classes)
    return None


def _surface_from(args: argparse.Namespace):
    """The surface to sample and its name for the summary: the square, the mesh or the bundled one."""
    from ..exchange.meshes import bundled_mesh_path, load_surface
    from ..mesh.surface import unit_square
    from ..pointcloud import PointSurface

    if args.square:
        return unit_square(), "unit square"
    mesh = args.mesh if args.mesh is not None else bundled_mesh_path()
    with stage(f"reading {mesh}"):
        surface = load_surface(mesh, points=args.points)
    if isinstance(surface, PointSurface) and not args.quiet:
        notes = [f"point cloud of {surface.size} points"]
        if surface.duplicates_removed:
            notes.append(f"{surface.duplicates_removed} duplicates removed")
        if surface.outliers_removed:
            notes.append(f"{surface.outliers_removed} outliers removed")
        notes.append("normals estimated" if surface.normals_estimated else "normals read")
        print(f"{mesh}: " + ", ".join(notes), file=sys.stderr)
    return surface, str(mesh)


def run(args: argparse.Namespace) -> int:
    """Run ``surfwbn sample``; returns the exit status."""
    from ..api import sample
    from ..exchange.atomic import outputs
    from ..exchange.samples import check_output_path, save_samples
    from ..transport.classes import class_spec

    if args.square and args.mesh is not None:
        raise ValueError("give either a mesh or --square, not both")
    if args.square and args.points:
        raise ValueError("--points reads a file: give a point cloud instead of --square")
    output = check_output_path(args.output)
    png = check_png(args.png)
    config = _config_from(args)
    spec = class_spec(
        args.count, combos=args.combos, weights=args.weights, random_weights=args.random_weights
    )
    # every output checked and reserved before any reading or sampling; none appears on a failure
    with outputs({"output": output, "--png picture": png}):
        density = _density_from(args, spec.n_classes)
        surface, source = _surface_from(args)

        note_compile(quiet=args.quiet)
        start = time.perf_counter()
        with Progress(config.iteration_cap(spec.n_classes), quiet=args.quiet) as progress:
            result = sample(
                surface,
                spec,
                density=density,
                config=config,
                seed=args.seed,
                callback=progress.update,
            )
        # the file sampled as an absolute path, so that `surfwbn analyze` finds it from anywhere
        settings = dict(result.settings(), source=source if args.square else str(Path(source).resolve()))
        classes = result.classes if spec.n_classes > 1 else None
        save_samples(
            output, result.points, result.normals, result.face_index, classes=classes, settings=settings
        )
        if args.png is not None:
            samples_picture(
                args.png,
                Path(source).name,
                result.points,
                result.normals,
                classes,
                surface,
                square=args.square,
                view=args.view,
            )
    if not args.quiet:
        status = "converged" if result.converged else "iteration cap"
        extras = [f"{int(result.on_features.sum())} on feature lines"] if result.on_features.any() else []
        if result.separated:
            extras.append(f"{result.separated} pushed apart")
        if result.dropped_faces:
            share = result.dropped_area / (result.area + result.dropped_area)
            extras.append(f"{result.dropped_faces} degenerate faces dropped ({share:.2g} of the area)")
        print(
            f"{result.n} samples on {source} in {time.perf_counter() - start:.2f} s, "
            f"{result.iterations} iterations ({status}), energy {result.energy_history[-1]:.5f}"
            + "".join(f", {extra}" for extra in extras)
            + f" -> {output}"
            + (f", {args.png}" if args.png is not None else "")
        )
    return 0
