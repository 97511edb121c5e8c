"""Pushing points that are too close apart along the surface.

The transport spreads capacity evenly but does not forbid a close pair: where a part of the
surface is thinner than the sample spacing (the cow's tail, spot's horns) or folds within
a spacing, samples on the two sides, or two samples in a pocket smaller than the kernel,
can end closer than the rest. A short separation after each of the sampler's last
iterations pushes every pair closer than a bound apart along the surface, moving only those
few points, so that the closest pair reaches the bound and the other statistics stay.
Object placement uses the same pushes to keep objects from overlapping.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..mesh.features import FeatureLines, project_onto_lines
from ..mesh.projection import MLSProjector, SurfaceProjector, project

__all__ = ["PairFilter", "Separation", "close_pairs", "separate"]


@dataclass(frozen=True)
class Separation:
    """Points pushed apart until no two are too close.

    Attributes
    ----------
    points : (N, 3) float array
        Positions, on the surface.
    normals : (N, 3) float array
    face_index : (N,) int array
        Face under each position.
    moved : int
        Points that moved.
    overlapping_before, overlapping_after : int
        Points too close to another before and after (0 after unless the step cap was
        reached).
    steps : int
        Push steps taken.
    """

    points: np.ndarray
    normals: np.ndarray
    face_index: np.ndarray
    moved: int
    overlapping_before: int
    overlapping_after: int
    steps: int


#: ``apart(points, normals, pairs) -> (p,) bool``: the pairs (of a (p, 2) index array) to
#: leave as they are, such as those that are far apart along the surface
PairFilter = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def close_pairs(
    points: np.ndarray,
    radii: np.ndarray,
    margin: float = 0.0,
    fixed: np.ndarray | None = None,
    apart: PairFilter | None = None,
    normals: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Pairs closer than the sum of their radii, and how far each must part.

    Parameters
    ----------
    points : (N, 3) float array
    radii : (N,) float array
        Radius of each point (length units).
    margin : float
        Relative clearance beyond the sum of the radii that the parting leaves (so that
        the projection's small pull back stays clear).
    fixed : (N,) bool array, optional
        Points that may not move: pairs of two of them are left out.
    apart : callable, optional
        ``apart(points, normals, pairs)``: True for the pairs to leave out.
    normals : (N, 3) float array, optional
        Unit normals, for ``apart``.

    Returns
    -------
    pairs : (p, 2) int array
    deficit : (p,) float array
        The sum of the radii times ``1 + margin``, less the distance.
    """
    pairs = cKDTree(points).query_pairs(2 * radii.max(), output_type="ndarray")
    return _too_close(points, radii, pairs, margin, fixed, apart, normals)


# Neighbours a moved point's search returns at once; a point with more within reach (only
# in a cluster far denser than the bound) has them found by a ball search
_NEAR_K = 12


