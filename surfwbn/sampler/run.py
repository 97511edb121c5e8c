"""The driver: a run from set-up to result, and the end of a run after its last iteration."""

from __future__ import annotations

import dataclasses
import logging
import time
import warnings
from collections.abc import Callable, Sequence

import numpy as np
from scipy.spatial import cKDTree

from .._validate import random_generator
from ..mesh.attributes import barycentric_coordinates, colours_at
from ..mesh.surface import Surface, flipped_edges
from ..pointcloud import PointSurface
from ..progress import stage
from ..transport.classes import ClassSpec, PointMeasures
from ..transport.density import DensityLike
from .config import SamplerConfig
from .iteration import _separates_after, separate_close_pairs, step
from .preparation import prepare
from .problem import SampleResult, SamplerState, SamplingProblem, SeedLike
from .start import initial_state

__all__ = ["sample_surface", "finish_run", "result_from_state", "SamplingWarning"]

log = logging.getLogger(__name__)


def sample_surface(
    surface: Surface | PointSurface,
    counts: int | Sequence[int] | ClassSpec,
    config: SamplerConfig | None = None,
    *,
    density: DensityLike | Sequence[DensityLike] = None,
    targets: PointMeasures | None = None,
    seed: SeedLike = 0,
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
    seed : None, int >= 0 or numpy.random.Generator
        0 by default, so that the same call gives the same output; None draws a fresh seed.
    callback : callable, optional
        Called with the state after every iteration (progress bars, viewers).

    Returns
    -------
    SampleResult
    """
    start = time.perf_counter()
    rng = random_generator(seed)  # the run's one generator: a bad seed fails before the set-up
    moved, origin = _centred(surface)
    if origin is not None:
        density, targets, callback = _moved_inputs(origin, density, targets, callback)
    problem = prepare(moved, counts, config, density=density, targets=targets)
    with stage("first layout"):
        state = initial_state(problem, rng)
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
    result = result_from_state(
        problem,
        state,
        seed=None if seed is None or isinstance(seed, np.random.Generator) else int(seed),
        seconds=time.perf_counter() - start,
        separated=separated,
    )
    moved_back = {} if origin is None else {"points": result.points + origin}
    result = dataclasses.replace(result, surface=surface, **moved_back)
    return _with_warnings(result, problem, state)


class SamplingWarning(UserWarning):
    """A run that finished but whose result is doubtful (a plan far from its marginals,
    a mesh whose faces disagree on their orientation); the message says what to change."""


# A mesh is moved to its bounding box's centre for the run when that lies farther from the
# origin than this many bounding-box diagonals (nearer, the digits lost are too few to matter)
_FAR = 10.0
# The last plans may miss their marginals by this many times ``sinkhorn_tol`` before a warning
_MARGINAL_SLACK = 10.0
# Share of a mesh's interior edges that two faces run the same way before a warning
_FLIPPED_SHARE = 0.01


def _centred(surface: Surface | PointSurface) -> tuple[Surface | PointSurface, np.ndarray | None]:
    # the surface moved to its centre when it lies far from the origin, and the offset that
    # moves results back (None: used as it is); planar rectangles stay at the origin
    if isinstance(surface, PointSurface):
        low, high = surface.points.min(axis=0), surface.points.max(axis=0)
        centre, extent = 0.5 * (low + high), float(np.linalg.norm(high - low))
    elif surface.planar_extent is None:
        centre, extent = surface.centre, surface.extent
    else:
        return surface, None
    if np.abs(centre).max() <= _FAR * extent:
        return surface, None
    if isinstance(surface, PointSurface):
        points = surface.points - centre
        holes = surface.holes
        if holes is not None:
            holes = dataclasses.replace(holes, centres=holes.centres - centre)
        return dataclasses.replace(surface, points=points, tree=cKDTree(points), holes=holes), centre
    return dataclasses.replace(surface, vertices=surface.vertices - centre), centre


def _moved_inputs(
    origin: np.ndarray,
    density: DensityLike | Sequence[DensityLike],
    targets: PointMeasures | None,
    callback: Callable[[SamplerState], None] | None,
) -> tuple[object, PointMeasures | None, Callable[[SamplerState], None] | None]:
    # what goes with a surface moved by -origin: callable densities and callbacks still see
    # the input's coordinates, point targets move with the surface
    def shifted(d: object) -> object:
        return (lambda points: d(points + origin)) if callable(d) else d

    density = type(density)(map(shifted, density)) if isinstance(density, (list, tuple)) else shifted(density)
    if targets is not None:
        targets = dataclasses.replace(targets, points=targets.points - origin)
    if callback is not None:
        inner = callback

        def callback(state: SamplerState) -> None:
            inner(
                dataclasses.replace(
                    state,
                    points=state.points + origin,
                    previous_points=None if state.previous_points is None else state.previous_points + origin,
                    candidate_anchors=None,
                )
            )

    return density, targets, callback


def _with_warnings(result: SampleResult, problem: SamplingProblem, state: SamplerState) -> SampleResult:
    # one SamplingWarning per doubt about the result, also kept in its settings
    notes = []
    tolerance = problem.config.sinkhorn_tol
    if np.isfinite(state.marginal_error) and state.marginal_error > _MARGINAL_SLACK * tolerance:
        notes.append(
            f"the last transport plans miss their marginals by {state.marginal_error:.2g} "
            f"(tolerance {tolerance:g}): raise eps (now {problem.config.eps:g}) or "
            f"sinkhorn_max_iter (now {problem.config.sinkhorn_max_iter})"
        )
    surface = problem.surface
    if isinstance(surface, Surface) and surface.planar_extent is None:
        flipped, interior = flipped_edges(surface)
        if interior and flipped > _FLIPPED_SHARE * interior:
            notes.append(
                f"the mesh looks inconsistently oriented: {flipped} of its {interior} interior edges "
                "join faces that run it the same way (flipped faces); fix their orientation"
            )
    for note in notes:
        warnings.warn(note, SamplingWarning, stacklevel=3)
    if not notes and not isinstance(surface, Surface):
        return result
    extra = {"warnings": tuple(notes)}
    if isinstance(surface, Surface):
        extra.update(dropped_faces=surface.dropped_faces, dropped_area=surface.dropped_area)
    return dataclasses.replace(result, **extra)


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
        Face indices refer to the input mesh's face list; its surface is the problem's.
    """
    surface = problem.surface
    barycentric = colors = None
    if isinstance(surface, Surface):
        corners = surface.faces[state.face_index]
        barycentric = barycentric_coordinates(surface.vertices[corners], state.points)
        if surface.colours is not None:
            faces = surface.source_face[state.face_index]
            colors = colours_at(surface.colours, corners, faces, barycentric)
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
        surface=surface,
        barycentric=barycentric,
        colors=colors,
    )
