"""The viewer's state and its controls, as plain functions on a frozen :class:`ViewerState`.

Nothing here needs a window: every control of the viewer (a slider, a key, a button) is a
function ``state -> state`` that the pyvista layer (:mod:`surfwbn_viewer.window`) calls before
it redraws. The sampler is driven through its step API (:func:`surfwbn.sampler.prepare`,
:func:`~surfwbn.sampler.initial_state`, :func:`~surfwbn.sampler.step`), one iteration per
``press_step`` or per animation tick.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from surfwbn.analysis import captured_areas, spacing_stats
from surfwbn.exchange import save_samples
from surfwbn.mesh.surface import RefinedSurface, Surface, refine
from surfwbn.sampler import (
    SURFACE_EPS,
    SamplerConfig,
    SampleResult,
    SamplerState,
    SamplingProblem,
    default_eps,
    finish_run,
    initial_state,
    prepare,
    result_from_state,
    step,
)

__all__ = [
    "Controls",
    "Display",
    "ViewerState",
    "PaneStats",
    "new_state",
    "set_count",
    "set_eps",
    "set_iterations",
    "set_seed",
    "press_step",
    "press_run",
    "press_restart",
    "tick",
    "run_to_end",
    "toggle_quadrature",
    "toggle_wireframe",
    "toggle_capacity",
    "toggle_side_by_side",
    "iteration_cap",
    "finished",
    "current_result",
    "save_current",
    "sample_capacity",
    "peer_capacity",
    "pane_stats",
    "poisson_disk_samples",
]

#: Refinement of the capacity reference: pieces of edge sqrt(area / (CAPACITY_PIECES * n)),
#: about 150 pieces per sample, fine enough that the captured areas no longer depend on it.
CAPACITY_PIECES = 30


@dataclass(frozen=True)
class Controls:
    """The sampler settings the user controls.

    Attributes
    ----------
    counts : tuple of int
        Samples per class.
    eps : float
        Entropic regularisation relative to the area per sample (``SamplerConfig.eps``).
    max_iter : int or None
        Iterations a run goes to; None: the sampler's default cap (16, or 80 with several
        classes).
    seed : int
        Seed of the start (and of the Poisson-disk peer).
    """

    counts: tuple[int, ...]
    eps: float = SURFACE_EPS
    max_iter: int | None = None
    seed: int = 0


@dataclass(frozen=True)
class Display:
    """What is drawn.

    Attributes
    ----------
    quadrature : bool
        The quadrature points (the discretised target measure).
    wireframe : bool
        The mesh edges.
    capacity : bool
        Colour each sample by the area it captures over the mean, instead of by class.
    side_by_side : bool
        Open3D's Poisson-disk samples at the same n next to the surfwbn samples.
    view : str
        The side a reset camera shows, one of :data:`surfwbn.render.VIEWS` (``auto``:
        three-quarter from the larger face of the bounding box).
    """

    quadrature: bool = False
    wireframe: bool = False
    capacity: bool = False
    side_by_side: bool = False
    view: str = "auto"

    def __post_init__(self) -> None:
        from surfwbn.render import VIEWS

        if self.view not in VIEWS:
            raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {self.view!r}")


@dataclass(frozen=True)
class ViewerState:
    """Everything the viewer shows, between two controls.

    Attributes
    ----------
    surface : Surface
    source : str
        Where the surface came from (recorded with saved samples).
    controls : Controls
    display : Display
    problem : SamplingProblem
        Prepared for ``controls`` (quadrature, measures, projector).
    sampler : SamplerState
        The current samples and iteration.
    running : bool
        Whether the animation steps on each tick.
    seconds : float
        Sampling time since the start (set-up excluded), in seconds.
    last_step_seconds : float
        Time of the last iteration, in seconds (NaN before the first).
    reference : RefinedSurface or None
        Dense exact-area pieces for the captured areas; present while the capacity
        colouring or the side-by-side view is on.
    peer : (n, 3) float array or None
        Open3D Poisson-disk samples at the same total n; present while side by side.
    peer_capacity : (n,) float array or None
        Captured area over the mean of each Poisson-disk sample (they do not move, so it
        is computed once).
    message : str
        The last thing a control reports (a saved file, a finished run).
    """

    surface: Surface
    source: str
    controls: Controls
    display: Display
    problem: SamplingProblem
    sampler: SamplerState
    running: bool = False
    seconds: float = 0.0
    last_step_seconds: float = float("nan")
    reference: RefinedSurface | None = None
    peer: np.ndarray | None = None
    peer_capacity: np.ndarray | None = None
    message: str = ""

    @property
    def n(self) -> int:
        """Total number of samples."""
        return self.problem.n

    @property
    def iteration(self) -> int:
        """Iterations done."""
        return self.sampler.iteration


@dataclass(frozen=True)
class PaneStats:
    """Uniformity of one pane's samples.

    Attributes
    ----------
    delta_min, delta_avg : float
        Nearest-neighbour distance over the hexagonal spacing (minimum and mean).
    capacity_cv : float
        Coefficient of variation of the areas the samples capture.
    n : int
        Number of samples.
    """

    delta_min: float
    delta_avg: float
    capacity_cv: float
    n: int


def _counts(counts: int | Sequence[int]) -> tuple[int, ...]:
    values = (counts,) if isinstance(counts, (int, np.integer)) else tuple(counts)
    if not values:
        raise ValueError("give at least one class count")
    for value in values:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
            raise ValueError(f"n must be a positive integer per class, got {value!r}")
    return tuple(int(v) for v in values)


def _config(controls: Controls) -> SamplerConfig:
    return SamplerConfig(eps=controls.eps, max_iter=controls.max_iter)


def _derived(state: ViewerState) -> ViewerState:
    # the capacity reference and the Poisson-disk peer exist exactly while they are shown
    needs_reference = state.display.capacity or state.display.side_by_side
    reference = state.reference if needs_reference else None
    if needs_reference and reference is None:
        reference = refine(state.surface, np.sqrt(state.surface.area / (CAPACITY_PIECES * state.n)))
    peer = state.peer if state.display.side_by_side else None
    peer_capacity = state.peer_capacity if peer is not None else None
    if state.display.side_by_side and peer is None:
        peer = poisson_disk_samples(state.surface, state.n, seed=state.controls.seed)
        captured = captured_areas(peer, reference.centroids, reference.areas)
        peer_capacity = captured / captured.mean()
    return dataclasses.replace(state, reference=reference, peer=peer, peer_capacity=peer_capacity)


def _start(state: ViewerState, problem: SamplingProblem, controls: Controls) -> ViewerState:
    sampler = initial_state(problem, seed=controls.seed)
    return dataclasses.replace(
        state,
        controls=controls,
        problem=problem,
        sampler=sampler,
        running=False,
        seconds=0.0,
        last_step_seconds=float("nan"),
    )


def new_state(
    surface: Surface,
    counts: int | Sequence[int],
    *,
    eps: float | None = None,
    max_iter: int | None = None,
    seed: int = 0,
    display: Display | None = None,
    source: str = "",
) -> ViewerState:
    """The viewer at the seeded start of a run.

    Parameters
    ----------
    surface : Surface
    counts : int or sequence of int
        Samples per class.
    eps, max_iter, seed
        See :class:`Controls`; eps None is the surface's default
        (:func:`surfwbn.sampler.default_eps`).
    display : Display, optional
        What to draw; nothing extra by default.
    source : str
        The surface's origin, recorded with saved samples.

    Returns
    -------
    ViewerState
        At iteration 0, not running.

    Raises
    ------
    ValueError
        If a count is not a positive integer, or a setting is out of range.
    """
    eps = default_eps(surface) if eps is None else eps
    controls = Controls(counts=_counts(counts), eps=eps, max_iter=max_iter, seed=seed)
    problem = prepare(surface, list(controls.counts), _config(controls))
    sampler = initial_state(problem, seed=seed)
    state = ViewerState(
        surface=surface,
        source=source,
        controls=controls,
        display=display or Display(),
        problem=problem,
        sampler=sampler,
    )
    return _derived(state)


def set_count(state: ViewerState, counts: int | Sequence[int]) -> ViewerState:
    """New samples per class: a new quadrature and a fresh start.

    An int sets every class to that count; a sequence gives one count per class (and may
    change the number of classes).
    """
    if isinstance(counts, (int, np.integer)) and not isinstance(counts, bool):
        counts = (counts,) * len(state.controls.counts)
    controls = dataclasses.replace(state.controls, counts=_counts(counts))
    problem = prepare(state.surface, list(controls.counts), _config(controls))
    fresh = dataclasses.replace(state, reference=None, peer=None, message="")
    return _derived(_start(fresh, problem, controls))


def set_eps(state: ViewerState, eps: float) -> ViewerState:
    """A new ε (relative to the area per sample): new measures and a fresh start."""
    controls = dataclasses.replace(state.controls, eps=float(eps))
    problem = prepare(state.surface, list(controls.counts), _config(controls))
    return _start(dataclasses.replace(state, message=""), problem, controls)


def set_iterations(state: ViewerState, max_iter: int | None) -> ViewerState:
    """A new iteration cap; the current samples are kept (a run goes on to the new cap)."""
    controls = dataclasses.replace(state.controls, max_iter=None if max_iter is None else int(max_iter))
    problem = dataclasses.replace(state.problem, config=_config(controls))
    return dataclasses.replace(state, controls=controls, problem=problem, message="")


def set_seed(state: ViewerState, seed: int) -> ViewerState:
    """A new seed: a fresh start of the same problem (and new Poisson-disk samples)."""
    controls = dataclasses.replace(state.controls, seed=int(seed))
    fresh = dataclasses.replace(state, peer=None, message="")
    return _derived(_start(fresh, state.problem, controls))


def iteration_cap(state: ViewerState) -> int:
    """The iteration a run stops at."""
    return state.problem.config.iteration_cap(state.problem.spec.n_classes)


def finished(state: ViewerState) -> bool:
    """Whether a run would stop here: the energy has converged or the cap is reached."""
    return state.sampler.converged or state.sampler.iteration >= iteration_cap(state)


def press_step(state: ViewerState) -> ViewerState:
    """One iteration of the sampler (:func:`surfwbn.sampler.step`), whatever the cap."""
    start = time.perf_counter()
    sampler = step(state.problem, state.sampler)
    took = time.perf_counter() - start
    return dataclasses.replace(
        state, sampler=sampler, seconds=state.seconds + took, last_step_seconds=took, message=""
    )


def press_run(state: ViewerState) -> ViewerState:
    """Start or pause the animation; a finished run starts again from the seeded start."""
    if state.running:
        return dataclasses.replace(state, running=False, message="paused")
    if finished(state):
        state = _start(state, state.problem, state.controls)
    return dataclasses.replace(state, running=True, message="")


def press_restart(state: ViewerState) -> ViewerState:
    """Back to the seeded start (iteration 0), paused."""
    return dataclasses.replace(_start(state, state.problem, state.controls), message="restarted")


def tick(state: ViewerState) -> ViewerState:
    """One animation frame: a step while running, stopping at convergence or the cap."""
    if not state.running:
        return state
    if not finished(state):
        state = press_step(state)
    if finished(state):
        why = "converged" if state.sampler.converged else "iteration cap"
        # the run's end, as in surfwbn.sample: close pairs pushed apart
        sampler, moved = finish_run(state.problem, state.sampler)
        pushed = f", {moved} samples pushed apart" if moved else ""
        state = dataclasses.replace(
            state,
            sampler=sampler,
            running=False,
            message=f"done: {state.iteration} iterations ({why}){pushed}",
        )
    return state


def run_to_end(state: ViewerState, callback: Callable[[SamplerState], None] | None = None) -> ViewerState:
    """Step until the run stops (convergence or the cap), as ``surfwbn sample`` would.

    ``callback`` gets the sampler's state after each iteration, as the sampler's does.
    """
    state = dataclasses.replace(state, running=True)
    while state.running:
        done = state.iteration
        state = tick(state)
        if callback is not None and state.iteration > done:
            callback(state.sampler)
    return state


def toggle_quadrature(state: ViewerState) -> ViewerState:
    """Show or hide the quadrature points."""
    display = dataclasses.replace(state.display, quadrature=not state.display.quadrature)
    return dataclasses.replace(state, display=display)


def toggle_wireframe(state: ViewerState) -> ViewerState:
    """Show or hide the mesh edges."""
    display = dataclasses.replace(state.display, wireframe=not state.display.wireframe)
    return dataclasses.replace(state, display=display)


def toggle_capacity(state: ViewerState) -> ViewerState:
    """Colour samples by their captured area, or by class."""
    display = dataclasses.replace(state.display, capacity=not state.display.capacity)
    return _derived(dataclasses.replace(state, display=display))


def toggle_side_by_side(state: ViewerState) -> ViewerState:
    """Show or hide Open3D's Poisson-disk samples at the same n next to ours."""
    display = dataclasses.replace(state.display, side_by_side=not state.display.side_by_side)
    return _derived(dataclasses.replace(state, display=display))


