"""Argument types and the parser class shared by the subcommands."""

from __future__ import annotations

import argparse
import difflib
import re
import sys
from fractions import Fraction
from pathlib import Path

from ..progress import IterationBar


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2.

    A misspelt command, option or choice gets the closest valid one suggested
    (:func:`difflib.get_close_matches`): ``unknown command 'sampel'; did you mean 'sample'?``.
    """

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        self._argv = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {_with_suggestion(self, message)}\n")


def _close(word: str, candidates) -> str:
    # "; did you mean 'x'?" for the candidate closest to word, or "" when none is close
    match = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean {match[0]!r}?" if match else ""


def _with_suggestion(parser: argparse.ArgumentParser, message: str) -> str:
    # argparse's message with the closest valid command, choice or option appended
    choice = re.search(r"invalid choice: '?([^' ]*)'? \(choose from (.*)\)", message)
    if choice is not None:
        word, options = choice.group(1), [c.strip(" '") for c in choice.group(2).split(",")]
        commands = _commands_of(parser)
        if commands is not None and set(options) == set(commands):
            return f"unknown command {word!r}" + (
                _close(word, options) or f" (choose from {', '.join(options)})"
            )
        return message + _close(word, options)
    if message.startswith("unrecognized arguments:"):
        known = _option_strings(parser)
        for token in message.split(":", 1)[1].split():
            hint = _close(token.split("=", 1)[0], known) if token.startswith("-") else ""
            if hint:
                return message + hint
    return message


def _commands_of(parser: argparse.ArgumentParser) -> dict | None:
    # the subcommand table of a parser, or None without subcommands
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return None


def _option_strings(parser: argparse.ArgumentParser) -> list[str]:
    # the long options of a parser and of the subcommand named on its command line
    known = list(parser._option_string_actions)
    commands = _commands_of(parser) or {}
    chosen = next((commands[word] for word in getattr(parser, "_argv", ()) if word in commands), None)
    if chosen is not None:
        known += list(chosen._option_string_actions)
    return [option for option in known if option.startswith("--")]


def version_text() -> str:
    """``surfwbn X.Y.Z``: the installed package's version, for ``--version``."""
    from .._version import package_version

    return f"surfwbn {package_version()}"


def ratio(text: str) -> float:
    try:
        value = float(Fraction(text))
    except (ValueError, ZeroDivisionError):
        raise argparse.ArgumentTypeError(f"expected a number or a fraction like 1/10, got {text!r}") from None
    return value


def seed(text: str) -> int:
    """A random seed from the command line: an integer >= 0 (numpy's generators take no other)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


def counts(text: str) -> list[int]:
    try:
        return [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an integer or integers like 1000,1000, got {text!r}"
        ) from None


def floats(text: str) -> list[float]:
    try:
        return [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers like 1,1,2, got {text!r}") from None


class Progress(IterationBar):
    """A tqdm bar on stderr driven by the sampler's callback; silent when ``quiet``.

    Use as a context manager; pass :meth:`update` as the sampler's ``callback``. The stage
    lines of the set-up come from the handler :func:`surfwbn.cli.main` attaches
    (:func:`surfwbn._progress.stage_lines`).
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
    None): the settings :func:`sampler_config` starts from when an option is not given.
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

    A comma list such as ``1000,1000`` gives one count per class (:func:`counts`); ``aliases``
    are older names of the option that still work.
    """
    parser.add_argument(
        "-n", "--count", *aliases, dest="count", type=counts, required=True, metavar="N", help=help
    )


def add_metric_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--metric``, the distance of the transport cost (``SamplerConfig.metric``)."""
    parser.add_argument(
        "--metric",
        choices=("euclidean", "geodesic"),
        help="distance of the cost: straight line (default, with the crease correction) or along the mesh",
    )


def sampler_config(args: argparse.Namespace, base=None):
    """The SamplerConfig of the options of :func:`add_sampler_options` (and ``--metric``), over ``base``."""
    import dataclasses

    from ..sampler import SamplerConfig

    names = ("eps", "max_iter", "metric")
    overrides = {name: getattr(args, name) for name in names if getattr(args, name, None) is not None}
    return dataclasses.replace(base or SamplerConfig(), **overrides)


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
    command's other outputs (:func:`surfwbn._atomic.outputs`)."""
    if path is None:
        return None
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"--png picture {path} must end in .png, not {path.suffix.lower() or '(none)'!r}")
    return path
