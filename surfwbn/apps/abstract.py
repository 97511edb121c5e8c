"""Multi-class scatterplot abstraction (the paper's Section 5, Fig. 17).

A 2D scatter of k classes is reduced to a few representatives per class. Each class's
target is its own point set, with mass 1 / N_c on each of its N_c points (no continuous
density is fitted), and the union's the mean of the classes'. The representatives are the
Wasserstein blue-noise samples of these discrete measures: each class follows its own
distribution, and the union is blue noise, which removes the overdraw of the original plot.
The domain is the scatter's bounding rectangle; the samples are fitted on it with the
scatter points as the quadrature (:class:`~surfwbn.transport.classes.PointMeasures`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .._validate import positive_float
from ..mesh.surface import planar_rectangle
from ..sampler import SamplerConfig, SampleResult, SamplerState, SeedLike, config_for, sample_surface
from ..transport.classes import point_measures
from .presets import ABSTRACTION_CONFIG

__all__ = ["Abstraction", "abstract_scatter", "representative_counts", "point_effective_area"]


@dataclass(frozen=True)
class Abstraction:
    """Representatives of a multi-class scatter.

    Attributes
    ----------
    points : (n, 2) float array
        Representatives, in the scatter's coordinates, class by class.
    classes : (n,) int array
        Class of each, 0..k-1.
    class_sizes : (k,) int array
        Points per class in the input scatter.
    result : SampleResult
        The sampler's result (positions in the bounding rectangle's frame).
    offset : (2,) float array
        The scatter coordinates of the rectangle's corner (0, 0).
    """

    points: np.ndarray
    classes: np.ndarray
    class_sizes: np.ndarray
    result: SampleResult
    offset: np.ndarray

    @property
    def counts(self) -> tuple[int, ...]:
        """Representatives per class."""
        return tuple(int(c) for c in self.result.spec.counts)


def representative_counts(
    class_sizes: Sequence[int],
    counts: int | Sequence[int] | None = None,
    fraction: float | None = None,
    *,
    names: Sequence[str] | None = None,
) -> tuple[int, ...]:
    """Representatives per class: given counts, or a fraction of each class's points.

    Parameters
    ----------
    class_sizes : sequence of int
        Points per class N_c.
    counts : int or sequence of int, optional
        One count for every class, or one per class.
    fraction : float, optional
        In (0, 1): each class keeps round(fraction * N_c) points (at least 1). Exactly one
        of ``counts`` and ``fraction`` is given.
    names : sequence of str, optional
        Class names for the error messages (default: the indices).

    Returns
    -------
    tuple of int

    Raises
    ------
    ValueError
        Both or neither given; a count list of the wrong length; a count larger than its
        class's points.

    Examples
    --------
    >>> representative_counts([14880, 14130, 12600], fraction=1 / 30)
    (496, 471, 420)
    """
    sizes = np.asarray(class_sizes, dtype=np.int64)
    if (counts is None) == (fraction is None):
        raise ValueError("give either counts or a fraction of representatives")
    if fraction is not None:
        fraction = positive_float(fraction, "fraction")
        if fraction >= 1:
            raise ValueError(f"fraction must lie in (0, 1), got {fraction}")
        return tuple(max(int(round(fraction * s)), 1) for s in sizes)
    wanted = np.atleast_1d(np.asarray(counts))
    if wanted.size == 1:
        wanted = np.repeat(wanted, len(sizes))
    if wanted.size != len(sizes):
        raise ValueError(f"give one count for all classes or one per class ({len(sizes)}), got {wanted.size}")
    for c, (want, size) in enumerate(zip(wanted, sizes, strict=True)):
        if want <= 0:
            raise ValueError(f"counts must be positive, got {int(want)}")
        if want > size:
            c = c if names is None else repr(names[c])
            raise ValueError(
                f"class {c} has {size} points, fewer than the {int(want)} representatives asked for"
            )
    return tuple(int(w) for w in wanted)


def point_effective_area(points: np.ndarray, masses: np.ndarray, *, neighbours: int = 16) -> float:
    """The area a discrete measure on scattered points effectively covers, 1 / integral(rho^2).

    The counterpart of :func:`surfwbn.transport.classes.effective_area` for points that carry no
    area of their own.

    The density rho at each point is estimated from its k nearest other points, as the
    mass of the k - 1 nearest over the disc reaching the k-th (the unbiased k-nearest
    estimate), and integral(rho^2) = sum_j q_j rho(x_j). For points spread evenly over an
    area A the result is about A.

    Parameters
    ----------
    points : (m, 2) or (m, 3) float array
    masses : (m,) float array
        Non-negative, summing to 1.
    neighbours : int
        k of the estimate.

    Returns
    -------
    float
        In squared length units.
    """
    support = masses > 0
    points, masses = np.asarray(points)[support, :2], masses[support]
    k = min(neighbours, len(points) - 1)
    if k < 2:
        raise ValueError(f"the effective area needs at least 3 points with mass, got {len(points)}")
    distance, index = cKDTree(points).query(points, k=k + 1)
    density = masses[index[:, 1:-1]].sum(axis=1) / (
        np.pi * np.maximum(distance[:, -1], np.finfo(float).tiny) ** 2
    )
    return float(1.0 / (masses @ density))


def abstract_scatter(
    points: np.ndarray,
    labels: np.ndarray,
    counts: int | Sequence[int] | None = None,
    *,
    fraction: float | None = None,
    config: SamplerConfig | None = None,
    seed: SeedLike = 0,
    callback: Callable[[SamplerState], None] | None = None,
) -> Abstraction:
    """Blue-noise representatives of each class of a 2D scatter (Fig. 17).

    Class c's measure is mass 1 / N_c on each of its points; the union's is the mean of
    the classes'. ``config.eps`` is taken relative to the area per representative on the
    scatter's effective area (:func:`point_effective_area`), not its bounding box, so clusters
    in a mostly empty box are not blurred.

    Parameters
    ----------
    points : (m, 2) float array
        The scatter.
    labels : (m,) int array
        Class of each point, 0..k-1, every class present.
    counts : int or sequence of int, optional
        Representatives per class (see :func:`representative_counts`).
    fraction : float, optional
        Or the fraction of each class's points to keep.
    config : SamplerConfig, optional
        :data:`ABSTRACTION_CONFIG` if omitted.
    seed : None, int >= 0 or numpy.random.Generator
        0 by default, so that the same call gives the same output; None draws a fresh seed.
    callback : callable, optional
        Called with the sampler state after every iteration.

    Returns
    -------
    Abstraction

    Raises
    ------
    ValueError
        Non-finite points, labels that skip a class, a count larger than its class's
        points, or a scatter with no spread.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> xy, labels = rng.random((400, 2)), np.repeat([0, 1], 200)
    >>> abstraction = abstract_scatter(xy, labels, [20, 10], seed=0, config=SamplerConfig(max_iter=5))
    >>> abstraction.points.shape, np.bincount(abstraction.classes).tolist()
    ((30, 2), [20, 10])
    """
    targets = point_measures(points, labels)
    sizes = targets.support_sizes()
    wanted = representative_counts(sizes, counts, fraction)
    xy = targets.points[:, :2]
    low, high = xy.min(axis=0), xy.max(axis=0)
    extent = high - low
    if extent.min() <= 0:
        raise ValueError("the scatter has no spread in x or y")
    # a small margin keeps the rectangle's border off the outermost points
    pad = 0.01 * extent.max()
    low, extent = low - pad, extent + 2 * pad
    surface = planar_rectangle(float(extent[0]), float(extent[1]))
    shifted = dataclasses.replace(targets, points=targets.points - np.array([low[0], low[1], 0.0]))
    config = config or ABSTRACTION_CONFIG
    union = targets.masses.mean(axis=0)
    # the area estimate needs 3 points; with fewer, eps keeps its scale on the bounding box
    enough = np.count_nonzero(union > 0) >= 3
    scale = point_effective_area(shifted.points, union) / surface.area if enough else 1.0
    config = config_for(surface, config)
    fitted = dataclasses.replace(config, eps=config.eps * min(scale, 1.0))
    result = sample_surface(surface, list(wanted), fitted, targets=shifted, seed=seed, callback=callback)
    return Abstraction(
        points=result.points[:, :2] + low,
        classes=result.classes,
        class_sizes=sizes,
        result=result,
        offset=low,
    )
