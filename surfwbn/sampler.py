"""Wasserstein blue-noise sampling: the constrained Wasserstein barycenter of Qin et al. 2017.

The samples X (n points, mass 1/n each) minimise the entropy-regularised transport cost
to the surface's area measure nu, discretised by a quadrature (Y, q):

.. math::

    X = \\arg\\min_X \\; \\min_{P \\in \\Gamma(q, a)} \\langle D(X, Y), P \\rangle - \\varepsilon H(P),
    \\qquad D_{jk} = \\lVert y_j - x_k \\rVert^2 .

Each outer iteration computes the plan P for the current X by Sinkhorn (Eq. 13-14), moves
every sample towards the barycentre of the mass it receives (Eq. 15),

.. math::

    x_k \\leftarrow (1 - \\theta) x_k + \\theta \\, \\frac{\\sum_j P_{jk} y_j}{\\sum_j P_{jk}},

and projects it back onto the surface; a step theta above 1 over-relaxes. Dividing by the
received mass rather than the nominal 1/n of Eq. 15 keeps samples on the domain when the
plan is not fully converged.
With several classes (Section 3.2) there is one plan per class and combined class, and
each sample moves to the weighted mean of the barycentres of its measures (Eq. 16).

The loop is exposed as :func:`prepare`, :func:`initial_state` and :func:`step` so that a
viewer can drive it one iteration at a time; :func:`sample_surface` runs it to the end.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from ._validate import positive_float, positive_int
from .classes import ClassSpec, Measure, PointMeasures, build_measures, class_spec
from .cost import (
    NeighbourTable,
    QuadTrees,
    crease_corrected_cost,
    euclidean_cost,
    neighbour_count,
    quad_trees,
    refreshed_table,
)
from .density import DensityLike, density_masses
from .features import FeatureLines, branch_counts, project_onto_lines, sharp_lines
from .geodesic import METRICS, GeodesicTable, geodesic_cost, geodesic_table, pairs_apart, tangent_pull
from .pointset import PointSurface
from .projection import (
    MLSProjector,
    SurfaceProjector,
    build_mls_projector,
    build_projector,
    candidate_faces,
    project,
)
from .quadrature import Quadrature, lloyd_steps, quadrature_spacing, surface_quadrature, voronoi_centroids
from .separation import separate
from .surface import Surface, principal_frame, refine
from .transport import sinkhorn

__all__ = [
    "SamplerConfig",
    "SamplingProblem",
    "SamplerState",
    "SampleResult",
    "prepare",
    "initial_state",
    "step",
    "finish_run",
    "separate_close_pairs",
    "sample_surface",
    "memory_estimate",
    "result_from_state",
    "desired_centroids",
    "default_eps",
    "config_for",
    "PLANAR_EPS",
    "SURFACE_EPS",
]

log = logging.getLogger(__name__)

SeedLike = int | np.random.Generator | None


@dataclass(frozen=True)
class SamplerConfig:
    """Settings of the sampler. All lengths are relative, so results do not depend on scale.

    Attributes
    ----------
    eps : float or None
        Entropic regularisation relative to the area per sample: the absolute value is
        ``eps * area / n`` (squared length), with a target density its effective area
        1 / integral(rho^2) in place of the area. Smaller is more regular. None (the
        default) means :func:`default_eps` of the domain: 0.25 on a planar rectangle,
        which reproduces the paper's Table I row eps = 1/150 on the unit square, and 0.22
        on a curved surface or a point cloud, whose quadrature is less regular than a grid
        and blurs a little more.
    theta : float
        Step of the barycentric update (Eq. 15), in (0, 2). Values above 1 over-relax: the
        entropic barycentre lies short of where the sample must go (the blur of the plan
        pulls it back towards the sample), so a step of 1.8 reaches in 20 iterations the
        spacing statistics that 0.8 reaches in 50.
    momentum : float
        Share of each sample's last move added to its next one (heavy-ball momentum), in
        [0, 1), when every class has the same target: the fixed-point iteration creeps
        towards its end, and with 0.25 one class reaches in 16 iterations the statistics
        a run without reaches in 20 (three classes of 512 on the square, all combined
        classes, 80 iterations: class delta_avg 0.799 against 0.792, union 0.845 against
        0.840); 0.5 overshoots and diverges. Classes of different targets go without:
        their plans pull a sample one way and then another, and momentum carries those
        pulls on (stippling 800 dots in four inks, the closest two came out 0.004 d_hex
        apart with it, 0.06 without).
    max_iter : int or None
        Cap on outer iterations; None (the default) means 16 for one class and 80 for
        several, whose joint fit converges more slowly.
    tol : float
        Stop when the relative change of the transport energy stays below this for three
        iterations in a row.
    quad_ratio : float
        Sampling ratio n / m (samples per quadrature point), at most 1/2.
    cutoff : float
        Neighbourhood radius in units of sqrt(eps_abs): pairs farther apart carry a kernel
        value below exp(-cutoff**2) of the peak and are dropped (2.5 -> 1.9e-3; for an
        even density also the share of a sample's kernel mass dropped, below the
        marginal tolerance; 3 measured the same statistics at 9 % more time).
    sinkhorn_tol : float
        Final L1 tolerance on the plan's sample marginal.
    sinkhorn_start_tol : float
        Tolerance of the first outer iteration; it tightens geometrically to
        ``sinkhorn_tol`` (early plans need not be exact, the samples move anyway).
    sinkhorn_max_iter : int
        Cap on Sinkhorn sweeps per outer iteration.
    neighbour_slack : float
        Extra neighbour-search distance, relative to the cut-off radius, that lets a search
        be reused over iterations until some sample has moved that far.
    lloyd_steps : int
        Lloyd steps (hard nearest-sample assignment, cheap) that spread the initial layout
        before the first entropic iteration.
    crease_correction : bool
        Stretch squared distances by the angle between normals
        (:func:`~surfwbn.cost.crease_corrected_cost`: an arc's length over its chord, a
        sharp crease's beside feature lines), so that samples do not crowd where the
        surface bends within the kernel's reach, at sharp creases and on the two sides of
        thin parts (an approximation of distances along the surface). Euclidean metric
        only: the geodesic metric measures those distances.
    metric : {"euclidean", "geodesic"}
        Distance of the cost: the straight line (with the crease correction), or the
        distance along the surface of a triangle mesh (:mod:`surfwbn.geodesic`), which
        keeps samples on two sides of a thin gap or a sharp crease from repelling each
        other through space (on the unit square the two are the same).
    projection : {"auto", "closest", "mls"}
        How samples return to the surface after each update: ``"closest"``, the exact
        closest point of a mesh; ``"mls"``, the MLS (APSS) projection onto a point-set
        surface (:func:`surfwbn.pointset.mls_project`), the only choice for point clouds;
        ``"auto"``, closest on meshes and MLS on point clouds.
    feature_angle : float or None
        Mesh edges whose faces meet at more than this angle (degrees), in branches of
        at least six sample spacings from corner to corner, are sharp feature lines
        (:mod:`surfwbn.features`): a sample stays at each corner and a row of samples
        is held on the lines, so that neighbours across a crease are a full spacing
        apart. One class of uniform density, the Euclidean metric, meshes only. None:
        no feature lines.
    min_distance : float or None
        After the last iteration (and each of the ``separate_last`` before), pairs of
        samples closer than this many hexagonal spacings sqrt(2 A / (sqrt(3) N)) are pushed
        apart along the surface (:func:`surfwbn.separation.separate`); samples on feature
        lines stay, and with the geodesic metric pairs on the two sides of a thin gap or
        on separate parts too. Uniform targets only (one class or several of one target).
        None: the transport's own spacing (as in Table I, whose clumping at large eps this
        would hide).
    separate_last : int
        With ``min_distance``, the close pairs are pushed apart after each of the last
        this many iterations up to the iteration cap, not only after the last: the next
        plans then spread the capacity again around the pushed samples. Pushed once at the
        end, the samples that face each other across the cow's parts thinner than a
        spacing (230 of 5000) left holes and crowds beside them (capacity cv 0.057 against
        0.043 before the push, where delta_p01 was 0.50); pushed after each of the last 8
        of 16 iterations, 0.049 (the last 12: the same; the last 4: 0.051). 0: after the
        last only.
    """

    eps: float | None = None
    theta: float = 1.8
    momentum: float = 0.25
    max_iter: int | None = None
    tol: float = 1e-4
    quad_ratio: float = 1 / 8
    cutoff: float = 2.5
    sinkhorn_tol: float = 1e-2
    sinkhorn_start_tol: float = 5e-2
    sinkhorn_max_iter: int = 100
    neighbour_slack: float = 0.2
    lloyd_steps: int = 4
    crease_correction: bool = True
    metric: str = "euclidean"
    projection: str = "auto"
    feature_angle: float | None = 60.0
    min_distance: float | None = 0.7
    separate_last: int = 8

    def __post_init__(self) -> None:
        if self.metric not in METRICS:
            raise ValueError(f"metric must be one of {', '.join(METRICS)}, got {self.metric!r}")
        if self.eps is not None:
            positive_float(self.eps, "eps")
        theta = float(self.theta)
        if not (np.isfinite(theta) and 0 < theta < 2):
            raise ValueError(f"theta must lie in (0, 2), got {self.theta!r}")
        if not 0 <= float(self.momentum) < 1:
            raise ValueError(f"momentum must lie in [0, 1), got {self.momentum!r}")
        if self.max_iter is not None:
            positive_int(self.max_iter, "max_iter")
        positive_float(self.tol, "tol")
        if not 0 < float(self.quad_ratio) <= 0.5:
            raise ValueError(f"quad_ratio (n/m) must lie in (0, 1/2], got {self.quad_ratio!r}")
        positive_float(self.cutoff, "cutoff")
        positive_float(self.sinkhorn_tol, "sinkhorn_tol")
        positive_float(self.sinkhorn_start_tol, "sinkhorn_start_tol")
        positive_int(self.sinkhorn_max_iter, "sinkhorn_max_iter")
        if (
            isinstance(self.lloyd_steps, bool)
            or not isinstance(self.lloyd_steps, int)
            or self.lloyd_steps < 0
        ):
            raise ValueError(f"lloyd_steps must be a non-negative integer, got {self.lloyd_steps!r}")
        if not 0 <= float(self.neighbour_slack) <= 2:
            raise ValueError(f"neighbour_slack must lie in [0, 2], got {self.neighbour_slack!r}")
        if self.projection not in ("auto", "closest", "mls"):
            raise ValueError(f"projection must be 'auto', 'closest' or 'mls', got {self.projection!r}")
        if self.min_distance is not None and not 0 < float(self.min_distance) < 1:
            raise ValueError(
                f"min_distance must lie in (0, 1) spacings or be None, got {self.min_distance!r}"
            )
        if (
            isinstance(self.separate_last, bool)
            or not isinstance(self.separate_last, int)
            or self.separate_last < 0
        ):
            raise ValueError(f"separate_last must be a non-negative integer, got {self.separate_last!r}")
        if self.feature_angle is not None and not 0 < float(self.feature_angle) < 180:
            raise ValueError(
                f"feature_angle must lie in (0, 180) degrees or be None, got {self.feature_angle!r}"
            )

    def iteration_cap(self, n_classes: int) -> int:
        """The cap on outer iterations for ``n_classes`` classes."""
        if self.max_iter is not None:
            return int(self.max_iter)
        return 16 if n_classes == 1 else 80


# The default eps of a planar rectangle and of a curved surface or point cloud (see
# SamplerConfig.eps). At n = 5000 in 16 iterations, delta_avg with 0.22 / 0.25: bunny
# 0.874 / 0.869, spot 0.881 / 0.876, cow 0.854 / 0.848 (means of two or three seeds).
# 0.2 is more regular still (bunny 0.877) but lets samples on the two sides of spot's
# thin parts come closer (delta_min 0.55 against 0.63).
PLANAR_EPS = 0.25
SURFACE_EPS = 0.22


def default_eps(surface: Surface | PointSurface) -> float:
    """The relative eps a domain samples with when none is given.

    Parameters
    ----------
    surface : Surface or PointSurface

    Returns
    -------
    float
        ``PLANAR_EPS`` (0.25) for a planar rectangle, ``SURFACE_EPS`` (0.22) otherwise.
    """
    planar = isinstance(surface, Surface) and surface.planar_extent is not None
    return PLANAR_EPS if planar else SURFACE_EPS


def config_for(surface: Surface | PointSurface, config: SamplerConfig | None = None) -> SamplerConfig:
    """``config`` (default settings when None) with its domain defaults filled in: eps."""
    config = config or SamplerConfig()
    if config.eps is None:
        config = dataclasses.replace(config, eps=default_eps(surface))
    return config


@dataclass(frozen=True)
class SamplingProblem:
    """Everything about one sampling task that does not change between iterations.

    Attributes
    ----------
    surface : Surface or PointSurface
        A mesh or a point cloud.
    quadrature : Quadrature
        The shared discretisation (Y, area masses) of the surface.
    projector : SurfaceProjector or MLSProjector
        Closest-point search on a mesh, or MLS projection.
    spec : ClassSpec
        Classes, combined classes and weights.
    measures : tuple of Measure
        One per class and combined class: its samples, masses, target and eps.
    classes : (N,) int array
        Class of each sample.
    config : SamplerConfig
    class_masses : tuple of (m,) float arrays
        Each class's target measure on the shared quadrature.
    geodesic : GeodesicTable or None
        The quadrature pairs whose distance along the surface exceeds the chord (geodesic
        metric only).
    coarse_quadratures : tuple of Quadrature
        Coarser quadratures of the same surface for measures of fewer samples (a class
        of n_i samples needs only n_i / quad_ratio points); a measure's ``level`` k > 0
        refers to the (k-1)-th.
    quad_trees : tuple of QuadTrees
        Per measure, the KD-trees of its quadrature points
        (:func:`~surfwbn.cost.quad_trees`), built once for the neighbour searches
        (empty: built at each search).
    lines : FeatureLines or None
        Sharp feature lines that hold some samples (see ``SamplerConfig.feature_angle``).
    on_lines : (N,) bool array or None
        The samples held on the lines between their corners; None without lines.
    at_corners : (N,) bool array or None
        The samples that stay at the lines' corners, the last ones, in the order of
        ``lines.corners``; None without lines.
    line_branch : int array or None
        The branch of the lines (``lines.branch_pieces``) each sample of ``on_lines``
        keeps to.
    beside_lines : (m,) bool array or None
        The quadrature points within a cost's cut-off radius of the lines, whose pairs
        take the sharp crease's correction (:func:`~surfwbn.cost.crease_corrected_cost`).
    """

    surface: Surface | PointSurface
    quadrature: Quadrature
    projector: SurfaceProjector | MLSProjector
    spec: ClassSpec
    measures: tuple[Measure, ...]
    classes: np.ndarray
    config: SamplerConfig
    class_masses: tuple[np.ndarray, ...]
    geodesic: GeodesicTable | None = None
    coarse_quadratures: tuple[Quadrature, ...] = ()
    quad_trees: tuple[QuadTrees, ...] = field(default=(), repr=False)
    lines: FeatureLines | None = field(default=None, repr=False)
    on_lines: np.ndarray | None = field(default=None, repr=False)
    at_corners: np.ndarray | None = field(default=None, repr=False)
    line_branch: np.ndarray | None = field(default=None, repr=False)
    beside_lines: np.ndarray | None = field(default=None, repr=False)

    @functools.cached_property
    def uniform_target(self) -> bool:
        """Whether every class's target is the area measure itself (no density, no points)."""
        return self.shared_target and _is_uniform(self.class_masses[0], self.quadrature)

    @functools.cached_property
    def held(self) -> np.ndarray | None:
        """(N,) bool array: the samples on feature lines or at their corners (None without lines)."""
        return None if self.lines is None else self.on_lines | self.at_corners

    @property
    def n(self) -> int:
        """Number of samples of all classes."""
        return len(self.classes)

    def quadrature_of(self, measure: Measure) -> Quadrature:
        """The quadrature a measure lives on (its ``quad_index`` indexes it)."""
        return self.quadrature if measure.level == 0 else self.coarse_quadratures[measure.level - 1]

    @functools.cached_property
    def shared_target(self) -> bool:
        """Whether every class has the same target measure (always, with one class)."""
        first = self.class_masses[0]
        return all(np.allclose(masses, first, rtol=1e-9, atol=0) for masses in self.class_masses[1:])


