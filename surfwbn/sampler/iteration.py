"""One outer iteration: a transport plan per measure, the barycentric update, the projection.

Also the separation of close pairs, which a step applies after each of the last iterations.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .._geometry import hex_spacing
from ..mesh.features import project_onto_lines
from ..mesh.projection import SurfaceProjector, candidate_faces, project
from ..transport.cost import NeighbourTable, crease_corrected_cost, euclidean_cost, refreshed_table
from ..transport.geodesic_cost import geodesic_cost, pairs_apart, tangent_pull
from ..transport.separation import separate
from ..transport.sinkhorn import sinkhorn
from .config import SamplerConfig
from .problem import SamplerState, SamplingProblem

__all__ = ["step", "desired_centroids", "separate_close_pairs"]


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
        last = next_state.iteration >= config.iteration_cap(problem.spec.n_classes)
        steps = _FINAL_PUSH_STEPS if last else _INTERIM_PUSH_STEPS
        next_state, separated = separate_close_pairs(problem, next_state, max_steps=steps)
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


# normals facing away more than this: the two sides of a thin gap
_GAP_COSINE = -0.9


# Push steps of a separation: the last one runs until no pair is left (or the cap); those
# before it only thin the close pairs out, since the next transport step moves the samples
# again, and a surface whose parts overlap keeps re-forming hundreds of pairs each time
_FINAL_PUSH_STEPS = 400
_INTERIM_PUSH_STEPS = 20


def separate_close_pairs(
    problem: SamplingProblem, state: SamplerState, *, max_steps: int = _FINAL_PUSH_STEPS
) -> tuple[SamplerState, int]:
    """Push samples closer than ``config.min_distance`` spacings apart along the surface.

    Parameters
    ----------
    problem : SamplingProblem
    state : SamplerState
    max_steps : int
        Cap on push steps (:func:`surfwbn.transport.separation.separate`).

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
    radius = 0.5 * bound * hex_spacing(problem.surface.area, problem.n)
    radii = np.full(problem.n, radius)
    # with geodesic costs, the two sides of a thin gap (far apart along the surface,
    # normals facing away) and separate parts keep their pairs; pairs across a crease or
    # a rounded rim are pushed apart as with Euclidean costs
    apart = None
    if problem.geodesic is not None:
        table = problem.geodesic

        def apart(points: np.ndarray, normals: np.ndarray, pairs: np.ndarray) -> np.ndarray:
            return pairs_apart(table, points, normals, pairs, below_cosine=_GAP_COSINE)

    # corner samples stay; samples on feature lines slide along their branch
    line_branch = None
    if problem.lines is not None:
        line_branch = np.full(problem.n, -1)
        line_branch[problem.on_lines] = problem.line_branch
    separation = separate(
        problem.projector,
        state.points,
        state.normals,
        state.face_index,
        radii,
        fixed=problem.at_corners,
        apart=apart,
        lines=problem.lines,
        line_branch=line_branch,
        max_steps=max_steps,
    )
    if separation.moved == 0:
        return state, 0
    moved = dataclasses.replace(
        state, points=separation.points, normals=separation.normals, face_index=separation.face_index
    )
    return moved, separation.moved
