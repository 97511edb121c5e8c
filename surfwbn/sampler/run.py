"""The driver: a run from set-up to result, and the end of a run after its last iteration."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence

import numpy as np

from ..classes import ClassSpec, PointMeasures
from ..density import DensityLike
from ..pointcloud import PointSurface
from ..surface import Surface
from .config import SamplerConfig
from .iteration import _separates_after, separate_close_pairs, step
from .preparation import prepare
from .problem import SampleResult, SamplerState, SamplingProblem, SeedLike
from .start import initial_state

__all__ = ["sample_surface", "finish_run", "result_from_state"]

log = logging.getLogger(__name__)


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
