"""``surfwbn sample MESH -n N -o OUT``: blue-noise samples on a mesh, a point cloud or the unit square."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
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
        help="mesh file (OBJ, PLY, STL, OFF, GLB, glTF; its colours go to the samples) or point cloud "
        "(PLY or OBJ without faces, PCD, XYZ); the bundled 'spot' if omitted",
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
    sample.add_argument(
        "--json",
        type=Path,
        metavar="FILE",
        help="also write the run's summary and settings as JSON (written with the other outputs)",
    )
    add_view_option(sample)


def run(args: argparse.Namespace) -> int:
    """Run ``surfwbn sample``: the file (or the square) to :func:`surfwbn.sample`, the result
    to :meth:`~surfwbn.sampler.SampleResult.save`; returns the exit status."""
    from ..api import sample
    from ..exchange.atomic import atomic_write, outputs
    from ..exchange.meshes import bundled_mesh_path
    from ..exchange.samples import sample_path
    from ..mesh.surface import unit_square
    from ..transport.classes import class_spec

    if args.square and args.mesh is not None:
        raise ValueError("give either a mesh or --square, not both")
    if args.square and args.points:
        raise ValueError("--points reads a file: give a point cloud instead of --square")
    output, png = sample_path(args.output), check_png(args.png)
    if args.json is not None and args.json.suffix.lower() != ".json":
        raise ValueError(f"--json path must end in .json, got {args.json}")
    config = config_from_args(args)
    spec = class_spec(
        args.count, combos=args.combos, weights=args.weights, random_weights=args.random_weights
    )
    mesh = None if args.square else (args.mesh if args.mesh is not None else bundled_mesh_path())
    name = "unit square" if mesh is None else str(mesh)
    # every output checked and reserved before any reading or sampling; none appears on a failure
    with outputs({"output": output, "--png picture": png, "--json": args.json}):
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
        summary = run_summary(result, name, output, png, time.perf_counter() - start)
        if args.json is not None:
            with atomic_write(args.json) as handle:
                handle.write((json.dumps(summary, indent=1, allow_nan=False) + "\n").encode("utf-8"))
    if not args.quiet:
        _print_summary(summary)
    return 0


def run_summary(result, name: str, output: Path, png: Path | None, seconds: float) -> dict[str, object]:
    """What a run did, as the JSON of ``--json``: the summary line's facts and the settings.

    Keys: ``source``, ``outputs`` (``samples``, and ``png`` where written), ``n``,
    ``counts`` (per class), ``area``, ``seconds``, ``iterations``, ``converged``, ``stop_reason``,
    ``energy`` (the last) and ``energy_history``, ``feature_samples``, ``separated``,
    ``dropped_faces``, ``dropped_area``, ``colors`` (where the samples' colours come from:
    ``"mesh"``, ``"classes"`` or None), ``warnings``, ``point_cloud`` (a cloud's size and
    clean-up, or None) and ``settings`` (:meth:`SampleResult.settings`).
    """
    from ..pointcloud import PointSurface

    cloud = result.surface
    point_cloud = None
    if isinstance(cloud, PointSurface):
        point_cloud = {
            "points": cloud.size,
            "duplicates_removed": cloud.duplicates_removed,
            "outliers_removed": cloud.outliers_removed,
            "normals_estimated": cloud.normals_estimated,
        }
    colors = "mesh" if result.colors is not None else "classes" if result.spec.n_classes > 1 else None
    summary = {
        "source": name,
        "outputs": {"samples": str(output), **({"png": str(png)} if png is not None else {})},
        "n": result.n,
        "counts": list(result.spec.counts),
        "area": result.area,
        "seconds": seconds,
        "iterations": result.iterations,
        "converged": result.converged,
        "stop_reason": result.stop_reason,
        "energy": float(result.energy_history[-1]),
        "energy_history": [float(e) for e in result.energy_history],
        "feature_samples": int(result.on_features.sum()),
        "separated": result.separated,
        "dropped_faces": result.dropped_faces,
        "dropped_area": result.dropped_area,
        "colors": colors,
        "warnings": list(result.warnings),
        "point_cloud": point_cloud,
        "settings": result.settings(),
    }
    return _finite(summary)


def _finite(value: object) -> object:
    # the summary as strict JSON: NaN and infinities as null, other objects as text
    if isinstance(value, dict):
        return {str(key): _finite(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(item) for item in value]
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, (bool, int, str)):
        return value
    return str(value)


def _print_summary(summary: dict) -> None:
    """What a run did, on stderr (a point cloud's clean-up) and stdout (the run)."""
    cloud = summary["point_cloud"]
    if cloud is not None:
        removed = [(cloud["duplicates_removed"], "duplicates"), (cloud["outliers_removed"], "outliers")]
        notes = [
            f"point cloud of {cloud['points']} points",
            *(f"{k} {what} removed" for k, what in removed if k),
        ]
        notes.append("normals estimated" if cloud["normals_estimated"] else "normals read")
        print(f"{summary['source']}: " + ", ".join(notes), file=sys.stderr)
    counts = summary["counts"]
    extras = [f"{summary['feature_samples']} on feature lines"] if summary["feature_samples"] else []
    if summary["separated"]:
        extras.append(f"{summary['separated']} pushed apart")
    if summary["dropped_faces"]:
        share = summary["dropped_area"] / (summary["area"] + summary["dropped_area"])
        extras.append(f"{summary['dropped_faces']} degenerate faces dropped ({share:.2g} of the area)")
    classes = f" in {len(counts)} classes of {', '.join(map(str, counts))}" if len(counts) > 1 else ""
    outputs = summary["outputs"]
    print(
        f"{summary['n']} samples{classes} on {summary['source']} in {summary['seconds']:.2f} s, "
        f"{summary['stop_reason']}, energy {summary['energy']:.5f}"
        + "".join(f", {extra}" for extra in extras)
        + f" -> {outputs['samples']}"
        + (f", {outputs['png']}" if "png" in outputs else "")
    )