def current_result(state: ViewerState) -> SampleResult:
    """The current samples as a :class:`~surfwbn.sampler.SampleResult`."""
    return result_from_state(state.problem, state.sampler, seed=state.controls.seed, seconds=state.seconds)


def save_current(state: ViewerState, path: str | os.PathLike) -> ViewerState:
    """Write the current samples as ``surfwbn sample`` does (format by extension).

    Parameters
    ----------
    state : ViewerState
    path : str or path-like
        ``.npz``, ``.ply``, ``.xyz``, ``.csv``, ``.pcd`` or ``.vtp``.

    Returns
    -------
    ViewerState
        With a message naming the file.

    Raises
    ------
    ValueError, OSError
        If the extension is unknown or the folder missing (nothing is written).
    """
    result = current_result(state)
    # a file sampled as an absolute path (the viewer's source is also "unit square")
    source = str(Path(state.source).resolve()) if Path(state.source).is_file() else state.source
    settings = dict(result.settings(), source=source)
    classes = result.classes if result.spec.n_classes > 1 else None
    written = save_samples(
        Path(path), result.points, result.normals, result.face_index, classes=classes, settings=settings
    )
    return dataclasses.replace(state, message=f"saved {result.n} samples to {written}")


def _reference(state: ViewerState) -> RefinedSurface:
    if state.reference is not None:
        return state.reference
    return refine(state.surface, np.sqrt(state.surface.area / (CAPACITY_PIECES * state.n)))


