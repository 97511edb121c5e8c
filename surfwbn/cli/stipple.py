"""``surfwbn stipple IMAGE -n N -o OUT.svg``: colour stippling of an image (Fig. 16)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..progress import stage
from ._common import Progress, add_sampler_options, check_png, config_from_args

__all__ = ["add_parser", "run"]


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``stipple`` on the subcommand table ``commands``."""
    from ..apps.presets import MODELS

    stipple = commands.add_parser(
        "stipple",
        help="colour stippling of an image: one blue-noise class of dots per ink",
        description="Colour stippling: one class of dots per ink channel of the image, dots per class "
        "following the ink share, each class and the union blue noise. Writes an SVG, the dots as .npz, "
        "and optionally a PNG.",
    )
    stipple.add_argument("image", type=Path, help="image file (PNG; JPEG with Pillow)")
    stipple.add_argument("-n", "--count", type=int, required=True, help="number of dots in all")
    stipple.add_argument("-o", "--output", type=Path, required=True, help="SVG file to write")
    stipple.add_argument("--png", type=Path, help="also write a rendered PNG")
    stipple.add_argument(
        "--points", type=Path, help="where to write the dots as .npz (default: the SVG's name with .npz)"
    )
    stipple.add_argument(
        "--model", choices=tuple(MODELS), default="rgb-cmyk-k", help="colour model (default rgb-cmyk-k)"
    )
    stipple.add_argument(
        "--dot-scale",
        type=float,
        default=1.0,
        help="dot radius relative to the one that gives the ink coverage",
    )
    add_sampler_options(stipple)


def run(args: argparse.Namespace) -> int:
    """Run ``surfwbn stipple``; returns the exit status."""
    import numpy as np

    from ..apps.stipple import stipple_image
    from ..exchange.atomic import outputs
    from ..exchange.images import read_image
    from ..exchange.paths import check_suffix
    from ..exchange.samples import save_arrays
    from ..render.applications import render_stippling_png, write_stippling_svg

    output = check_suffix(args.output, (".svg",), "output")
    points_path = check_suffix(args.points or args.output.with_suffix(".npz"), (".npz",), "--points file")
    png = check_png(args.png)
    if not args.dot_scale > 0:
        raise ValueError(f"--dot-scale must be positive, got {args.dot_scale}")
    config = config_from_args(args)
    # every output checked and reserved before the image is read; none appears on a failure
    with outputs({"output": output, "--points file": points_path, "--png picture": png}):
        rgb = read_image(args.image)
        start = time.perf_counter()
        with Progress(config.iteration_cap(7), quiet=args.quiet) as progress:
            dots = stipple_image(
                rgb,
                args.count,
                model=args.model,
                dot_scale=args.dot_scale,
                config=config,
                seed=args.seed,
                callback=progress.update,
            )
        colours = dots.colours[dots.classes]
        scale = float(max(rgb.shape[:2]))
        settings = dict(
            dots.result.settings(),
            source=str(Path(args.image).resolve()),
            model=args.model,
            channels=list(dots.names),
            dot_radius=dots.dot_radius,
        )
        arrays = dict(
            points=dots.points,
            classes=dots.classes,
            channels=np.array(dots.names),
            colours=dots.colours,
            ink_share=dots.ink_share,
            dot_radius=np.array(dots.dot_radius),
            extent=np.array([dots.width, dots.height]),
        )
        write_stippling_svg(
            output, dots.points, colours, dots.dot_radius, dots.width, dots.height, pixels_per_unit=scale
        )
        save_arrays(points_path, arrays, settings)
        if png is not None:
            stage("rendering")(render_stippling_png)(
                png, dots.points, colours, dots.dot_radius, dots.width, dots.height
            )
    if not args.quiet:
        shares = ", ".join(f"{name} {count}" for name, count in zip(dots.names, dots.counts, strict=True))
        print(
            f"{len(dots.points)} dots ({shares}) in {time.perf_counter() - start:.2f} s, "
            f"{dots.result.iterations} iterations -> {output}, {points_path}" + (f", {png}" if png else "")
        )
    return 0
