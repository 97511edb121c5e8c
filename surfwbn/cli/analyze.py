"""``surfwbn analyze SAMPLES... [--mesh MESH | --square]``: spacing statistics and spectra of point sets."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..progress import stage
from ._common import add_view_option, check_png, samples_picture

__all__ = ["add_parser", "run"]


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``analyze`` on the subcommand table ``commands``."""
    analyze = commands.add_parser(
        "analyze",
        help="spacing statistics and spectra of point sets",
        description="Spacing statistics (delta_min, delta_avg, same-sheet delta_avg, relative radius, Q6, "
        "capacity, coverage) and spectra of point sets: PSA-style radial power, nu_eff and Omega on the "
        "unit square, differential domain analysis (DDA) on a mesh. Per class and for the union.",
    )
    analyze.add_argument(
        "samples",
        nargs="+",
        type=Path,
        help="sample files: .npz, .ply, .xyz, .csv, .pcd, .vtp, or .npy of (n, 2), (n, 3) or (n, 6) points",
    )
    domain = analyze.add_mutually_exclusive_group()
    domain.add_argument("--mesh", type=Path, help="the mesh the samples lie on (OBJ, PLY, STL, OFF, GLB)")
    domain.add_argument("--square", action="store_true", help="the samples lie in the unit square (2D)")
    analyze.add_argument("--plot", type=Path, help="write a PNG: spectrum, radial mean, anisotropy per set")
    analyze.add_argument(
        "--png",
        type=Path,
        help="write a PNG of the samples on their surface, coloured by class (with several sample "
        "files, one each: PNG's name followed by _ and the sample file's stem)",
    )
    add_view_option(analyze)
    analyze.add_argument("--json", type=Path, help="write every statistic and curve as JSON")
    analyze.add_argument(
        "--adaptive",
        action="store_true",
        help="DDA for adaptive sampling: rescale by the local sample density",
    )
    analyze.add_argument(
        "--window", type=float, default=6.0, help="DDA neighbourhood radius in units of d_hex (default 6)"
    )
    analyze.add_argument(
        "-q", "--quiet", action="store_true", help="no stage lines and no table (with --json or --plot)"
    )


def _check_output(path: Path | None, suffix: str, flag: str) -> None:
    if path is None:
        return
    if path.suffix.lower() != suffix:
        raise ValueError(f"{flag} path must end in {suffix}, got {path}")


def _surface_for(path: Path, settings: dict, args, cache: dict):
    from ..exchange.meshes import load_surface
    from ..mesh.surface import unit_square

    if args.square:
        return "unit square", unit_square()
    if args.mesh is not None:
        key = str(args.mesh)
        if key not in cache:
            cache[key] = stage(f"reading {key}")(load_surface)(args.mesh)
        return key, cache[key]
    source = settings.get("source")
    if source == "unit square":
        return "unit square", unit_square()
    if isinstance(source, str) and Path(source).is_file():
        if source not in cache:
            cache[source] = stage(f"reading {source}")(load_surface)(source)
        return source, cache[source]
    raise ValueError(f"{path}: give --mesh MESH or --square (the file does not name a surface that exists)")


def _load(path: Path):
    import numpy as np

    from .._validate import points_array
    from ..exchange.samples import load_samples

    samples = load_samples(path)
    try:
        points = points_array(samples.points, "points")
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None
    if len(points) < 3:
        raise ValueError(f"{path}: need at least 3 points to analyse, got {len(points)}")
    classes = samples.classes
    if classes is not None and len(classes) != len(points):
        raise ValueError(f"{path}: {len(classes)} class labels for {len(points)} points")
    if classes is not None and len(np.unique(classes)) < 2:
        classes = None
    return samples, points, classes


def run(args: argparse.Namespace) -> int:
    """Run ``surfwbn analyze``; returns the exit status."""
    import numpy as np

    from ..exchange.atomic import outputs

    _check_output(args.plot, ".png", "--plot")
    _check_output(args.json, ".json", "--json")
    check_png(args.png)
    if not np.isfinite(args.window) or args.window <= 0:
        raise ValueError(f"--window must be a positive number, got {args.window}")
    pictures = picture_paths(args.png, args.samples)
    # every output checked before any reading; none appears unless all are written
    destinations = {"--json": args.json, "--plot picture": args.plot}
    destinations.update({f"--png picture {path}": path for path in pictures})
    with outputs(destinations):
        return _analyze(args, pictures)


def picture_paths(png: Path | None, samples: list[Path]) -> list[Path]:
    """The ``--png`` picture of each sample file: ``png`` itself for one file, else
    ``<png stem>_<sample stem>.png`` beside it (an error where two files share a stem)."""
    if png is None:
        return []
    if len(samples) == 1:
        return [png]
    paths = [png.with_name(f"{png.stem}_{sample.stem}.png") for sample in samples]
    if len(set(paths)) < len(paths):
        raise ValueError("--png: two sample files share a name; analyse them one at a time for pictures")
    return paths


def _analyze(args: argparse.Namespace, pictures: list[Path]) -> int:
    from ..analysis import (
        SUMMARY_COLUMNS,
        analyze_points,
        class_sets,
        local_density,
        make_domain,
        off_surface,
        summary_rows,
    )
    from ..exchange.atomic import atomic_write

    loaded = [(path, *_load(path)) for path in args.samples]
    cache: dict = {}
    results = []
    for path, samples, points, classes in loaded:
        source, surface = _surface_for(path, samples.settings, args, cache)
        square = source == "unit square"
        for name, subset in class_sets(points, classes):
            if len(subset) < 3:
                raise ValueError(f"{path}: {name} has {len(subset)} points; need at least 3")
        domain = make_domain(surface, len(points), square=square)
        off_surface(domain, points, str(path), source)
        sets = []
        for name, subset in class_sets(points, classes):
            density = local_density(subset) if args.adaptive and not square else None
            analyze = stage(f"analysis of {path} ({name})")(analyze_points)
            sets.append(analyze(subset, domain, name=name, density=density, window=args.window))
        results.append((path, source, sets))
        if pictures:
            png = pictures[len(results) - 1]
            samples_picture(
                png, path.name, points, samples.normals, classes, surface, square=square, view=args.view
            )

    rows = [row for path, _source, sets in results for row in summary_rows(path.name, sets)]
    widths = [max(len(r[i]) for r in [SUMMARY_COLUMNS, *rows]) for i in range(len(SUMMARY_COLUMNS))]
    for row in [SUMMARY_COLUMNS, *rows] if not args.quiet else []:
        print("  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip())

    if args.json is not None:
        document = {
            "files": [
                {
                    "file": str(path),
                    "surface": source,
                    "sets": [dict(result.summary(), curves=result.curves()) for result in sets],
                }
                for path, source, sets in results
            ]
        }
        with atomic_write(args.json) as handle:
            handle.write(json.dumps(document, indent=1, allow_nan=False).encode())
    if args.plot is not None:
        from ..render.spectra import render_analysis_png

        panels = [
            (f"{path.name}: {result.name}", result) for path, _source, sets in results for result in sets
        ]
        render_analysis_png(args.plot, panels)
    return 0