@dataclass(frozen=True)
class SamplerState:
    """The sampler between two iterations.

    Attributes
    ----------
    points : (N, 3) float array
        Sample positions, on the surface.
    face_index : (N,) int array
        Face (of ``Surface.faces``) under each sample; -1 on a point cloud.
    normals : (N, 3) float array
        Unit surface normal at each sample.
    potentials : tuple of float arrays
        Per measure, the Sinkhorn potential f of its samples: the warm start of the next
        solve (None before the first).
    neighbours : tuple of NeighbourTable or None
        Per measure, the last neighbour search, reused while the samples stay within its
        slack.
    random_key : int
        Seeds the random weights r_i of each iteration (Eq. 16) when they are used.
    iteration : int
        Outer iterations done.
    energy_history : tuple of float
        Weighted transport energy sum_i lambda_i <D_i, P_i> / (area / n_i) after each
        iteration (dimensionless).
    marginal_error : float
        Largest L1 sample-marginal error of the last plans.
    sinkhorn_iterations : int
        Sinkhorn sweeps of the last iteration, all measures together.
    converged : bool
        Whether the energy has stopped changing (relative change below ``tol`` for three
        iterations in a row).
    previous_points : (N, 3) float array or None
        Sample positions before the last iteration (its step carries momentum into the
        next); None before the first.
    candidates : (N, k) int array or None
        Candidate faces of each sample's closest-point search, reused while the sample
        stays near ``candidate_anchors``, where they were found (meshes only).
    candidate_anchors : (N, 3) float array or None
    separated : int
        Samples that the separation after this iteration pushed (see
        ``SamplerConfig.separate_last``).
    """

    points: np.ndarray
    face_index: np.ndarray
    normals: np.ndarray
    potentials: tuple[np.ndarray | None, ...]
    neighbours: tuple[NeighbourTable | None, ...]
    random_key: int = 0
    iteration: int = 0
    energy_history: tuple[float, ...] = ()
    marginal_error: float = float("nan")
    sinkhorn_iterations: int = 0
    converged: bool = False
    previous_points: np.ndarray | None = None
    candidates: np.ndarray | None = field(default=None, repr=False)
    candidate_anchors: np.ndarray | None = field(default=None, repr=False)
    separated: int = 0


