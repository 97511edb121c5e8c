"""The options the sampling commands share, and how their values become the API's arguments."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..progress import IterationBar
from ._parser import counts, seed

__all__ = [
    "Progress",
    "note_compile",
    "DEFAULT_SEED",
    "add_sampler_options",
    "add_count_option",
    "add_metric_option",
    "SETTINGS",
    "config_from_args",
    "density_from_args",
    "add_view_option",
    "samples_picture",
    "check_png",
]


class Progress(IterationBar):
    """A tqdm bar on stderr driven by the sampler's callback; silent when ``quiet``.

    Use as a context manager; pass :meth:`update` as the sampler's ``callback``. The stage
    lines of the set-up come from the handler :func:`surfwbn.cli.main` attaches
    (:func:`surfwbn.progress.stage_lines`).
    """


def note_compile(*, quiet: bool) -> None:
    """One line on stderr before a run that compiles the kernels (numba's cache of them is absent).

    The first run after an install without ``make setup`` compiles them for about 10 s in
    silence otherwise; the check reads the cache without compiling.
    """
    from ..kernels import kernels_cached

    if not quiet and not kernels_cached():
        print("surfwbn: compiling surfwbn's kernels once, about 10 s", file=sys.stderr)


#: The seed of every sampling command unless ``--seed`` is given.
DEFAULT_SEED = 0


def add_sampler_options(
    parser: argparse.ArgumentParser,
    *,
    base=None,
    quiet_help: str = "print nothing but errors: no stage lines, progress bar or summary",
) -> None:
    """The sampler settings every sampling command takes: ``--eps``, ``--seed``, ``--max-iter``, ``-q``.

    The help texts give the defaults of ``base`` (a SamplerConfig, ``SamplerConfig()`` when
    None): the settings :func:`config_from_args` starts from when an option is not given.
    """
    from ..sampler import PLANAR_EPS, SURFACE_EPS, SamplerConfig

    base = base or SamplerConfig()
    if base.eps is not None:
        eps_default = f"{base.eps:g}"
    else:
        eps_default = f"{SURFACE_EPS:g} on a surface, {PLANAR_EPS:g} on the plane"
    if base.max_iter is not None:
        iterations_default = f"{base.max_iter}"
    else:
        iterations_default = f"{base.iteration_cap(1)}, or {base.iteration_cap(2)} with several classes"
    parser.add_argument(
        "--eps", type=float, help=f"entropic regularisation relative to area/n (default {eps_default})"
    )
    parser.add_argument(
        "--seed", type=seed, default=DEFAULT_SEED, help=f"random seed (default {DEFAULT_SEED})"
    )
    parser.add_argument(
        "--max-iter", type=int, help=f"cap on outer iterations (default {iterations_default})"
    )
    parser.add_argument("-q", "--quiet", action="store_true", help=quiet_help)


def add_count_option(parser: argparse.ArgumentParser, help: str, *aliases: str) -> None:
    """Add ``-n``/``--count``, the number of samples (or objects) of a command, into ``args.count``.

    A comma list such as ``1000,1000`` gives one count per class (:func:`counts`), which the
    help says after ``help``; ``aliases`` are older names of the option that still work.
    """
    parser.add_argument(
        "-n",
        "--count",
        *aliases,
        dest="count",
        type=counts,
        required=True,
        metavar="N",
        help=f"{help}; commas separate classes, so write 10000, not 10,000",
    )


def add_metric_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--metric``, the distance of the transport cost (``SamplerConfig.metric``)."""
    parser.add_argument(
        "--metric",
        choices=("euclidean", "geodesic"),
        help="distance of the cost: straight line (default, with the crease correction) or along the mesh",
    )


#: The sampler settings a command's options set, by the options' names (``--max-iter`` sets
#: ``max_iter``); a command has those it registers.
SETTINGS = ("eps", "max_iter", "quad_ratio", "theta", "metric", "projection", "feature_angle", "min_distance")
#: The settings whose 0 on the command line means none (None in ``SamplerConfig``).
ZERO_IS_NONE = ("feature_angle", "min_distance")


def config_from_args(args: argparse.Namespace, base=None):
    """The SamplerConfig the options ask for: those given, over ``base``.

    ``base`` defaults to the ``--quality`` preset where the command has that option, else
    ``SamplerConfig()``. The values are checked by ``SamplerConfig`` alone.
    """
    import dataclasses

    from ..sampler import QUALITIES, SamplerConfig

    if base is None:
        base = QUALITIES[args.quality] if getattr(args, "quality", None) else SamplerConfig()
    overrides = {}
    for name in SETTINGS:
        value = getattr(args, name, None)
        if value is not None:
            overrides[name] = None if name in ZERO_IS_NONE and value == 0 else value
    return dataclasses.replace(base, **overrides)


def density_from_args(args: argparse.Namespace, n_classes: int):
    """The target density ``--density`` or ``--density-image`` asks for, or None for uniform."""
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


def add_view_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--view``, the side a ``--png`` picture shows (:data:`surfwbn.render.VIEWS`)."""
    from ..render.views import VIEWS

    parser.add_argument(
        "--view",
        choices=VIEWS,
        default="auto",
        help="the side the picture shows, y up: front (from +z), back, side (from +x), top, iso (the "
        "front turned and tilted) or auto (the default: iso from the larger face of the bounding box)",
    )


def samples_picture(png, name: str, points, normals, classes, surface, *, square: bool, view: str) -> None:
    """Write the ``--png`` picture of samples on their surface (a rendering stage), as
    ``sample`` and ``analyze`` draw them: coloured by class, titled ``<name>: <n> samples``."""
    from ..progress import stage
    from ..render.figures import render_samples_png
    from ..render.scene import surface_geometry

    stage("rendering")(render_samples_png)(
        png,
        points,
        normals,
        classes=classes,
        planar=square,
        title=f"{name}: {len(points)} samples",
        view=view,
        **surface_geometry(surface),
    )


def check_png(path):
    """Check a ``--png`` path's extension before any work; its folder is checked with the
    command's other outputs (:func:`surfwbn.exchange.atomic.outputs`)."""
    if path is None:
        return None
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"--png picture {path} must end in .png, not {path.suffix.lower() or '(none)'!r}")
    return path