def sample_capacity(state: ViewerState) -> np.ndarray:
    """Area each current sample captures over the mean, shape (N,); 1 everywhere is ideal."""
    reference = _reference(state)
    captured = captured_areas(state.sampler.points, reference.centroids, reference.areas)
    return captured / captured.mean()


def peer_capacity(state: ViewerState) -> np.ndarray:
    """Captured area over the mean of the Poisson-disk samples, shape (n_peer,)."""
    if state.peer_capacity is None:
        raise ValueError("no Poisson-disk samples: the side-by-side view is off")
    return state.peer_capacity


def pane_stats(points: np.ndarray, area: float, capacity: np.ndarray) -> PaneStats:
    """δ_min, δ_avg and the captured-area CV of one pane.

    Parameters
    ----------
    points : (n, 3) float array
    area : float
        Area of the surface.
    capacity : (n,) float array
        Captured area per sample (any unit; only its CV is used).

    Returns
    -------
    PaneStats
    """
    spacing = spacing_stats(points, area)
    capacity = np.asarray(capacity, dtype=np.float64)
    return PaneStats(
        delta_min=spacing.delta_min,
        delta_avg=spacing.delta_avg,
        capacity_cv=float(capacity.std() / capacity.mean()),
        n=len(points),
    )


def poisson_disk_samples(surface: Surface, n: int, *, seed: int = 0) -> np.ndarray:
    """Open3D's Poisson-disk samples (sample elimination, Yuksel 2015) on the surface.

    Parameters
    ----------
    surface : Surface
    n : int
        Number of samples.
    seed : int
        Seeds Open3D's generator.

    Returns
    -------
    (n, 3) float array

    Raises
    ------
    ImportError
        If open3d is not installed (the ``open3d`` extra).
    """
    try:
        import open3d as o3d
    except ImportError:
        raise ImportError("the side-by-side view needs open3d: pip install 'surfwbn[open3d]'") from None
    o3d.utility.random.seed(int(seed))
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(surface.vertices), o3d.utility.Vector3iVector(surface.faces)
    )
    return np.asarray(mesh.sample_points_poisson_disk(int(n)).points)