@dataclass(frozen=True)
class SampleResult:
    """Blue-noise samples on a surface.

    Attributes
    ----------
    points : (N, 3) float array
        Sample positions, on the surface, class by class.
    normals : (N, 3) float array
        Unit normal of the face under each sample (of the MLS surface with MLS projection;
        on a feature line, the mean of the two faces' normals, see ``on_features``).
    face_index : (N,) int array
        Index of that face in the input mesh's face list; -1 for a point cloud.
    classes : (N,) int array
        Class of each sample.
    spec : ClassSpec
        The classes, combined classes and weights used.
    energy_history : (iterations,) float array
        Weighted transport energy per iteration (see ``SamplerState``).
    iterations : int
    converged : bool
    seed : int or None
        The integer seed used (None when a Generator was passed).
    config : SamplerConfig
    quadrature_size : int
        Number of quadrature points m.
    eps_absolute : tuple of float
        The entropic regularisation of each measure in squared length units.
    seconds : float
        Wall time of the run.
    area : float
        Area of the surface sampled.
    on_features : (N,) bool array
        Samples held on sharp feature lines or at their corners (see
        ``SamplerConfig.feature_angle``); their normals are the mean of the faces' that
        meet there.
    separated : int
        Samples pushed apart after the last iteration (see ``SamplerConfig.min_distance``).
    """

    points: np.ndarray
    normals: np.ndarray
    face_index: np.ndarray
    classes: np.ndarray
    spec: ClassSpec
    energy_history: np.ndarray
    iterations: int
    converged: bool
    seed: int | None
    config: SamplerConfig
    quadrature_size: int
    eps_absolute: tuple[float, ...]
    seconds: float
    area: float
    on_features: np.ndarray
    separated: int = 0

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self.points)

    @property
    def class_radii(self) -> np.ndarray:
        """Approximate disk radius of each class, shape (k,), in length units.

        Half the hexagonal spacing of the class on the surface, sqrt(2 A / (sqrt(3) n_c)) / 2:
        an object of this radius at each sample of a class about touches its neighbours of
        the same class (for a uniform density).
        """
        counts = np.asarray(self.spec.counts, dtype=np.float64)
        return 0.5 * np.sqrt(2.0 * self.area / (np.sqrt(3.0) * counts))

    def settings(self) -> dict[str, object]:
        """The run's parameters as a flat dict (for file metadata)."""
        values: dict[str, object] = dict(dataclasses.asdict(self.config))
        values.update(
            n=self.n,
            counts=list(self.spec.counts),
            combos=["+".join(map(str, c)) for c in self.spec.combos],
            weights=list(self.spec.weights),
            random_weights=self.spec.random_weights,
            equal_sizes=self.spec.equal_sizes,
            seed=self.seed,
            iterations=self.iterations,
            quadrature_size=self.quadrature_size,
            eps_absolute=list(self.eps_absolute),
            class_radii=self.class_radii.tolist(),
            feature_samples=int(self.on_features.sum()),
            separated=self.separated,
        )
        return values


# Bytes of memory at the peak, per sample-quadrature pair (indices, rows, cost, kernel,
# the crease factor and the k-nearest query's float64 distances and int64 indices), per
# quadrature point (its refinement pieces, features and cluster labels while the
# quadrature is built) and per mesh face (the surface, the projector's triangles and a
# refinement of at least one piece a face); measured peaks stay below the estimate
_BYTES_PER_PAIR = 40
_BYTES_PER_POINT = 600
_BYTES_PER_FACE = 500
_BYTES_BASE = 64 * 2**20


