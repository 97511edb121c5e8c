"""Classes of samples and the measures they are fitted to (the paper's Section 3.2).

k classes of n_0, ..., n_{k-1} samples are fitted at once to K measures: one per class and
one per *combined class* (a set of classes, by default the union of all). Each measure i
has members M_i, a weight lambda_i (the weights sum to 1), a target density on the
surface (the mean of its members' densities) and sample masses: a sample of class c in
measure i carries 1 / (|M_i| n_c), so that every member class holds an equal share of the
measure whatever its count (the paper's "different sizes", Section 4). With equal sizes
every sample of a combined class carries 1 / n_i instead and the combined density is the
count-weighted mean (equal dots, as in stippling).

The class measures are densities on the surface's quadrature, or, with
:class:`PointMeasures`, discrete measures on a given point set (a labelled scatter).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._validate import points_array, positive_int

__all__ = [
    "ClassSpec",
    "Measure",
    "PointMeasures",
    "class_spec",
    "parse_combos",
    "build_measures",
    "default_weights",
    "effective_area",
    "point_measures",
]


@dataclass(frozen=True)
class ClassSpec:
    """Which classes to sample and how to weigh their measures.

    Attributes
    ----------
    counts : tuple of int
        Samples per class.
    combos : tuple of tuple of int
        Combined classes (each a sorted tuple of at least two class indices), in order.
    weights : tuple of float
        Weight lambda of each measure: the classes first, then ``combos``; sums to 1.
    random_weights : bool
        Multiply the weights by fresh random numbers r_i at each iteration (Eq. 16).
    equal_sizes : bool
        In a combined class every sample carries the same mass and the target is the
        count-weighted mean of the members' densities; by default each member class
        holds an equal share, so classes of fewer samples have larger samples.
    """

    counts: tuple[int, ...]
    combos: tuple[tuple[int, ...], ...]
    weights: tuple[float, ...]
    random_weights: bool = False
    equal_sizes: bool = False

    @property
    def n_classes(self) -> int:
        """Number of classes k."""
        return len(self.counts)

    @property
    def members(self) -> tuple[tuple[int, ...], ...]:
        """Member classes of each measure: (0,), ..., (k-1,), then the combos."""
        return tuple((c,) for c in range(self.n_classes)) + self.combos


def parse_combos(combos: str | Sequence[Sequence[int]], n_classes: int) -> tuple[tuple[int, ...], ...]:
    """The combined classes named by ``combos``.

    Parameters
    ----------
    combos : str or sequence of sequences of int
        ``"union"`` (all classes together; the default), ``"all"`` (every subset of two
        or more classes: with the classes, 2^k - 1 measures), ``"none"``, a text list such
        as ``"0+1,1+2"``, or the index tuples themselves.
    n_classes : int

    Returns
    -------
    tuple of tuple of int
        Sorted, without duplicates or single classes; empty for one class.

    Raises
    ------
    ValueError
        On a class index out of range, a malformed list, or a combo of fewer than two classes.
    """
    if n_classes == 1:
        return ()
    everything = tuple(range(n_classes))
    if isinstance(combos, str):
        text = combos.strip().lower()
        if text == "union":
            return (everything,)
        if text == "none":
            return ()
        if text == "all":
            return tuple(
                c for size in range(2, n_classes + 1) for c in itertools.combinations(everything, size)
            )
        try:
            combos = [[int(part) for part in item.split("+")] for item in text.split(",") if item.strip()]
        except ValueError:
            raise ValueError(
                f"combos must be 'union', 'all', 'none' or a list like 0+1,1+2, got {text!r}"
            ) from None
    result: list[tuple[int, ...]] = []
    for combo in combos:
        members = tuple(sorted(set(int(c) for c in combo)))
        if len(members) < 2:
            raise ValueError(f"a combined class needs at least two classes, got {list(combo)}")
        bad = [c for c in members if not 0 <= c < n_classes]
        if bad:
            raise ValueError(
                f"combo {'+'.join(map(str, combo))} names class {bad[0]}, but classes are 0..{n_classes - 1}"
            )
        if members not in result:
            result.append(members)
    return tuple(result)


def default_weights(members: Sequence[tuple[int, ...]], n_classes: int) -> np.ndarray:
    """The paper's weights: 1 per class, |M| per combined class, and the union half of all.

    This gives (1, 1, 2) / 4 for two classes and their union (Fig. 6, 11),
    (1, 1, 1, 2, 2, 2, 9) / 18 for three classes with every subset and (1, ..., 1, 7) / 14
    for seven classes and their union (Fig. 8).
    """
    union = tuple(range(n_classes))
    raw = np.array([1.0 if len(m) == 1 else float(len(m)) for m in members])
    is_union = np.array([m == union and n_classes > 1 for m in members])
    raw[is_union] = raw[~is_union].sum()
    return raw / raw.sum()


def class_spec(
    counts: int | Sequence[int],
    *,
    combos: str | Sequence[Sequence[int]] = "union",
    weights: Sequence[float] | None = None,
    random_weights: bool = False,
    equal_sizes: bool = False,
) -> ClassSpec:
    """Validate and complete a class specification.

    Parameters
    ----------
    counts : int or sequence of int
        Samples per class; an int means one class.
    combos : str or sequence
        See :func:`parse_combos`.
    weights : sequence of float, optional
        One non-negative weight per measure (classes, then combos), normalised to sum 1;
        the paper's defaults (:func:`default_weights`) when omitted.
    random_weights, equal_sizes : bool
        See :class:`ClassSpec`.

    Returns
    -------
    ClassSpec

    Examples
    --------
    >>> spec = class_spec([1000, 1000])
    >>> spec.members, spec.weights
    (((0,), (1,), (0, 1)), (0.25, 0.25, 0.5))
    """
    if np.ndim(counts) == 0:
        counts = [counts]
    counts = tuple(
        positive_int(c, "n" if len(counts) == 1 else f"count of class {i}") for i, c in enumerate(counts)
    )
    if not counts:
        raise ValueError("at least one class count is needed")
    parsed = parse_combos(combos, len(counts))
    members = tuple((c,) for c in range(len(counts))) + parsed
    if weights is None:
        lam = default_weights(members, len(counts))
    else:
        lam = np.asarray(weights, dtype=np.float64).ravel()
        if lam.shape != (len(members),):
            raise ValueError(
                f"weights must give one value per measure ({len(counts)} classes + {len(parsed)} combos "
                f"= {len(members)}), got {lam.size}"
            )
        if not np.all(np.isfinite(lam)) or np.any(lam < 0):
            raise ValueError("weights must be finite and non-negative")
        if lam.sum() <= 0:
            raise ValueError("weights must not all be zero")
        lam = lam / lam.sum()
    covered = {c for m, w in zip(members, lam, strict=True) if w > 0 for c in m}
    if len(covered) < len(counts):
        missing = sorted(set(range(len(counts))) - covered)
        raise ValueError(f"class {missing[0]} is in no measure of positive weight")
    return ClassSpec(
        counts=counts,
        combos=parsed,
        weights=tuple(float(w) for w in lam),
        random_weights=bool(random_weights),
        equal_sizes=bool(equal_sizes),
    )


@dataclass(frozen=True)
class Measure:
    """One target measure and the samples fitted to it.

    Attributes
    ----------
    members : tuple of int
        Its classes.
    samples : (n_i,) int array
        Indices (into all samples) of the samples of its classes.
    sample_masses : (n_i,) float array
        Mass of each, 1 / (|members| n_c) (1 / n_i with equal sizes); sums to 1.
    quad_index : (m_i,) int array
        Quadrature points where its density is positive.
    quad_masses : (m_i,) float array
        Their masses, summing to 1.
    weight : float
        lambda_i.
    eps : float
        Absolute entropic regularisation (squared length) for this measure.
    radius : float
        Its cost neighbourhood radius (length).
    level : int
        Which quadrature it lives on: 0 the shared one, k > 0 the k-th coarser one of a
        sampling problem (a measure of few samples needs fewer quadrature points);
        ``quad_index`` indexes that quadrature.
    """

    members: tuple[int, ...]
    samples: np.ndarray
    sample_masses: np.ndarray
    quad_index: np.ndarray
    quad_masses: np.ndarray
    weight: float
    eps: float
    radius: float
    level: int = 0


def effective_area(masses: np.ndarray, area_fractions: np.ndarray, area: float) -> float:
    r"""The area a measure effectively covers, 1 / integral(rho^2), rho its density.

    .. math::

        A_{\mathrm{eff}} = A \Big/ \sum_j q_j^2 / a_j

    with q the measure's masses and a the area fractions of the quadrature points: A for
    a uniform measure, the area of the support for a flat density on part of the surface.

    Parameters
    ----------
    masses : (m,) float array
        The measure, summing to 1.
    area_fractions : (m,) float array
        The quadrature's area masses (positive, summing to 1).
    area : float

    Examples
    --------
    >>> a = np.full(4, 0.25)
    >>> effective_area(a, a, 2.0), effective_area(np.array([0.5, 0.5, 0, 0]), a, 2.0)
    (2.0, 1.0)
    """
    support = masses > 0
    return float(area / np.sum(masses[support] ** 2 / area_fractions[support]))


def build_measures(
    spec: ClassSpec,
    class_quad_masses: Sequence[np.ndarray],
    area: float,
    eps: float,
    cutoff: float,
    *,
    area_fractions: np.ndarray | None = None,
) -> tuple[tuple[Measure, ...], np.ndarray]:
    """The measures of a class specification on a shared quadrature.

    Parameters
    ----------
    spec : ClassSpec
    class_quad_masses : sequence of (m,) float arrays
        Each class's target measure on the quadrature (non-negative, summing to 1).
    area : float
        Surface area.
    eps : float
        Relative entropic regularisation: measure i uses eps * A_i / n_i, n_i its samples
        and A_i the area, or with ``area_fractions`` the measure's effective area
        (:func:`effective_area`), so that a density concentrated on part of the surface
        is as regular there as a uniform one.
    cutoff : float
        Neighbourhood radius in units of sqrt(eps_i).
    area_fractions : (m,) float array, optional
        The quadrature's area masses.

    Returns
    -------
    measures : tuple of Measure
    classes : (N,) int array
        Class of each sample; samples are numbered class by class.
    """
    counts = np.array(spec.counts)
    classes = np.repeat(np.arange(len(counts)), counts)
    starts = np.concatenate([[0], np.cumsum(counts)])
    measures = []
    for members, weight in zip(spec.members, spec.weights, strict=True):
        samples = np.concatenate([np.arange(starts[c], starts[c + 1]) for c in members])
        # each member's share of the measure: equal, or its share of the samples
        member_counts = counts[list(members)]
        if spec.equal_sizes:
            shares = member_counts / member_counts.sum()
        else:
            shares = np.full(len(members), 1.0 / len(members))
        masses = np.repeat(shares / member_counts, member_counts)
        density = np.sum(
            [share * class_quad_masses[c] for c, share in zip(members, shares, strict=True)], axis=0
        )
        quad_index = np.flatnonzero(density > 0)
        covered = area if area_fractions is None else effective_area(density, area_fractions, area)
        absolute = eps * covered / len(samples)
        measures.append(
            Measure(
                members=members,
                samples=samples,
                sample_masses=masses,
                quad_index=quad_index,
                quad_masses=density[quad_index] / density[quad_index].sum(),
                weight=float(weight),
                eps=absolute,
                radius=cutoff * np.sqrt(absolute),
            )
        )
    return tuple(measures), classes


@dataclass(frozen=True)
class PointMeasures:
    """Discrete target measures of k classes on one point set (e.g. a labelled scatter).

    Used in place of densities on the surface's quadrature: the points become the
    quadrature and class c's measure is ``masses[c]`` on them.

    Attributes
    ----------
    points : (m, 3) float array
        The support, on or next to the surface.
    masses : (k, m) float array
        Non-negative rows summing to 1.
    """

    points: np.ndarray
    masses: np.ndarray

    @property
    def n_classes(self) -> int:
        """Number of classes k."""
        return len(self.masses)

    def support_sizes(self) -> np.ndarray:
        """Points of positive mass in each class, shape (k,)."""
        return np.count_nonzero(self.masses > 0, axis=1)


def point_measures(points: object, labels: object) -> PointMeasures:
    """Each class's measure is its own points, with equal masses 1 / n_c.

    Parameters
    ----------
    points : (m, 2) or (m, 3) float array_like
        The points; 2D points get z = 0.
    labels : (m,) int array_like
        Class of each point, 0..k-1, each class present.

    Returns
    -------
    PointMeasures

    Raises
    ------
    ValueError
        Mismatched lengths, non-finite points, or labels that skip a class.

    Examples
    --------
    >>> pm = point_measures([[0, 0], [1, 0], [0, 1]], [0, 1, 1])
    >>> pm.masses
    array([[1. , 0. , 0. ],
           [0. , 0.5, 0.5]])
    """
    array = np.asarray(points, dtype=np.float64)
    if array.ndim == 2 and array.shape[1] == 2:
        array = np.column_stack([array, np.zeros(len(array))])
    array = points_array(array, "points")
    labels = np.asarray(labels)
    if labels.shape != (len(array),):
        raise ValueError(f"labels must give one class per point ({len(array)}), got shape {labels.shape}")
    if not np.issubdtype(labels.dtype, np.integer) or labels.size == 0 or labels.min() < 0:
        raise ValueError("labels must be non-negative integers")
    sizes = np.bincount(labels)
    if np.any(sizes == 0):
        raise ValueError(f"class {int(np.flatnonzero(sizes == 0)[0])} has no points")
    masses = np.zeros((len(sizes), len(array)))
    masses[labels, np.arange(len(array))] = 1.0 / sizes[labels]
    return PointMeasures(points=array, masses=masses)
