"""Start layouts: a stratified pick along a Morton curve, spread by Lloyd steps.

One class starts stratified; several classes of one target are laid in layers, each into
the gaps of the ones before it; with feature lines, the held samples are placed on the
lines first and the others around them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from .._geometry import hex_spacing
from .._validate import random_generator
from ..mesh.features import project_onto_lines
from ..mesh.surface import principal_frame
from ..threads import one_blas_thread
from ..transport.quadrature import lloyd_steps, voronoi_centroids
from . import _kernels
from .iteration import _projected
from .problem import SamplerState, SamplingProblem, SeedLike, quadrature_masses_of

__all__ = ["initial_state"]


def _morton_codes(points: np.ndarray, bits: int = 21) -> np.ndarray:
    low, high = points.min(axis=0), points.max(axis=0)
    scaled = (points - low) / np.maximum(high - low, np.finfo(float).tiny)
    grid = np.minimum((scaled * (1 << bits)).astype(np.uint64), np.uint64((1 << bits) - 1))
    if _kernels.AVAILABLE:
        return _kernels.interleaved_bits(grid, bits)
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


def initial_state(problem: SamplingProblem, seed: SeedLike = 0) -> SamplerState:
    """A seeded, stratified start: one quadrature point per 1/N of mass along a Morton
    curve, then a few Lloyd steps; several classes laid in layers.

    Ordering the quadrature along a space-filling curve and picking one point at a random
    quantile inside each of N equal-mass stretches gives exactly N distinct, well spread
    points. The curve's jumps leave some close pairs; Lloyd steps (hard nearest-sample
    assignment) push those apart, which the entropic update is slow to do when a pair is
    closer than sqrt(eps). Several classes of one target are laid in layers, the sparsest
    first: each later class is stratified, then Lloyd steps mostly fill the gaps of the
    classes already placed, so that each class and the union start close to blue noise
    and the class plans do not first pull the union apart. Classes
    whose targets differ (densities of their own, point measures) start each on its own
    target instead, as a class started where its density is zero would never be pulled
    to it.

    Parameters
    ----------
    problem : SamplingProblem
    seed : None, int >= 0 or numpy.random.Generator
        0 by default, so that the same call gives the same output; None draws a fresh seed.

    Returns
    -------
    SamplerState
    """
    with one_blas_thread():  # long, thin matrix products (see surfwbn.threads)
        return _initial_state(problem, seed)


def _initial_state(problem: SamplingProblem, seed: SeedLike) -> SamplerState:
    rng = random_generator(seed)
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
    # where free samples then stay)
    spacing = hex_spacing(problem.surface.area, problem.n)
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