def memory_estimate(
    surface: Surface,
    counts: int | Sequence[int] | ClassSpec,
    config: SamplerConfig,
    *,
    quadrature_size: int | None = None,
) -> int:
    """An upper estimate of the memory a run needs at its peak, in bytes.

    Parameters
    ----------
    surface : Surface
    counts : int, sequence of int or ClassSpec
    config : SamplerConfig
    quadrature_size : int, optional
        Quadrature points, where they are given (point targets) rather than ``n / quad_ratio``.

    Returns
    -------
    int
        Bytes: pairs per quadrature point (twice the expected number within the search
        radius) times the quadrature size times the number of measures, plus terms
        linear in the quadrature size and the face count. Nothing grows with n * m.

    Examples
    --------
    >>> from surfwbn.surface import unit_square
    >>> round(memory_estimate(unit_square(), 100000, SamplerConfig()) / 2**30, 2)  # GiB
    0.96
    """
    spec = counts if isinstance(counts, ClassSpec) else class_spec(counts)
    m = quadrature_size if quadrature_size is not None else int(np.ceil(sum(spec.counts) / config.quad_ratio))
    config = config_for(surface, config)
    pairs = neighbour_count(config.cutoff * (1 + config.neighbour_slack) * np.sqrt(config.eps), 1.0)
    return int(
        len(spec.members) * m * pairs * _BYTES_PER_PAIR
        + m * _BYTES_PER_POINT
        + _element_count(surface) * _BYTES_PER_FACE
        + _BYTES_BASE
    )


def _element_count(surface: Surface | PointSurface) -> int:
    # faces of a mesh, points of a point cloud: what the projector and the set-up hold per element
    faces = getattr(surface, "faces", None)
    return len(faces) if faces is not None else len(surface.points)


def _available_memory() -> int | None:
    # memory that can be had without swapping: MemAvailable where the system reports it
    try:
        with open("/proc/meminfo") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return None


def _check_memory(surface: Surface, spec: ClassSpec, config: SamplerConfig, *, quadrature_size: int) -> None:
    need = memory_estimate(surface, spec, config, quadrature_size=quadrature_size)
    available = _available_memory()
    if available is not None and need > available:
        n, m = sum(spec.counts), quadrature_size
        raise ValueError(
            f"too many samples for the memory available: n = {n} with a quadrature of {m} points "
            f"needs about {need / 2**30:.1f} GiB, more than the {available / 2**30:.1f} GiB available"
        )


# Edge bound of the refinement whose pieces find the projection's candidate faces, in
# sample spacings sqrt(A / n). 0.7 rather than 0.5: half the pieces, the candidate query
# twice as fast (13 against 27 ms for 20k samples on the bunny), the same statistics on
# bunny, spot, fandisk and cow; 0.85 misses the closest face more often on the cow.
_PROJECTOR_PIECE = 0.7


def prepare(
    surface: Surface,
    counts: int | Sequence[int] | ClassSpec,
    config: SamplerConfig | None = None,
    *,
    density: DensityLike | Sequence[DensityLike] = None,
    targets: PointMeasures | None = None,
) -> SamplingProblem:
    """Build the quadrature, the measures and the projector for sampling.

    Parameters
    ----------
    surface : Surface or PointSurface
        A mesh or a point cloud; both go through the same loop, only the quadrature and
        the projection differ.
    counts : int, sequence of int or ClassSpec
        Samples per class (an int: one class), or a full class specification.
    config : SamplerConfig, optional
    density : density, or a list of one per class, optional
        Target density (see :func:`surfwbn.density.density_masses`): a callable of
        positions or one value per vertex (per point of a point cloud); one density serves
        every class; uniform when omitted.
    targets : PointMeasures, optional
        Discrete class measures on given points (:func:`surfwbn.classes.point_measures`),
        instead of densities: the points are the quadrature (``quad_ratio`` is then
        unused) and each class is fitted to its own measure on them.

    Returns
    -------
    SamplingProblem

    Raises
    ------
    ValueError
        If a count is not a positive integer, there are too many samples for a
        quadrature of the surface, a class asks for more samples than its point measure
        has points, a point cloud has fewer than 4 N points, or closest-point projection
        or geodesic costs are asked for a point cloud.
    """
    config = config_for(surface, config)
    spec = counts if isinstance(counts, ClassSpec) else class_spec(counts)
    n = sum(spec.counts)
    is_cloud = isinstance(surface, PointSurface)
    if is_cloud and surface.size < 4 * n:
        raise ValueError(
            f"the point cloud has {surface.size} points, fewer than 4 N = {4 * n} for N = {n} samples"
        )
    if is_cloud and config.projection == "closest":
        raise ValueError("closest-point projection needs a mesh; a point cloud uses projection 'mls'")
    if is_cloud and config.metric == "geodesic":
        raise ValueError("geodesic costs need a triangle mesh; a point cloud uses metric 'euclidean'")
    if is_cloud and targets is not None:
        raise ValueError("point targets need a mesh or a planar rectangle, not a point cloud")
    m = int(np.ceil(n / config.quad_ratio)) if targets is None else len(targets.points)
    _check_memory(surface, spec, config, quadrature_size=m)
    # the projector needs pieces smaller than the sample spacing only, not the quadrature's
    # (built first: point targets take their normals from it)
    if is_cloud:
        projector = build_mls_projector(surface)
    else:
        pieces = refine(surface, _PROJECTOR_PIECE * quadrature_spacing(surface.area, n))
        if config.projection == "mls":
            projector = build_mls_projector(surface, pieces)
        else:
            projector = build_projector(surface, pieces, candidates=4)
    if targets is None:
        quadrature = surface_quadrature(surface, m)
    else:
        quadrature = _point_quadrature(surface, projector, targets, spec, density)
    if n > quadrature.size // 2:
        if targets is not None:
            raise ValueError(f"n = {n} samples need at least {2 * n} points, the measures have {m}")
        raise ValueError(
            f"n = {n} is too large for the quadrature ({quadrature.size} points at ratio "
            f"{config.quad_ratio:.3g}); lower n or raise quad_ratio"
        )
    if isinstance(density, (list, tuple)):
        if len(density) != spec.n_classes:
            raise ValueError(f"give one density per class ({spec.n_classes}), got {len(density)}")
        densities = list(density)
    else:
        densities = [density] * spec.n_classes
    class_masses = [
        density_masses(
            d,
            surface,
            quadrature,
            projector,
            name=f"density of class {c}" if spec.n_classes > 1 else "density",
        )
        for c, d in enumerate(densities)
    ]
    if targets is not None:
        class_masses = list(targets.masses)
    # densities on the surface: each measure's eps follows its effective area; point
    # measures carry no areas and use the whole surface's
    measures, classes = build_measures(
        spec,
        class_masses,
        surface.area,
        config.eps,
        config.cutoff,
        area_fractions=quadrature.masses if targets is None else None,
    )
    geodesic = None
    if config.metric == "geodesic" and not surface.planar_square:
        search = max(measure.radius for measure in measures) * (1 + config.neighbour_slack)
        geodesic = geodesic_table(surface, quadrature, search)
    coarse: tuple[Quadrature, ...] = ()
    if targets is None and geodesic is None and spec.n_classes > 1:
        measures, coarse = _coarse_measures(surface, projector, spec, config, densities, measures, quadrature)
    lines, on_lines, at_corners, line_branch = None, None, None, None
    if (
        config.feature_angle is not None
        and not is_cloud
        and surface.planar_extent is None
        and geodesic is None
        and targets is None
        and spec.n_classes == 1
        and _is_uniform(class_masses[0], quadrature)
    ):
        lines, on_lines, at_corners, line_branch = _feature_samples(surface, n, config.feature_angle)
    beside_lines = None
    if lines is not None:
        beside_lines = _beside_lines(lines, quadrature.points, max(measure.radius for measure in measures))
    return SamplingProblem(
        surface=surface,
        quadrature=quadrature,
        projector=projector,
        spec=spec,
        measures=measures,
        classes=classes,
        config=config,
        geodesic=geodesic,
        coarse_quadratures=coarse,
        class_masses=tuple(class_masses),
        quad_trees=_quad_trees(measures, (quadrature, *coarse)),
        lines=lines,
        on_lines=on_lines,
        at_corners=at_corners,
        line_branch=line_branch,
        beside_lines=beside_lines,
    )


