"""Set-up of a run: the quadrature, the projector, the class measures and the feature lines."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._geometry import hex_spacing
from ..mesh.features import FeatureLines, branch_counts, project_onto_lines, sharp_lines
from ..mesh.projection import MLSProjector, SurfaceProjector, build_mls_projector, build_projector, project
from ..mesh.surface import Surface, refine
from ..pointcloud import PointSurface
from ..progress import stage
from ..threads import one_blas_thread
from ..transport.classes import ClassSpec, Measure, PointMeasures, build_measures, class_spec
from ..transport.cost import QuadTrees, quad_trees
from ..transport.density import DensityLike, density_masses
from ..transport.geodesic import GeodesicTable, geodesic_table
from ..transport.quadrature import Quadrature, quadrature_spacing, surface_quadrature
from .config import SamplerConfig, config_for
from .memory import _PROJECTOR_PIECE, _check_memory
from .problem import SamplingProblem, _is_uniform

__all__ = ["prepare"]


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
        Target density (see :func:`surfwbn.transport.density.density_masses`): a callable of
        positions or one value per vertex (per point of a point cloud); one density serves
        every class; uniform when omitted.
    targets : PointMeasures, optional
        Discrete class measures on given points (:func:`surfwbn.transport.classes.point_measures`),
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
    # the set-up's long, thin matrix products run on one BLAS thread (see surfwbn.threads)
    with one_blas_thread():
        return _prepare(surface, counts, config, density=density, targets=targets)


def _prepare(
    surface: Surface | PointSurface,
    counts: int | Sequence[int] | ClassSpec,
    config: SamplerConfig | None,
    *,
    density: DensityLike | Sequence[DensityLike],
    targets: PointMeasures | None,
) -> SamplingProblem:
    config = config_for(surface, config)
    spec = counts if isinstance(counts, ClassSpec) else class_spec(counts)
    n = sum(spec.counts)
    _check_domain(surface, n, config, targets)
    m = int(np.ceil(n / config.quad_ratio)) if targets is None else len(targets.points)
    _check_memory(surface, spec, config, quadrature_size=m)
    with stage("projector"):
        projector = _build_projector(surface, n, config)
    with stage("quadrature"):
        quadrature = _build_quadrature(surface, projector, spec, config, m, density=density, targets=targets)
    densities = _class_densities(density, spec)
    class_masses = _class_masses(surface, quadrature, projector, spec, densities, targets)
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
    geodesic = _geodesic_table(surface, quadrature, measures, config)
    coarse: tuple[Quadrature, ...] = ()
    if targets is None and geodesic is None and spec.n_classes > 1:
        with stage("class quadratures"):
            measures, coarse = _coarse_measures(
                surface, projector, spec, config, densities, measures, quadrature
            )
    held = _held_samples(
        surface, spec, config, quadrature, measures, class_masses, geodesic=geodesic, targets=targets
    )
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
        lines=held.lines,
        on_lines=held.on_lines,
        at_corners=held.at_corners,
        line_branch=held.line_branch,
        beside_lines=held.beside_lines,
    )


def _check_domain(
    surface: Surface | PointSurface, n: int, config: SamplerConfig, targets: PointMeasures | None
) -> None:
    # what a point cloud cannot be asked for: too few points, closest-point projection,
    # geodesic costs, point targets
    if not isinstance(surface, PointSurface):
        return
    if surface.size < 4 * n:
        raise ValueError(
            f"the point cloud has {surface.size} points, fewer than 4 N = {4 * n} for N = {n} samples"
        )
    if config.projection == "closest":
        raise ValueError("closest-point projection needs a mesh; a point cloud uses projection 'mls'")
    if config.metric == "geodesic":
        raise ValueError("geodesic costs need a triangle mesh; a point cloud uses metric 'euclidean'")
    if targets is not None:
        raise ValueError("point targets need a mesh or a planar rectangle, not a point cloud")


def _build_projector(
    surface: Surface | PointSurface, n: int, config: SamplerConfig
) -> SurfaceProjector | MLSProjector:
    # the projector needs pieces smaller than the sample spacing only, not the quadrature's
    # (built before the quadrature: point targets take their normals from it)
    if isinstance(surface, PointSurface):
        return build_mls_projector(surface)
    pieces = refine(surface, _PROJECTOR_PIECE * quadrature_spacing(surface.area, n))
    if config.projection == "mls":
        return build_mls_projector(surface, pieces)
    return build_projector(surface, pieces, candidates=4)


def _build_quadrature(
    surface: Surface | PointSurface,
    projector: SurfaceProjector | MLSProjector,
    spec: ClassSpec,
    config: SamplerConfig,
    m: int,
    *,
    density: DensityLike | Sequence[DensityLike],
    targets: PointMeasures | None,
) -> Quadrature:
    # the shared quadrature: m points of the surface, or the given points; at least two
    # points per sample
    n = sum(spec.counts)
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
    return quadrature


def _class_densities(density: DensityLike | Sequence[DensityLike], spec: ClassSpec) -> list:
    # one density per class: the list given, or the one density for every class
    if isinstance(density, (list, tuple)):
        if len(density) != spec.n_classes:
            raise ValueError(f"give one density per class ({spec.n_classes}), got {len(density)}")
        return list(density)
    return [density] * spec.n_classes


def _class_masses(
    surface: Surface | PointSurface,
    quadrature: Quadrature,
    projector: SurfaceProjector | MLSProjector,
    spec: ClassSpec,
    densities: list,
    targets: PointMeasures | None,
) -> list[np.ndarray]:
    # each class's target measure on the shared quadrature: its density's masses, or its
    # point measure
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
    return class_masses


def _geodesic_table(
    surface: Surface | PointSurface,
    quadrature: Quadrature,
    measures: Sequence[Measure],
    config: SamplerConfig,
) -> GeodesicTable | None:
    # the quadrature pairs farther apart along the surface than through space, within the
    # largest search radius (geodesic metric only; none on the unit square)
    if config.metric == "geodesic" and not surface.planar_square:
        search = max(measure.radius for measure in measures) * (1 + config.neighbour_slack)
        with stage("geodesic table"):
            return geodesic_table(surface, quadrature, search)
    return None


@dataclass(frozen=True)
class _HeldSamples:
    # the feature lines and the samples they hold (all None without lines)
    lines: FeatureLines | None = None
    on_lines: np.ndarray | None = None
    at_corners: np.ndarray | None = None
    line_branch: np.ndarray | None = None
    beside_lines: np.ndarray | None = None


def _held_samples(
    surface: Surface | PointSurface,
    spec: ClassSpec,
    config: SamplerConfig,
    quadrature: Quadrature,
    measures: Sequence[Measure],
    class_masses: Sequence[np.ndarray],
    *,
    geodesic: GeodesicTable | None,
    targets: PointMeasures | None,
) -> _HeldSamples:
    # the sharp lines, the samples they hold, and the quadrature points beside them; lines
    # are looked for with one class of uniform density on a curved mesh, Euclidean metric
    if not (
        config.feature_angle is not None
        and not isinstance(surface, PointSurface)
        and surface.planar_extent is None
        and geodesic is None
        and targets is None
        and spec.n_classes == 1
        and _is_uniform(class_masses[0], quadrature)
    ):
        return _HeldSamples()
    with stage("feature lines"):
        lines, on_lines, at_corners, line_branch = _feature_samples(
            surface, sum(spec.counts), config.feature_angle
        )
    if lines is None:
        return _HeldSamples()
    reach = max(measure.radius for measure in measures)
    beside_lines = _beside_lines(lines, quadrature.points, reach)
    return _HeldSamples(lines, on_lines, at_corners, line_branch, beside_lines)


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


# At most this share of the samples is held on feature lines and their corners.
_FEATURE_SHARE = 0.5


def _feature_samples(
    surface: Surface, n: int, angle: float
) -> tuple[FeatureLines | None, np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    # the sharp lines, and which samples they hold: one at each corner, and on each branch
    # between corners one per hexagonal spacing
    spacing = hex_spacing(surface.area, n)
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
    with stage("trees"):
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