def _pairs_near(points: np.ndarray, subset: np.ndarray, tree: cKDTree, reach: float) -> np.ndarray:
    # every pair (i < j) with i or j in ``subset`` closer than ``reach``, found in a tree of
    # earlier positions: ``reach`` covers the farthest any point has moved since
    k = min(_NEAR_K, tree.n)
    distance, index = tree.query(points[subset], k=k, distance_upper_bound=reach)
    distance, index = distance.reshape(len(subset), k), index.reshape(len(subset), k)
    found = np.isfinite(distance) & (index != subset[:, None])
    first = np.broadcast_to(subset[:, None], index.shape)[found]
    second = index[found].astype(np.int64)
    crowded = np.flatnonzero(np.isfinite(distance[:, -1]))
    if len(crowded):
        balls = tree.query_ball_point(points[subset[crowded]], reach)
        sizes = np.array([len(ball) for ball in balls])
        first = np.concatenate([first, np.repeat(subset[crowded], sizes)])
        second = np.concatenate([second, np.concatenate([np.asarray(b, dtype=np.int64) for b in balls])])
        keep = first != second
        first, second = first[keep], second[keep]
    low, high = np.minimum(first, second), np.maximum(first, second)
    # each pair once, in the order np.unique(pairs, axis=0) gives, by a scalar key (a
    # row-wise unique sorts a structured view, ten times slower)
    key = np.unique(low * len(points) + high)
    return np.stack([key // len(points), key % len(points)], axis=1)


def _too_close(
    points: np.ndarray,
    radii: np.ndarray,
    pairs: np.ndarray,
    margin: float,
    fixed: np.ndarray | None,
    apart: PairFilter | None,
    normals: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    # of candidate pairs, those closer than the sum of their radii and left to move
    if len(pairs) and fixed is not None:
        pairs = pairs[~(fixed[pairs[:, 0]] & fixed[pairs[:, 1]])]
    if len(pairs):
        gap = np.linalg.norm(points[pairs[:, 0]] - points[pairs[:, 1]], axis=1)
        need = radii[pairs[:, 0]] + radii[pairs[:, 1]]
        pairs, gap, need = pairs[gap < need], gap[gap < need], need[gap < need]
    if len(pairs) and apart is not None:
        kept = ~apart(points, normals, pairs)
        pairs, gap, need = pairs[kept], gap[kept], need[kept]
    if len(pairs) == 0:
        return pairs.reshape(0, 2), np.empty(0)
    return pairs, need * (1 + margin) - gap


def _some_tangent(normals: np.ndarray) -> np.ndarray:
    # a unit vector perpendicular to each normal: the cross product with the axis it is
    # least aligned with
    axis = np.eye(3)[np.argmin(np.abs(normals), axis=1)]
    tangent = np.cross(normals, axis)
    return tangent / np.linalg.norm(tangent, axis=1, keepdims=True)


def _pair_directions(
    points: np.ndarray, normals: np.ndarray, tangents: np.ndarray, on_line: np.ndarray, pairs: np.ndarray
) -> np.ndarray:
    # (p, 3) unit direction in which the first of each pair moves away from the second:
    # along their chord; coincident points, or points one above the other across a thin
    # gap (their chord along the normal), part along the first one's line if it is on one,
    # else along some tangent direction, one each way
    first, second = pairs[:, 0], pairs[:, 1]
    chord = points[first] - points[second]
    length = np.linalg.norm(chord, axis=1, keepdims=True)
    direction = chord / np.maximum(length, np.finfo(float).tiny)
    along = direction - np.einsum("ij,ij->i", direction, normals[first])[:, None] * normals[first]
    upright = np.linalg.norm(along, axis=1) < 1e-6
    direction[upright] = _some_tangent(normals[first][upright])
    lined = upright & on_line[first]
    direction[lined] = tangents[first][lined]
    return direction


def _pair_shares(
    fixed: np.ndarray, on_line: np.ndarray, tangents: np.ndarray, pairs: np.ndarray, direction: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    # each side's share of the parting, by how freely it moves along the chord: a free
    # point fully, a point on a line as far as its line runs along the chord, a fixed one
    # not at all; half each between two free points
    def mobility(side: np.ndarray) -> np.ndarray:
        along_line = np.abs(np.einsum("ij,ij->i", tangents[side], direction))
        return np.where(fixed[side], 0.0, np.where(on_line[side], along_line, 1.0))

    first, second = mobility(pairs[:, 0]), mobility(pairs[:, 1])
    total = first + second
    share = np.where(total > 0, first / np.maximum(total, np.finfo(float).tiny), 0.0)
    return share, np.where(total > 0, 1.0 - share, 0.0)


def _line_tangents(
    lines: FeatureLines | None, branch: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    # (N,) bool: the points held on a line; (N, 3): the line's unit direction at each
    # (zero elsewhere)
    on_line = branch >= 0
    tangents = np.zeros_like(points)
    if lines is not None and on_line.any():
        tangents[on_line] = project_onto_lines(lines, points[on_line], branch[on_line]).directions
    return on_line, tangents


def separate(
    projector: SurfaceProjector | MLSProjector,
    points: np.ndarray,
    normals: np.ndarray,
    face_index: np.ndarray,
    radii: np.ndarray,
    *,
    fixed: np.ndarray | None = None,
    apart: PairFilter | None = None,
    max_steps: int = 100,
    margin: float = 0.01,
    lines: FeatureLines | None = None,
    line_branch: np.ndarray | None = None,
) -> Separation:
    """Push points closer than the sum of their radii apart along the surface.

    Each step finds every such pair and moves both halfway out of the overlap (to the sum
    times ``1 + margin``) along their chord, taken in each one's tangent plane, then
    returns them to the surface; a fixed point stays and its partner moves the whole way.
    A point held on a feature line moves along its line only, and takes the share of the
    parting that its line's run along the chord allows (its partner the rest).
    Points in no close pair stay where they are.

    Parameters
    ----------
    projector : SurfaceProjector or MLSProjector
        Returns points to the surface (see :func:`surfwbn.mesh.projection.project`).
    points : (N, 3) float array
        Positions on the surface.
    normals : (N, 3) float array
        Unit normals there.
    face_index : (N,) int array
        Faces (of the projector's surface) under the positions.
    radii : (N,) float array
        Radius of each point (length units).
    fixed : (N,) bool array, optional
        Points that may not move.
    apart : callable, optional
        ``apart(points, normals, pairs)``: True for the pairs to leave as they are (with geodesic
        costs, pairs close through space but far apart along the surface).
    max_steps : int
        Cap on push steps.
    margin : float
        Relative clearance a push leaves beyond the sum of the radii.
    lines : FeatureLines, optional
        Feature lines that hold some of the points.
    line_branch : (N,) int array, optional
        The branch of ``lines`` (``lines.branch_pieces``) that holds each point, -1 for
        the points off the lines; all off the lines when omitted.

    Returns
    -------
    Separation
    """
    points = np.array(points, dtype=np.float64)
    normals = np.array(normals, dtype=np.float64)
    face_index = np.array(face_index)
    radii = np.asarray(radii, dtype=np.float64)
    fixed = np.zeros(len(points), dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool)
    if line_branch is None or lines is None:
        line_branch = np.full(len(points), -1)
    line_branch = np.asarray(line_branch, dtype=np.int64)
    if line_branch.shape != (len(points),):
        raise ValueError(
            f"line_branch must hold one branch per point ({len(points)}), got shape {line_branch.shape}"
        )
    on_line, tangents = _line_tangents(lines, line_branch, points)
    # later steps: only pairs with a point that just moved can be close (one tree of the
    # starting positions, searched around those points)
    tree, start = cKDTree(points), points.copy()
    candidates = tree.query_pairs(2 * radii.max(), output_type="ndarray")
    pairs, deficit = _too_close(points, radii, candidates, margin, fixed, apart, normals)
    before = len(np.unique(pairs))
    moved = np.zeros(len(points), dtype=bool)
    steps = 0
    while len(pairs) and steps < max_steps:
        first, second = pairs[:, 0], pairs[:, 1]
        direction = _pair_directions(points, normals, tangents, on_line, pairs)
        share_first, share_second = _pair_shares(fixed, on_line, tangents, pairs, direction)
        push = np.zeros_like(points)
        np.add.at(push, first, (share_first * deficit)[:, None] * direction)
        np.add.at(push, second, -(share_second * deficit)[:, None] * direction)
        # in the tangent plane, so that the push runs along the surface; along its line for
        # a point on one
        push -= np.einsum("ij,ij->i", push, normals)[:, None] * normals
        push[on_line] = np.einsum("ij,ij->i", push[on_line], tangents[on_line])[:, None] * tangents[on_line]
        involved = np.zeros(len(points), dtype=bool)
        involved[pairs.ravel()] = True
        involved &= ~fixed
        shift = np.flatnonzero(involved & ~on_line)
        landed = project(projector, points[shift] + push[shift], normals=normals[shift])
        points[shift], normals[shift], face_index[shift] = landed.points, landed.normals, landed.face_index
        slide = np.flatnonzero(involved & on_line)
        if len(slide):
            onto = project_onto_lines(lines, points[slide] + push[slide], line_branch[slide])
            points[slide], normals[slide], face_index[slide] = onto.points, onto.normals, onto.face_index
            tangents[slide] = onto.directions
        shift = np.flatnonzero(involved)
        moved[shift] = True
        steps += 1
        drift = float(np.sqrt(np.max(np.einsum("ij,ij->i", points - start, points - start))))
        if drift > radii.max():
            # a fresh tree once some point has moved a radius: the search's reach stays
            # short (the pairs found are the same, only fewer candidates)
            tree, start, drift = cKDTree(points), points.copy(), 0.0
        near = _pairs_near(points, shift, tree, 2 * radii.max() + drift)
        pairs, deficit = _too_close(points, radii, near, margin, fixed, apart, normals)
    return Separation(
        points=points,
        normals=normals,
        face_index=face_index,
        moved=int(moved.sum()),
        overlapping_before=before,
        overlapping_after=len(np.unique(pairs)),
        steps=steps,
    )
