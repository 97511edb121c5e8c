"""Colour stippling (the paper's Section 5, Fig. 16): one class of dots per ink channel.

The image is decomposed into ink coverages: plain CMYK (cyan, magenta, yellow and black
after grey removal) or the paper's CMY-RGB-K model, which also prints the secondaries red
(magenta over yellow), green (cyan over yellow) and blue (cyan over magenta) as dots of
their own, so at most three inks cover any pixel. Each channel's coverage is a class
density on the image rectangle (aspect ratio kept, longer side 1); the dots per class
follow the channel's ink share, and all dots have the same size, so the union of the
classes (equal masses, :attr:`~surfwbn.transport.classes.ClassSpec.equal_sizes`) follows the total
coverage and is blue noise too.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._validate import positive_int
from ..mesh.surface import planar_rectangle
from ..sampler import SamplerConfig, SampleResult, SamplerState, SeedLike, sample_surface
from ..transport.classes import class_spec
from ..transport.density import raster_density
from .presets import MODELS

__all__ = ["MODELS", "InkChannels", "Stippling", "decompose", "ink_counts", "stipple_image"]


@dataclass(frozen=True)
class InkChannels:
    """An image decomposed into ink coverages.

    Attributes
    ----------
    names : tuple of str
        The channels, in the order of :data:`MODELS`.
    colours : (k, 3) float array
        RGB colour of each channel's dots.
    coverage : (k, rows, cols) float array
        Fraction of each pixel the channel's ink covers, in [0, 1], row 0 at the top.
    """

    names: tuple[str, ...]
    colours: np.ndarray
    coverage: np.ndarray

    def ink(self) -> np.ndarray:
        """Total ink of each channel (sum of its coverage), shape (k,)."""
        return self.coverage.sum(axis=(1, 2))


def decompose(rgb: np.ndarray, model: str = "rgb-cmyk-k") -> InkChannels:
    """Ink coverages of an RGB image under a colour model.

    With ``a = 1 - rgb`` the cyan, magenta and yellow amounts, black is
    ``k = min(a)`` and the rest ``a' = a - k`` (grey removal). CMYK prints a' and k.
    CMY-RGB-K prints each overlap of two inks as a secondary (red = min(m', y'),
    green = min(c', y'), blue = min(c', m'); at most one is non-zero, since one of a' is
    zero) and the remainders c' - green - blue, m' - red - blue, y' - red - green as
    primaries; its coverages sum to 1 - min(rgb), the pixel's darkness.

    Parameters
    ----------
    rgb : (rows, cols, 3) float array
        Colours in [0, 1].
    model : {"rgb-cmyk-k", "cmyk"}

    Returns
    -------
    InkChannels

    Examples
    --------
    >>> orange = np.array([[[1.0, 0.5, 0.0]]])
    >>> channels = decompose(orange)
    >>> {name: float(c[0, 0]) for name, c in zip(channels.names, channels.coverage) if c.max() > 0}
    {'yellow': 0.5, 'red': 0.5}
    """
    if model not in MODELS:
        raise ValueError(f"unknown colour model {model!r} (expected one of {', '.join(MODELS)})")
    rgb = np.asarray(rgb, dtype=np.float64)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"an RGB image must have shape (rows, cols, 3), got {rgb.shape}")
    amounts = 1.0 - np.clip(rgb, 0.0, 1.0)
    black = amounts.min(axis=2)
    c, m, y = np.moveaxis(amounts - black[..., None], 2, 0)
    if model == "cmyk":
        coverage = [c, m, y, black]
    else:
        red, green, blue = np.minimum(m, y), np.minimum(c, y), np.minimum(c, m)
        coverage = [c - green - blue, m - red - blue, y - red - green, red, green, blue, black]
    names, colours = zip(*MODELS[model], strict=True)
    return InkChannels(
        names=tuple(names),
        colours=np.array(colours),
        coverage=np.clip(np.array(coverage), 0.0, 1.0),
    )


def ink_counts(ink: np.ndarray, n: int) -> np.ndarray:
    """Split ``n`` dots over channels in proportion to their ink (largest remainders).

    Parameters
    ----------
    ink : (k,) float array
        Non-negative, not all zero.
    n : int

    Returns
    -------
    (k,) int array
        Summing to ``n``; each within one dot of ``n * ink / ink.sum()``.

    Examples
    --------
    >>> ink_counts(np.array([1.0, 1.0, 1.0]), 10).tolist()
    [4, 3, 3]
    """
    n = positive_int(n, "n")
    ink = np.asarray(ink, dtype=np.float64)
    if ink.sum() <= 0:
        raise ValueError("the image has no ink: it is white everywhere")
    exact = n * ink / ink.sum()
    counts = np.floor(exact).astype(np.int64)
    order = np.argsort(-(exact - counts), kind="stable")
    counts[order[: n - counts.sum()]] += 1
    return counts


@dataclass(frozen=True)
class Stippling:
    """Coloured dots on an image's rectangle.

    Attributes
    ----------
    points : (N, 2) float array
        Dot centres in the rectangle [0, width] x [0, height], y up, class by class.
    classes : (N,) int array
        Index into ``names`` of each dot's channel.
    names : tuple of str
        The channels that got dots (channels without ink are dropped).
    colours : (k, 3) float array
        RGB of each channel's dots.
    ink_share : (k,) float array
        Each channel's share of the image's ink (sums to 1).
    width, height : float
        The rectangle (longer side 1).
    dot_radius : float
        Radius of every dot, in the rectangle's units: a dot of this radius per
        1 / density covers the pixel's ink coverage, sqrt(ink area / (pi N)) times the
        requested scale.
    result : SampleResult
        The sampler's result.
    """

    points: np.ndarray
    classes: np.ndarray
    names: tuple[str, ...]
    colours: np.ndarray
    ink_share: np.ndarray
    width: float
    height: float
    dot_radius: float
    result: SampleResult

    @property
    def counts(self) -> np.ndarray:
        """Dots per class, shape (k,)."""
        return np.bincount(self.classes, minlength=len(self.names))


def stipple_image(
    rgb: np.ndarray,
    n: int,
    *,
    model: str = "rgb-cmyk-k",
    dot_scale: float = 1.0,
    config: SamplerConfig | None = None,
    seed: SeedLike = 0,
    callback: Callable[[SamplerState], None] | None = None,
) -> Stippling:
    """Colour stippling of an image with ``n`` dots (Fig. 16).

    Parameters
    ----------
    rgb : (rows, cols, 3) float array
        The image, RGB in [0, 1], row 0 at the top (:func:`surfwbn.exchange.images.read_image`).
    n : int
        Dots in all.
    model : {"rgb-cmyk-k", "cmyk"}
        Colour model (:func:`decompose`).
    dot_scale : float
        Dot radius relative to the radius that reproduces the coverage.
    config : SamplerConfig, optional
    seed : None, int >= 0 or numpy.random.Generator
        0 by default, so that the same call gives the same output; None draws a fresh seed.
    callback : callable, optional
        Called with the sampler state after every iteration.

    Returns
    -------
    Stippling

    Raises
    ------
    ValueError
        An unknown model, an image that is white everywhere, a bad ``n``.

    Examples
    --------
    >>> image = np.ones((20, 40, 3)); image[:, :20] = [0.0, 1.0, 1.0]; image[:, 20:] = 0.0
    >>> dots = stipple_image(image, 60, model="cmyk", seed=0, config=SamplerConfig(max_iter=5))
    >>> dict(zip(dots.names, dots.counts.tolist())), dots.width, dots.height
    ({'cyan': 30, 'black': 30}, 1.0, 0.5)
    """
    channels = decompose(rgb, model)
    ink = channels.ink()
    counts = ink_counts(ink, n)
    keep = np.flatnonzero(counts > 0)
    rows, cols = channels.coverage.shape[1:]
    width, height = cols / max(rows, cols), rows / max(rows, cols)
    surface = planar_rectangle(width, height)
    densities = [raster_density(channels.coverage[c], width, height) for c in keep]
    spec = class_spec([int(counts[c]) for c in keep], equal_sizes=True)
    result = sample_surface(surface, spec, config, density=densities, seed=seed, callback=callback)
    ink_area = ink.sum() * (width * height) / (rows * cols)
    return Stippling(
        points=result.points[:, :2],
        classes=result.classes,
        names=tuple(channels.names[c] for c in keep),
        colours=channels.colours[keep],
        ink_share=ink[keep] / ink.sum(),
        width=width,
        height=height,
        dot_radius=float(dot_scale * np.sqrt(ink_area / (np.pi * n))),
        result=result,
    )
