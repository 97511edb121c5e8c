"""Argument types and the parser class shared by the subcommands."""

from __future__ import annotations

import argparse
import sys
from fractions import Fraction


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def ratio(text: str) -> float:
    try:
        value = float(Fraction(text))
    except (ValueError, ZeroDivisionError):
        raise argparse.ArgumentTypeError(f"expected a number or a fraction like 1/10, got {text!r}") from None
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


class Progress:
    """A tqdm bar on stderr driven by the sampler's callback; silent when ``quiet``.

    Use as a context manager; pass :meth:`update` as the sampler's ``callback``.
    """

    def __init__(self, total: int, *, quiet: bool, desc: str = "sampling") -> None:
        self.total, self.quiet, self.desc = total, quiet, desc
        self.bar = None

    def update(self, state) -> None:
        if self.quiet:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, desc=self.desc, unit="it", file=sys.stderr)
        self.bar.update(1)
        self.bar.set_postfix(energy=f"{state.energy_history[-1]:.5f}", marginal=f"{state.marginal_error:.1e}")

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.close()


#: The seed of every sampling command unless ``--seed`` is given.
DEFAULT_SEED = 0


def add_sampler_options(
    parser: argparse.ArgumentParser,
    *,
    base=None,
    quiet_help: str = "no progress bar and no summary",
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
        "--seed", type=int, default=DEFAULT_SEED, help=f"random seed (default {DEFAULT_SEED})"
    )
    parser.add_argument(
        "--max-iter", type=int, help=f"cap on outer iterations (default {iterations_default})"
    )
    parser.add_argument("-q", "--quiet", action="store_true", help=quiet_help)


def sampler_config(args: argparse.Namespace, base=None):
    """The SamplerConfig of the options of :func:`add_sampler_options`, over ``base``."""
    import dataclasses

    from ..sampler import SamplerConfig

    overrides = {name: getattr(args, name) for name in ("eps", "max_iter") if getattr(args, name) is not None}
    return dataclasses.replace(base or SamplerConfig(), **overrides)


def check_png(path):
    """Check a ``--png`` path before any work (extension and folder)."""
    from ..io import check_suffix

    return None if path is None else check_suffix(path, (".png",), "--png picture")
