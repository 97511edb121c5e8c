"""``surfwbn abstract POINTS.csv --label-column C -o OUT.csv``: scatterplot abstraction (Fig. 17)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..progress import stage
from ._common import Progress, add_sampler_options, check_png, config_from_args
from ._parser import counts, ratio

__all__ = ["add_parser", "run"]


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``abstract`` on the subcommand table ``commands``."""
    from ..apps.presets import ABSTRACTION_CONFIG

    abstract = commands.add_parser(
        "abstract",
        help="reduce a multi-class 2D scatter to blue-noise representatives per class",
        description="Multi-class scatterplot abstraction: each class's own points are its target; "
        "its representatives follow its distribution and the union is blue noise (less overdraw).",
    )
    abstract.add_argument("points", type=Path, help="CSV file with a header row")
    abstract.add_argument("--label-column", required=True, help="the column holding each point's class")
    abstract.add_argument("--x-column", default="x", help="x coordinate column (default x)")
    abstract.add_argument("--y-column", default="y", help="y coordinate column (default y)")
    amount = abstract.add_mutually_exclusive_group()
    amount.add_argument(
        "-n", "--count", type=counts, help="representatives: one count for every class, or one per class"
    )
    amount.add_argument(
        "--fraction", type=ratio, help="fraction of each class's points to keep (default 1/30, as in Fig. 17)"
    )
    abstract.add_argument("-o", "--output", type=Path, required=True, help="CSV file of representatives")
    abstract.add_argument("--png", type=Path, help="also write a before/after PNG")
    add_sampler_options(abstract, base=ABSTRACTION_CONFIG)


def run(args: argparse.Namespace) -> int:
    """Run ``surfwbn abstract``; returns the exit status."""
    import numpy as np

    from ..apps.abstract import ABSTRACTION_CONFIG, abstract_scatter, representative_counts
    from ..exchange.atomic import outputs
    from ..exchange.paths import check_suffix
    from ..exchange.scatter import load_scatter_csv, save_scatter_csv
    from ..render.applications import render_abstraction_png

    output = check_suffix(args.output, (".csv",), "output")
    png = check_png(args.png)
    config = config_from_args(args, base=ABSTRACTION_CONFIG)
    # both outputs checked and reserved before the points are read; neither appears on a failure
    with outputs({"output": output, "--png picture": png}):
        points, labels, names = load_scatter_csv(args.points, args.label_column, args.x_column, args.y_column)
        fraction = args.fraction if args.fraction is not None or args.count is not None else 1 / 30
        sizes = np.bincount(labels)
        wanted = representative_counts(sizes, args.count, fraction, names=names)
        start = time.perf_counter()
        with Progress(config.iteration_cap(len(names)), quiet=args.quiet) as progress:
            abstraction = abstract_scatter(
                points, labels, list(wanted), config=config, seed=args.seed, callback=progress.update
            )
        save_scatter_csv(
            output,
            abstraction.points,
            abstraction.classes,
            names,
            header=(args.x_column, args.y_column, args.label_column),
        )
        if png is not None:
            stage("rendering")(render_abstraction_png)(
                png, points, labels, abstraction.points, abstraction.classes, names
            )
    if not args.quiet:
        kept = ", ".join(f"{name} {n}/{s}" for name, n, s in zip(names, wanted, sizes, strict=True))
        print(
            f"{len(abstraction.points)} representatives of {len(points)} points ({kept}) in "
            f"{time.perf_counter() - start:.2f} s, {abstraction.result.iterations} iterations -> {output}"
            + (f", {png}" if png else "")
        )
    return 0