def _beside_lines(lines: FeatureLines, points: np.ndarray, reach: float) -> np.ndarray:
    # (m,) bool: the points within ``reach`` of the lines; a point that near a piece is
    # within reach plus half the longest piece of its midpoint, which the lines' tree holds,
    # and only those few are projected
    half_piece = 0.5 * float(np.linalg.norm(lines.ends - lines.starts, axis=1).max())
    near_midpoint = np.isfinite(lines.tree.query(points, distance_upper_bound=reach + half_piece)[0])
    beside = np.zeros(len(points), dtype=bool)
    candidates = np.flatnonzero(near_midpoint)
    if len(candidates):
        beside[candidates] = project_onto_lines(lines, points[candidates]).distance <= reach
    return beside


def _is_uniform(masses: np.ndarray, quadrature: Quadrature) -> bool:
    # a target measure on the quadrature that is its area measure (a uniform density)
    return bool(np.allclose(masses, quadrature.masses, rtol=1e-9, atol=0))


# At most this share of the samples is held on feature lines and their corners.
_FEATURE_SHARE = 0.5


def _hex_spacing(surface: Surface, n: int) -> float:
    # nearest-neighbour distance of n samples in a hexagonal lattice covering the surface
    return float(np.sqrt(2.0 / np.sqrt(3.0)) * quadrature_spacing(surface.area, n))


def _feature_samples(
    surface: Surface, n: int, angle: float
) -> tuple[FeatureLines | None, np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    # the sharp lines, and which samples they hold: one at each corner, and on each branch
    # between corners one per hexagonal spacing
    spacing = _hex_spacing(surface, n)
    lines = sharp_lines(surface, angle=angle, spacing=spacing)
    if lines is None:
        return None, None, None, None
    counts = branch_counts(lines, spacing)
    n_corner, n_line = len(lines.corners), int(counts.sum())
    if n_corner + n_line > _FEATURE_SHARE * n:
        return None, None, None, None
    on_lines = np.zeros(n, dtype=bool)
    at_corners = np.zeros(n, dtype=bool)
    on_lines[n - n_corner - n_line : n - n_corner] = True
    at_corners[n - n_corner :] = True
    return lines, on_lines, at_corners, np.repeat(np.arange(lines.n_branches), counts)


def _quad_trees(measures: Sequence[Measure], quadratures: Sequence[Quadrature]) -> tuple[QuadTrees, ...]:
    # the KD-trees of each distinct set of quadrature points (measures of one level and
    # support share theirs)
    built: dict[tuple[int, bytes], QuadTrees] = {}
    trees = []
    for measure in measures:
        key = (measure.level, np.asarray(measure.quad_index).tobytes())
        if key not in built:
            built[key] = quad_trees(quadratures[measure.level].points[measure.quad_index])
        trees.append(built[key])
    return tuple(trees)


# A measure moves to a quadrature of its own when that has at most this share of the
# shared quadrature's points
_COARSE_SHARE = 0.75


def _coarse_measures(
    surface: Surface | PointSurface,
    projector: SurfaceProjector | MLSProjector,
    spec: ClassSpec,
    config: SamplerConfig,
    densities: list,
    measures: tuple[Measure, ...],
    quadrature: Quadrature,
) -> tuple[tuple[Measure, ...], tuple[Quadrature, ...]]:
    # each measure of fewer samples than the union gets a quadrature of its own, at the
    # same sampling ratio: a class of 512 among seven needs a seventh of the points, and
    # its plan then costs a seventh as much (measures of one size share one)
    by_size: dict[int, list[int]] = {}
    for i, measure in enumerate(measures):
        size = int(np.ceil(len(measure.samples) / config.quad_ratio))
        if size <= _COARSE_SHARE * quadrature.size:
            by_size.setdefault(size, []).append(i)
    measures, coarse = list(measures), []
    for size, indices in sorted(by_size.items()):
        level_quadrature = surface_quadrature(surface, size)
        masses = [
            density_masses(d, surface, level_quadrature, projector, name=f"density of class {c}")
            for c, d in enumerate(densities)
        ]
        if any(len(np.flatnonzero(m)) < 2 * len(measures[i].samples) for m in masses for i in indices):
            continue  # a density on too small a part for the coarse points: stay shared
        level_measures, _ = build_measures(
            spec, masses, surface.area, config.eps, config.cutoff, area_fractions=level_quadrature.masses
        )
        coarse.append(level_quadrature)
        for i in indices:
            measures[i] = dataclasses.replace(level_measures[i], level=len(coarse))
    return tuple(measures), tuple(coarse)


def _point_quadrature(
    surface: Surface,
    projector: SurfaceProjector,
    targets: PointMeasures,
    spec: ClassSpec,
    density: object,
) -> Quadrature:
    # the given points as the quadrature: their union measure, the normals of the faces
    # they are closest to
    if density is not None:
        raise ValueError("give either a density or point measures, not both")
    if targets.n_classes != spec.n_classes:
        raise ValueError(f"the point measures have {targets.n_classes} classes, the counts {spec.n_classes}")
    sizes = targets.support_sizes()
    for c, (count, size) in enumerate(zip(spec.counts, sizes, strict=True)):
        if count > size:
            raise ValueError(f"class {c} asks for {count} samples but its measure has only {size} points")
    face = project(projector, targets.points).face_index
    return Quadrature(
        points=targets.points,
        masses=targets.masses.mean(axis=0),
        normals=surface.face_normals[face],
        spacing=quadrature_spacing(surface.area, len(targets.points)),
    )


def _morton_codes(points: np.ndarray, bits: int = 21) -> np.ndarray:
    low, high = points.min(axis=0), points.max(axis=0)
    scaled = (points - low) / np.maximum(high - low, np.finfo(float).tiny)
    grid = np.minimum((scaled * (1 << bits)).astype(np.uint64), np.uint64((1 << bits) - 1))
    code = np.zeros(len(points), dtype=np.uint64)
    for bit in range(bits):
        for axis in range(3):
            code |= ((grid[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    return code


def _stratified_start(
    points: np.ndarray,
    masses: np.ndarray,
    n: int,
    rng: np.random.Generator,
    parts: np.ndarray | None = None,
) -> np.ndarray:
    # indices of one point per 1/n of mass along a Morton curve laid in the principal frame; with
    # parts (connected components), the curve runs through one part after the other, so
    # each part gets its share of the samples to within one
    origin, axes = principal_frame(points, masses)
    codes = _morton_codes((points - origin) @ axes.T)
    order = np.argsort(codes, kind="stable") if parts is None else np.lexsort((codes, parts))
    cumulative = np.cumsum(masses[order])
    quantiles = (np.arange(n) + rng.random(n)) / n
    picks = np.searchsorted(cumulative, quantiles * cumulative[-1])
    # neighbouring stretches can pick the same point at their common end: make picks
    # strictly increasing (m >= 2n leaves room), since coincident samples never separate
    rank = np.arange(n)
    picks = np.maximum.accumulate(np.minimum(picks, len(order) - n + rank) - rank) + rank
    return order[picks]


def quadrature_masses_of(problem: SamplingProblem, class_index: int) -> np.ndarray:
    """The target measure of one class on the whole shared quadrature, shape (m,)."""
    return problem.class_masses[class_index]


# In the layered start, the share of a class's own Lloyd centroid in each step (the rest is
# the centroid among all the samples placed so far)
_OWN_SHARE = 0.15


def _layered_start(
    quad_features: np.ndarray,
    masses: np.ndarray,
    counts: Sequence[int],
    rng: np.random.Generator,
    parts: np.ndarray | None,
    lloyd_steps: int,
) -> np.ndarray:
    # classes laid one after the other, the sparsest first: the first stratified and spread
    # by Lloyd steps on its own; every later one stratified, then Lloyd steps that mostly
    # fill the gaps of the classes already placed (which stay put) and a little spread it
    # on its own. Each class and the union start near blue noise, so that the class plans
    # do not first pull the union apart. Returns the samples numbered class by class.
    quad_points = quad_features[:, :3]
    placed = np.empty((0, quad_features.shape[1]))
    layers: dict[int, np.ndarray] = {}
    for c in np.argsort(counts, kind="stable"):
        layer = quad_features[_stratified_start(quad_points, masses, int(counts[c]), rng, parts)]
        for _ in range(lloyd_steps if not layers else 2 * lloyd_steps):
            own = voronoi_centroids(layer, quad_features, masses)
            if not layers:
                layer = own
                continue
            among_all = voronoi_centroids(np.vstack([placed, layer]), quad_features, masses)[len(placed) :]
            layer = _OWN_SHARE * own + (1 - _OWN_SHARE) * among_all
        layers[int(c)] = layer
        placed = np.vstack([placed, layer])
    return np.vstack([layers[c] for c in range(len(counts))])[:, :3]


def initial_state(problem: SamplingProblem, seed: SeedLike = None) -> SamplerState:
    """A seeded, stratified start: one quadrature point per 1/N of mass along a Morton
    curve, then a few Lloyd steps; several classes laid in layers.

    Ordering the quadrature along a space-filling curve and picking one point at a random
    quantile inside each of N equal-mass stretches gives exactly N distinct, well spread
    points. The curve's jumps leave some close pairs; Lloyd steps (hard nearest-sample
    assignment) push those apart, which the entropic update is slow to do when a pair is
    closer than sqrt(eps). Several classes of one target are laid in layers, the sparsest
    first: each later class is stratified, then Lloyd steps mostly fill the gaps of the
    classes already placed, so that each class and the union start close to blue noise.
    (Interleaving the labels of one stratified layout along the curve instead leaves the
    classes poor, delta_avg 0.63 for two classes on the square; the class plans then pull
    the union apart, down to 0.52, before both recover over some 80 iterations.) Classes
    whose targets differ (densities of their own, point measures) start each on its own
    target instead, as a class started where its density is zero would never be pulled
    to it.

    Parameters
    ----------
    problem : SamplingProblem
    seed : None, int or numpy.random.Generator

    Returns
    -------
    SamplerState
    """
    rng = np.random.default_rng(seed)
    quadrature = problem.quadrature
    class_masses = [quadrature_masses_of(problem, c) for c in range(problem.spec.n_classes)]
    geodesic = problem.geodesic
    parts = None if geodesic is None else geodesic.component
    if geodesic is None:
        quad_features = quadrature.points
    else:
        # Lloyd steps in (position, normal, component): cells do not reach across a thin
        # gap, nor from one connected component to another
        scale = np.sqrt(problem.surface.area / problem.n)
        apart = 10.0 * np.ptp(quadrature.points, axis=0).max() + scale
        quad_features = np.hstack([quadrature.points, scale * quadrature.normals, apart * parts[:, None]])

    def stratified(masses: np.ndarray, count: int) -> np.ndarray:
        features = quad_features[_stratified_start(quadrature.points, masses, count, rng, parts)]
        return lloyd_steps(features, quad_features, masses, problem.config.lloyd_steps)[:, :3]

    counts = problem.spec.counts
    if problem.lines is not None:
        points = _start_with_lines(problem, class_masses[0], rng)
    elif len(counts) == 1:
        points = stratified(class_masses[0], problem.n)
    elif problem.shared_target:
        # one target for all: each class is laid into the gaps of the ones before it
        steps = problem.config.lloyd_steps
        points = _layered_start(quad_features, class_masses[0], counts, rng, parts, steps)
    else:
        # classes of different targets (densities, point sets) each start on their own
        points = np.concatenate(
            [
                stratified(masses, count)
                for count, masses in zip(problem.spec.counts, class_masses, strict=True)
            ]
        )
    projection = _projected(problem, points)
    count = len(problem.measures)
    return SamplerState(
        points=projection.points,
        face_index=projection.face_index,
        normals=projection.normals,
        candidates=projection.candidates,
        candidate_anchors=projection.candidate_anchors,
        potentials=(None,) * count,
        neighbours=(None,) * count,
        random_key=int(rng.integers(2**62)),
    )


def _start_with_lines(problem: SamplingProblem, masses: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    # one class with feature lines: a sample at each corner; each branch's samples
    # stratified along it and spread by Lloyd steps in one dimension around the corners;
    # then the others stratified over the surface outside the lines' band and spread by
    # Lloyd steps around the held samples
    lines, quadrature, branch = problem.lines, problem.quadrature, problem.line_branch
    corners, midpoints, lengths = lines.corners, lines.midpoints, lines.lengths
    line_points = np.empty((len(branch), 3))
    for b, pieces in enumerate(lines.branch_pieces):
        own = np.flatnonzero(branch == b)
        line_points[own] = midpoints[
            pieces[_stratified_start(midpoints[pieces], lengths[pieces], len(own), rng)]
        ]
    for _ in range(problem.config.lloyd_steps):
        centroids = voronoi_centroids(np.vstack([line_points, corners]), midpoints, lengths)
        line_points = project_onto_lines(lines, centroids[: len(branch)], branch).points
    held = np.vstack([line_points, corners])
    # the held samples' share of the area is a band of half-width sqrt(3) / 4 spacings
    # along the lines (a hexagonal row's) and a disc at each corner: the others start
    # outside (a band only around the held samples themselves leaves gaps between them,
    # where free samples then stay: capacity CV 0.063 against 0.045 on fandisk)
    spacing = _hex_spacing(problem.surface, problem.n)
    width = np.sqrt(3.0) / 4.0 * spacing
    # only the quadrature points near a piece's midpoint can lie in the band
    near = np.flatnonzero(
        np.isfinite(lines.tree.query(quadrature.points, distance_upper_bound=width + spacing)[0])
    )
    band = np.zeros(quadrature.size, dtype=bool)
    band[near] = project_onto_lines(lines, quadrature.points[near]).distance < width
    if len(corners):
        band |= cKDTree(corners).query(quadrature.points)[0] < 0.5 * spacing
    free = quadrature.points[
        _stratified_start(quadrature.points, np.where(band, 0.0, masses), problem.n - len(held), rng)
    ]
    free = lloyd_steps(free, quadrature.points, masses, problem.config.lloyd_steps, held=held)
    return np.vstack([free, held])


@dataclass(frozen=True)
class _Placement:
    # where samples landed: on the surface, the held ones on the feature lines; and the
    # candidate faces of the closest-point search with the positions they were found for
    points: np.ndarray
    face_index: np.ndarray
    normals: np.ndarray
    candidates: np.ndarray | None = None
    candidate_anchors: np.ndarray | None = None


# Candidate faces found for a position serve the closest-point search while the sample is
# within this many spacings sqrt(A / n) of it (a seventh of the projector's pieces' edge).
_CANDIDATE_SLACK = 0.1


def _projected(problem: SamplingProblem, points: np.ndarray, state: SamplerState | None = None) -> _Placement:
    # proposed positions onto the surface; samples on feature lines onto the lines, and
    # the corner samples back to their corners
    projector = problem.projector
    candidates = anchors = None
    if isinstance(projector, SurfaceProjector):
        candidates, anchors = _candidates(problem, points, state)
    normals = None if state is None else state.normals
    projection = project(projector, points, normals=normals, candidates=candidates)
    placed = _Placement(projection.points, projection.face_index, projection.normals, candidates, anchors)
    if problem.lines is None:
        return placed
    lines = problem.lines
    placed = dataclasses.replace(
        placed,
        points=placed.points.copy(),
        face_index=placed.face_index.copy(),
        normals=placed.normals.copy(),
    )
    on_lines = problem.on_lines
    on_line = project_onto_lines(lines, points[on_lines], problem.line_branch)
    placed.points[on_lines] = on_line.points
    placed.face_index[on_lines] = on_line.face_index
    placed.normals[on_lines] = on_line.normals
    at_corners = problem.at_corners
    placed.points[at_corners] = lines.corners
    placed.face_index[at_corners] = lines.corner_faces
    placed.normals[at_corners] = lines.corner_normals
    return placed


def _candidates(
    problem: SamplingProblem, points: np.ndarray, state: SamplerState | None
) -> tuple[np.ndarray, np.ndarray]:
    # the closest-point candidates of each position: those of the last search where the
    # sample stayed within the slack of where it was searched, found again elsewhere
    if state is None or state.candidates is None:
        return candidate_faces(problem.projector, points), points.copy()
    slack = _CANDIDATE_SLACK * np.sqrt(problem.surface.area / problem.n)
    offset = points - state.candidate_anchors
    moved = np.flatnonzero(np.einsum("ij,ij->i", offset, offset) > slack * slack)
    candidates, anchors = state.candidates, state.candidate_anchors
    if len(moved):
        candidates, anchors = candidates.copy(), anchors.copy()
        candidates[moved] = candidate_faces(problem.projector, points[moved])
        anchors[moved] = points[moved]
    return candidates, anchors


# iterations in a row whose relative energy change must stay below tol for a stop
_STEADY = 3


def _sinkhorn_tol(config: SamplerConfig, iteration: int) -> float:
    # geometric tightening from the start tolerance to the final one over the first third
    # of the one-class iteration cap
    steps = max(config.iteration_cap(1) // 3, 1)
    ratio = (config.sinkhorn_tol / config.sinkhorn_start_tol) ** (1 / steps)
    return max(config.sinkhorn_tol, config.sinkhorn_start_tol * ratio**iteration)


def _current_neighbours(
    problem: SamplingProblem, i: int, points: np.ndarray, table: NeighbourTable | None
) -> NeighbourTable:
    # measure i's neighbour table for the samples at ``points``: the last one, refreshed
    measure = problem.measures[i]
    slack = problem.config.neighbour_slack * measure.radius
    quad_points = problem.quadrature_of(measure).points[measure.quad_index]
    trees = problem.quad_trees[i] if problem.quad_trees else None
    return refreshed_table(table, points, quad_points, measure.radius, slack=slack, trees=trees)


@dataclass(frozen=True)
class _MeasureUpdate:
    # what one measure's plan asks of its samples
    barycentre: np.ndarray  # (n_i, 3) desired positions
    potential: np.ndarray
    table: NeighbourTable
    cost: float
    marginal_error: float
    sweeps: int


def _measure_update(
    problem: SamplingProblem, state: SamplerState, i: int, tol: float, max_iter: int | None = None
) -> _MeasureUpdate:
    # the plan of measure i for the current samples, and the barycentre of the mass each
    # sample receives
    config = problem.config
    measure = problem.measures[i]
    quadrature = problem.quadrature_of(measure)
    geodesic = problem.geodesic
    correct_creases = config.crease_correction and problem.surface.planar_extent is None and geodesic is None
    points = state.points[measure.samples]
    quad_points = quadrature.points[measure.quad_index]
    table = _current_neighbours(problem, i, points, state.neighbours[i])
    cost = euclidean_cost(table, points, quad_points, measure.radius)
    sample_normals = state.normals[measure.samples]
    along = None
    if geodesic is not None:
        along = geodesic_cost(geodesic, cost, points, sample_normals, measure.quad_index)
        cost = along.cost
    elif correct_creases:
        # a sample on a feature line is as far from a point of either face through space as
        # along the surface
        exempt = None if problem.held is None else problem.held[measure.samples]
        sharp = None if problem.beside_lines is None else problem.beside_lines[measure.quad_index]
        cost = crease_corrected_cost(
            cost, sample_normals, quadrature.normals[measure.quad_index], exempt=exempt, sharp=sharp
        )
    plan = sinkhorn(
        cost,
        measure.sample_masses,
        measure.quad_masses,
        measure.eps,
        sample_potential=state.potentials[i],
        tol=tol,
        max_iter=config.sinkhorn_max_iter if max_iter is None else max_iter,
    )
    received = plan.sample_marginal()
    barycentre = points.copy()
    moved = received > 0
    if along is not None and along.stretched.any():
        pull = tangent_pull(plan.values, along, points, sample_normals, quad_points)
        barycentre[moved] += pull[moved] / received[moved, None]
    else:
        barycentre[moved] = plan.transpose_apply(quad_points)[moved] / received[moved, None]
    return _MeasureUpdate(
        barycentre=barycentre,
        potential=plan.sample_potential,
        table=table,
        cost=plan.cost,
        marginal_error=plan.marginal_error,
        sweeps=plan.iterations,
    )


def step(problem: SamplingProblem, state: SamplerState) -> SamplerState:
    """One outer iteration: a transport plan per measure, the barycentric update, projection.

    Each sample moves to the weighted mean of the barycentres its measures ask for
    (Eq. 16), normalised by the total weight of the measures that contain it: Eq. 16 as
    written pulls samples towards the origin, since those weights sum to less than one.

    Parameters
    ----------
    problem : SamplingProblem
    state : SamplerState

    Returns
    -------
    SamplerState
        The next state (the input is not modified).
    """
    config = problem.config
    weights = np.array([measure.weight for measure in problem.measures])
    if problem.spec.random_weights:
        weights = weights * np.random.default_rng((state.random_key, state.iteration)).random(len(weights))
    numerator = np.zeros((problem.n, 3))
    denominator = np.zeros(problem.n)
    potentials, tables = list(state.potentials), list(state.neighbours)
    energy, worst_error, sweeps = 0.0, 0.0, 0
    tol = _sinkhorn_tol(config, state.iteration)
    for i, measure in enumerate(problem.measures):
        if measure.weight == 0:
            continue
        update = _measure_update(problem, state, i, tol)
        numerator[measure.samples] += weights[i] * update.barycentre
        denominator[measure.samples] += weights[i]
        potentials[i], tables[i] = update.potential, update.table
        energy += measure.weight * update.cost / (problem.surface.area / len(measure.samples))
        worst_error = max(worst_error, update.marginal_error)
        sweeps += update.sweeps
    target = state.points.copy()
    pulled = denominator > 0
    target[pulled] = numerator[pulled] / denominator[pulled, None]
    theta = config.theta
    proposal = (1 - theta) * state.points + theta * target
    if config.momentum and state.previous_points is not None and problem.shared_target:
        proposal += config.momentum * (state.points - state.previous_points)
    if problem.lines is not None:
        # samples on feature lines take the plain step: over-relaxed along a line they
        # overtake their neighbours and land on them
        on_lines = problem.on_lines
        proposal[on_lines] = target[on_lines]
    projection = _projected(problem, proposal, state)
    history = state.energy_history + (energy,)
    # the over-relaxed energy need not fall monotonically: a turning point is not a stop,
    # so the change must stay below tol for several iterations in a row
    recent = np.asarray(history[-_STEADY - 1 :])
    converged = len(recent) > _STEADY and bool(
        np.all(np.abs(np.diff(recent)) <= config.tol * np.abs(recent[1:]))
    )
    next_state = SamplerState(
        points=projection.points,
        face_index=projection.face_index,
        normals=projection.normals,
        potentials=tuple(potentials),
        neighbours=tuple(tables),
        random_key=state.random_key,
        iteration=state.iteration + 1,
        energy_history=history,
        marginal_error=worst_error,
        sinkhorn_iterations=sweeps,
        converged=converged,
        previous_points=state.points,
        candidates=projection.candidates,
        candidate_anchors=projection.candidate_anchors,
    )
    if _separates_after(problem, next_state.iteration):
        next_state, separated = separate_close_pairs(problem, next_state)
        next_state = dataclasses.replace(next_state, separated=separated)
    return next_state


def _separates_after(problem: SamplingProblem, iteration: int) -> bool:
    # whether the close pairs are pushed apart after this iteration (SamplerConfig.separate_last)
    config = problem.config
    last = config.separate_last
    return bool(last) and iteration > config.iteration_cap(problem.spec.n_classes) - last


def desired_centroids(
    problem: SamplingProblem, state: SamplerState, *, tol: float = 1e-4, max_iter: int = 5000
) -> tuple[np.ndarray, ...]:
    """Where each measure's transport plan would move its samples: the plan barycentres.

    These are the entropic counterparts of the Voronoi centroids of a relaxation method:
    the "desired centroid locations" that the classes and the combined classes may
    disagree on (Qin et al. 2017, Section 3.2). The state is not changed.

    Parameters
    ----------
    problem : SamplingProblem
    state : SamplerState
    tol : float
        L1 tolerance on each plan's sample marginal, tighter than the sampler's own.
    max_iter : int
        Cap on Sinkhorn sweeps per plan.

    Returns
    -------
    tuple of float arrays
        Per measure (``problem.measures``), shape (n_i, 3): the barycentre asked of each of
        its samples, in the order of ``measure.samples``.
    """
    return tuple(
        _measure_update(problem, state, i, tol, max_iter).barycentre for i in range(len(problem.measures))
    )


def sample_surface(
    surface: Surface | PointSurface,
    counts: int | Sequence[int] | ClassSpec,
    config: SamplerConfig | None = None,
    *,
    density: DensityLike | Sequence[DensityLike] = None,
    targets: PointMeasures | None = None,
    seed: SeedLike = None,
    callback: Callable[[SamplerState], None] | None = None,
) -> SampleResult:
    """Run the sampler to convergence (or ``config.iteration_cap``) on a surface.

    Parameters
    ----------
    surface : Surface or PointSurface
    counts : int, sequence of int or ClassSpec
        Exact number of samples (per class).
    config : SamplerConfig, optional
    density : density, or a list of one per class, optional
        See :func:`prepare`.
    targets : PointMeasures, optional
        Discrete class measures instead of densities; see :func:`prepare`.
    seed : None, int or numpy.random.Generator
        Same seed, same output.
    callback : callable, optional
        Called with the state after every iteration (progress bars, viewers).

    Returns
    -------
    SampleResult
    """
    start = time.perf_counter()
    problem = prepare(surface, counts, config, density=density, targets=targets)
    state = initial_state(problem, seed)
    cap = problem.config.iteration_cap(problem.spec.n_classes)
    while state.iteration < cap and not state.converged:
        state = step(problem, state)
        log.debug(
            "iteration %d energy %.6g marginal error %.2e (%d sweeps)",
            state.iteration,
            state.energy_history[-1],
            state.marginal_error,
            state.sinkhorn_iterations,
        )
        if callback is not None:
            callback(state)
    state, separated = finish_run(problem, state)
    return result_from_state(
        problem,
        state,
        seed=seed if isinstance(seed, int) else None,
        seconds=time.perf_counter() - start,
        separated=separated,
    )


# normals facing away more than this: the two sides of a thin gap
_GAP_COSINE = -0.9


def finish_run(problem: SamplingProblem, state: SamplerState) -> tuple[SamplerState, int]:
    """The end of a run after its last iteration: no pair left closer than ``config.min_distance``.

    The last step pushed the close pairs apart itself unless it came before the last
    ``config.separate_last`` of the cap (a run that converged early, or
    ``separate_last=0``); then they are pushed apart here.

    Parameters
    ----------
    problem : SamplingProblem
    state : SamplerState
        The state after the last iteration.

    Returns
    -------
    state : SamplerState
    separated : int
        Samples pushed apart after the last iteration.
    """
    if _separates_after(problem, state.iteration):
        return state, state.separated
    return separate_close_pairs(problem, state)


def separate_close_pairs(problem: SamplingProblem, state: SamplerState) -> tuple[SamplerState, int]:
    """Push samples closer than ``config.min_distance`` spacings apart along the surface.

    Parameters
    ----------
    problem : SamplingProblem
    state : SamplerState

    Returns
    -------
    state : SamplerState
        The state with the pushed samples moved (the input is not modified); the same
        state when nothing applies (no bound, targets that are not uniform, no close pair).
    moved : int
        Samples that moved.
    """
    bound = problem.config.min_distance
    if bound is None or not problem.uniform_target:
        return state, 0
    radius = 0.5 * bound * _hex_spacing(problem.surface, problem.n)
    radii = np.full(problem.n, radius)
    # with geodesic costs, the two sides of a thin gap (far apart along the surface,
    # normals facing away) and separate parts keep their pairs; pairs across a crease or
    # a rounded rim are pushed apart as with Euclidean costs
    apart = None
    if problem.geodesic is not None:
        table = problem.geodesic

        def apart(points: np.ndarray, normals: np.ndarray, pairs: np.ndarray) -> np.ndarray:
            return pairs_apart(table, points, normals, pairs, below_cosine=_GAP_COSINE)

    separation = separate(
        problem.projector,
        state.points,
        state.normals,
        state.face_index,
        radii,
        fixed=problem.held,
        apart=apart,
    )
    if separation.moved == 0:
        return state, 0
    moved = dataclasses.replace(
        state, points=separation.points, normals=separation.normals, face_index=separation.face_index
    )
    return moved, separation.moved


def result_from_state(
    problem: SamplingProblem,
    state: SamplerState,
    *,
    seed: int | None = None,
    seconds: float = float("nan"),
    separated: int = 0,
) -> SampleResult:
    """The samples of a sampler state as a :class:`SampleResult` (e.g. a viewer's current samples).

    Parameters
    ----------
    problem : SamplingProblem
    state : SamplerState
    seed : int, optional
        The integer seed the run started from, recorded in the result's settings.
    seconds : float
        Wall time spent, for the record.
    separated : int
        Samples pushed apart after the last iteration, for the record.

    Returns
    -------
    SampleResult
        Face indices refer to the input mesh's face list.
    """
    surface = problem.surface
    return SampleResult(
        points=state.points,
        normals=state.normals,
        face_index=(
            state.face_index if isinstance(surface, PointSurface) else surface.source_face[state.face_index]
        ),
        classes=problem.classes,
        spec=problem.spec,
        energy_history=np.asarray(state.energy_history),
        iterations=state.iteration,
        converged=state.converged,
        seed=seed,
        config=problem.config,
        quadrature_size=problem.quadrature.size,
        eps_absolute=tuple(measure.eps for measure in problem.measures),
        seconds=seconds,
        area=surface.area,
        on_features=np.zeros(problem.n, dtype=bool) if problem.held is None else problem.held,
        separated=separated,
    )
