"""Sharp feature lines of a mesh, and samples held on them.

Along a sharp crease (a CAD model's edges), samples that keep off the crease meet their
neighbours across it through space: two rows at h either side of a right-angled crease are
h sqrt(2) apart, not 2 h. A row of samples on the crease itself has neighbours at the full
spacing along it and on both faces, which is also what a reconstruction of the crease
needs.

The lines are the mesh edges whose faces' normals differ by more than a threshold. Where
lines meet, end or turn sharply they have corners; the chains of edges between corners
are branches, and only branches of at least six spacings are kept (short ones are mostly
the facets of a coarse curved part). Lines closer than a spacing share one row: the
pieces of a branch within a spacing of a longer branch's are dropped (parallel creases,
the touching edges of two parts), and of what is left, runs shorter than three spacings
hold no row. Each corner holds one sample, which stays there; each run (still called a
branch) holds round(L / spacing) - 1 samples of its own, which move along it, L counted
on to the corners its ends stop short of.

A sample on a line takes the transport update like the others and is then moved to the
closest point of its branch instead of the closest point of the surface: for squared
distances, the closest point of a line to the barycentre of a sample's plan minimises its
transport cost along the line, so this is the barycentric step constrained to the line.
The stretch of line within 0.8 spacings of a corner is left to the corner's sample, so
that no line sample comes close to it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from . import _kernels
from .surface import Surface

__all__ = ["FeatureLines", "LineProjection", "sharp_lines", "branch_counts", "project_onto_lines"]

# nearest piece midpoints whose pieces are tried for the closest point of the lines
_CANDIDATES = 8
# a line turning by more than this (degrees) at a vertex has a corner there
_TURN = 30.0
# in sample spacings: the shortest branch kept, the closest two corners (of closer ones
# only the first holds a sample), the stretch of line around a corner that its sample
# holds, the longest piece
_MIN_BRANCH = 6.0
# the sides of a feature: within this many spacings of an edge, every face is within
# _SIDE_ANGLE degrees of one of the edge's two faces, along at least _FLAT_SHARE of a
# branch's length
_SIDE_REACH = 1.0
_SIDE_ANGLE = 35.0
_FLAT_SHARE = 0.5
_CORNER_GAP = 0.8
# in sample spacings: the shortest run of line (of one branch, between its corners or the
# stretches left to another line) that holds a row, and the distance within which two
# lines share one row
_MIN_FRAGMENT = 3.0
_ROW_GAP = 1.0
_CORNER_REACH = 0.8
_PIECE = 0.25


@dataclass(frozen=True)
class FeatureLines:
    """Sharp feature lines as short straight pieces, and their corners.

    Attributes
    ----------
    starts, ends : (k, 3) float arrays
        End points of each piece. Pieces within 0.8 sample spacings of a corner are left
        out: the corner's own sample holds that stretch.
    normals : (k, 3) float array
        Unit mean of the normals of the two faces that meet at the piece's edge.
    faces : (k,) int array
        One of those two faces (index into ``Surface.faces``).
    branch : (k,) int array
        Branch each piece belongs to (a run of touching pieces of a chain of edges
        between two corners, or a closed loop), numbered from 0.
    corners : (c, 3) float array
        Where lines meet, end or turn by more than 30 degrees; of corners closer than
        0.8 spacings, one.
    corner_normals : (c, 3) float array
        Unit area-weighted mean normal of the faces at each corner.
    corner_faces : (c,) int array
        A face at each corner.
    tree : scipy.spatial.cKDTree
        Over the pieces' midpoints.
    branch_pieces : tuple of int arrays
        The pieces of each branch.
    branch_trees : tuple of scipy.spatial.cKDTree
        Over each branch's pieces' midpoints.
    branch_lengths : (b,) float array
        Length of each branch, corner to corner (its pieces and the stretches its corners
        hold; an end that stops short of no corner counts where it is).
    branch_closed : (b,) bool array
        Branches without a corner (closed loops).
    """

    starts: np.ndarray
    ends: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    branch: np.ndarray
    corners: np.ndarray
    corner_normals: np.ndarray
    corner_faces: np.ndarray
    tree: cKDTree = field(repr=False)
    branch_pieces: tuple[np.ndarray, ...] = field(repr=False)
    branch_trees: tuple[cKDTree, ...] = field(repr=False)
    branch_lengths: np.ndarray = field(repr=False)
    branch_closed: np.ndarray = field(repr=False)

    @property
    def n_branches(self) -> int:
        """Number of branches."""
        return len(self.branch_pieces)

    @property
    def lengths(self) -> np.ndarray:
        """(k,) float array: length of each piece."""
        return np.linalg.norm(self.ends - self.starts, axis=1)

    @property
    def midpoints(self) -> np.ndarray:
        """(k, 3) float array: midpoint of each piece."""
        return 0.5 * (self.starts + self.ends)

    @property
    def total_length(self) -> float:
        """Length of the pieces together."""
        return float(self.lengths.sum())


@dataclass(frozen=True)
class LineProjection:
    """Closest points on the feature lines.

    Attributes
    ----------
    points : (n, 3) float array
    normals : (n, 3) float array
        Mean normal of the two faces at each point's edge.
    face_index : (n,) int array
        A face the point lies on (an edge of it).
    distance : (n,) float array
        Distance moved by each point.
    directions : (n, 3) float array or None
        Unit direction of the line at each point (of its piece).
    """

    points: np.ndarray
    normals: np.ndarray
    face_index: np.ndarray
    distance: np.ndarray
    directions: np.ndarray | None = None


def _edge_faces(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # the interior edges of a face list (vertex pairs, smaller index first) and the two
    # faces at each; edges with one face (boundary) or more than two (non-manifold) are
    # left out
    # edge 3 f + j runs from corner j of face f to corner j + 1
    start = faces.ravel().astype(np.int64)
    end = np.roll(faces, -1, axis=1).ravel().astype(np.int64)
    edges = np.stack([np.minimum(start, end), np.maximum(start, end)], axis=1)
    size = int(faces.max()) + 1
    key = edges[:, 0] * size + edges[:, 1]
    if _kernels.AVAILABLE:  # the same stable order, by counting sorts
        order = _kernels.pair_order(edges[:, 0], edges[:, 1], size)
    else:
        order = np.argsort(key, kind="stable")
    key = key[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    counts = np.diff(np.r_[starts, len(key)])
    pairs = starts[counts == 2]
    owner = order // 3
    return edges[order[pairs]], np.stack([owner[pairs], owner[pairs + 1]], axis=1)


def sharp_lines(surface: Surface, *, angle: float, spacing: float) -> FeatureLines | None:
    """The mesh edges whose faces meet at more than ``angle`` degrees, in long branches.

    Parameters
    ----------
    surface : Surface
    angle : float
        Smallest angle between the two faces' normals, in degrees (0 < angle < 180).
    spacing : float
        Sample spacing (length unit): branches shorter than six spacings are dropped,
        corners closer than 0.8 spacings merged, the lines within 0.8 spacings of a
        corner or within a spacing of a longer branch left out, runs of line shorter
        than three spacings dropped, edges cut into pieces of at most a quarter spacing.

    Returns
    -------
    FeatureLines or None
        None if no branch is long enough.
    """
    if not 0 < angle < 180:
        raise ValueError(f"feature angle must lie in (0, 180) degrees, got {angle!r}")
    edges, faces = _edge_faces(surface.faces)
    if len(edges) == 0:
        return None
    normals = surface.face_normals
    cosine = np.einsum("ij,ij->i", normals[faces[:, 0]], normals[faces[:, 1]])
    sharp = cosine < np.cos(np.radians(angle))
    edges, faces = edges[sharp], faces[sharp]
    if len(edges) == 0:
        return None
    vertices = surface.vertices
    length = np.linalg.norm(vertices[edges[:, 1]] - vertices[edges[:, 0]], axis=1)
    branch = _branches(edges, _corner_vertices(edges, vertices))
    branch_length = np.bincount(branch, weights=length)
    keep = branch_length[branch] >= _MIN_BRANCH * spacing
    if not keep.any():
        return None
    # of the long branches, those whose sides are flat along enough of their length
    flat = np.zeros(len(edges), dtype=bool)
    flat[keep] = _flat_sides(surface, edges[keep], faces[keep], spacing)
    flat_length = np.bincount(branch, weights=length * flat, minlength=len(branch_length))
    keep &= flat_length[branch] >= _FLAT_SHARE * branch_length[branch]
    if not keep.any():
        return None
    edges, faces, length, branch = edges[keep], faces[keep], length[keep], branch[keep]
    corner_ids = _spread_corners(_corner_vertices(edges, vertices), vertices, _CORNER_GAP * spacing)
    corners = vertices[corner_ids]
    # each edge cut into equal pieces of at most a quarter spacing
    pieces = np.maximum(np.ceil(length / (_PIECE * spacing)).astype(np.int64), 1)
    edge_of = np.repeat(np.arange(len(edges)), pieces)
    first = np.repeat(np.cumsum(pieces) - pieces, pieces)
    k = np.arange(len(edge_of)) - first
    t0 = (k / pieces[edge_of])[:, None]
    t1 = ((k + 1) / pieces[edge_of])[:, None]
    a, b = vertices[edges[edge_of, 0]], vertices[edges[edge_of, 1]]
    starts, ends = a + t0 * (b - a), a + t1 * (b - a)
    away = np.ones(len(edge_of), dtype=bool)
    if len(corners):
        away = cKDTree(corners).query(0.5 * (starts + ends))[0] >= _CORNER_REACH * spacing
    # lines closer than a spacing to a longer one (parallel creases, the touching edges of
    # two parts) leave it the row
    away[away] = _one_row(0.5 * (starts + ends)[away], branch[edge_of][away], spacing)
    edge_of, starts, ends = edge_of[away], starts[away], ends[away]
    if len(edge_of) == 0:
        return None
    piece_branch, full_length, closed = _fragments(starts, ends, branch[edge_of], corners, spacing)
    kept = piece_branch >= 0
    if not kept.any():
        return None
    edge_of, starts, ends, piece_branch = edge_of[kept], starts[kept], ends[kept], piece_branch[kept]
    mean_normal = normals[faces[:, 0]] + normals[faces[:, 1]]
    mean_normal /= np.maximum(np.linalg.norm(mean_normal, axis=1, keepdims=True), 1e-300)
    corner_normals, corner_faces = _vertex_normals(surface, corner_ids)
    midpoints = 0.5 * (starts + ends)
    order = np.argsort(piece_branch, kind="stable")
    branch_pieces = tuple(np.split(order, np.flatnonzero(np.diff(piece_branch[order])) + 1))
    return FeatureLines(
        starts=starts,
        ends=ends,
        normals=mean_normal[edge_of],
        faces=faces[edge_of, 0],
        branch=piece_branch,
        corners=corners,
        corner_normals=corner_normals,
        corner_faces=corner_faces,
        tree=cKDTree(midpoints),
        branch_pieces=branch_pieces,
        branch_trees=tuple(cKDTree(midpoints[pieces]) for pieces in branch_pieces),
        branch_lengths=full_length,
        branch_closed=closed,
    )


def _one_row(midpoints: np.ndarray, owner: np.ndarray, spacing: float) -> np.ndarray:
    # (k,) bool: the pieces that hold a row. Branches are taken longest first; a piece
    # within _ROW_GAP spacings of a piece of another branch already taken is left out
    gap = _ROW_GAP * spacing
    pairs = cKDTree(midpoints).query_pairs(gap, output_type="ndarray")
    pairs = pairs[owner[pairs[:, 0]] != owner[pairs[:, 1]]]
    keep = np.zeros(len(owner), dtype=bool)
    if len(pairs) == 0:
        return ~keep
    pieces = np.bincount(owner)
    for b in np.argsort(-pieces, kind="stable"):
        if pieces[b] == 0:
            continue
        mine = owner == b
        # the pieces of this branch next to a taken piece of another
        blocked = np.zeros(len(owner), dtype=bool)
        for this, other in ((0, 1), (1, 0)):
            hit = mine[pairs[:, this]] & keep[pairs[:, other]]
            blocked[pairs[hit, this]] = True
        keep[mine & ~blocked] = True
    return keep


def _fragments(
    starts: np.ndarray, ends: np.ndarray, owner: np.ndarray, corners: np.ndarray, spacing: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # the runs of touching pieces of one branch that are long enough to hold a row:
    # (k,) fragment of each piece (-1: too short), (f,) length of each fragment from
    # corner to corner (a free end counts where it is) and (f,) closed loops
    k = len(starts)
    tips = np.vstack([starts, ends])
    piece = np.r_[np.arange(k), np.arange(k)]
    pairs = cKDTree(tips).query_pairs(1e-6 * spacing, output_type="ndarray")
    a, b = piece[pairs[:, 0]], piece[pairs[:, 1]]
    pairs = pairs[(owner[a] == owner[b]) & (a != b)]
    a, b = piece[pairs[:, 0]], piece[pairs[:, 1]]
    links = sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(k, k))
    count, fragment = connected_components(links, directed=False)
    # a tip that meets no other piece of its fragment ends it; one next to a corner
    # reaches on to the corner
    free = np.ones(2 * k, dtype=bool)
    free[pairs.ravel()] = False
    reach = np.zeros(2 * k)
    if len(corners):
        to_corner = cKDTree(corners).query(tips)[0]
        near = free & (to_corner <= (_CORNER_REACH + _PIECE) * spacing)
        reach[near] = to_corner[near]
    pieces = np.linalg.norm(ends - starts, axis=1)
    held = np.bincount(fragment, weights=pieces, minlength=count)
    length = held + np.bincount(fragment[piece], weights=reach, minlength=count)
    closed = np.bincount(fragment[piece], weights=free, minlength=count) == 0
    long = held >= _MIN_FRAGMENT * spacing
    renumber = np.full(count, -1)
    renumber[long] = np.arange(int(long.sum()))
    return renumber[fragment], length[long], closed[long]


def _flat_sides(surface: Surface, edges: np.ndarray, faces: np.ndarray, spacing: float) -> np.ndarray:
    # whether the surface on each side of each edge keeps to its face's plane within the
    # reach of the samples next to it: every face whose centroid lies within _SIDE_REACH
    # spacings of the edge's midpoint is within _SIDE_ANGLE of one of the two faces'
    # normals (a crease between two smooth sides, not a fold of a thin coarse part)
    normals = surface.face_normals
    centroids = surface.corners.mean(axis=1)
    midpoints = surface.vertices[edges].mean(axis=1)
    near = cKDTree(midpoints).sparse_distance_matrix(
        cKDTree(centroids), _SIDE_REACH * spacing, output_type="ndarray"
    )
    owner, face = near["i"].astype(np.int64), near["j"].astype(np.int64)
    closest = np.maximum(
        np.einsum("ij,ij->i", normals[face], normals[faces[owner, 0]]),
        np.einsum("ij,ij->i", normals[face], normals[faces[owner, 1]]),
    )
    off = np.bincount(owner, weights=closest < np.cos(np.radians(_SIDE_ANGLE)), minlength=len(edges))
    return off == 0


def _spread_corners(ids: np.ndarray, vertices: np.ndarray, gap: float) -> np.ndarray:
    # of corners closer than ``gap``, the first in index order
    kept: list[int] = []
    points = vertices[ids]
    taken = np.zeros(len(ids), dtype=bool)
    tree = cKDTree(points)
    for i in range(len(ids)):
        if taken[i]:
            continue
        kept.append(i)
        taken[tree.query_ball_point(points[i], gap)] = True
    return ids[np.asarray(kept, dtype=np.int64)]


def _vertex_normals(surface: Surface, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # area-weighted mean normal of the faces at each vertex of ``ids``, and one such face
    faces = surface.faces
    at = np.isin(faces, ids)
    face_of, corner_of = np.nonzero(at)
    vertex = faces[face_of, corner_of]
    slot = np.searchsorted(np.sort(ids), vertex)
    rank = np.argsort(ids)[slot]  # position in ids
    summed = np.zeros((len(ids), 3))
    np.add.at(summed, rank, surface.face_normals[face_of] * surface.face_areas[face_of, None])
    summed /= np.maximum(np.linalg.norm(summed, axis=1, keepdims=True), 1e-300)
    one_face = np.zeros(len(ids), dtype=np.int64)
    one_face[rank] = face_of
    return summed, one_face


def _branches(edges: np.ndarray, corners: np.ndarray) -> np.ndarray:
    # label of each edge's branch: the chain of edges between two corners (or a closed loop)
    incidence = np.concatenate(
        [
            np.stack([edges[:, 0], np.arange(len(edges))], axis=1),
            np.stack([edges[:, 1], np.arange(len(edges))], axis=1),
        ]
    )
    inner = incidence[~np.isin(incidence[:, 0], corners)]
    inner = inner[np.argsort(inner[:, 0], kind="stable")].reshape(-1, 2, 2)  # two edges each
    links = sp.coo_matrix(
        (np.ones(len(inner)), (inner[:, 0, 1], inner[:, 1, 1])), shape=(len(edges), len(edges))
    )
    return connected_components(links, directed=False)[1]


def _corner_vertices(edges: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    # vertices of the line graph that are not the interior of a straight-ish line: ends,
    # junctions, and turns sharper than _TURN
    n_vertices = len(vertices)
    degree = np.bincount(edges.ravel(), minlength=n_vertices)
    ends = np.concatenate([edges, edges[:, ::-1]])
    ends = ends[degree[ends[:, 0]] == 2]
    order = np.argsort(ends[:, 0], kind="stable")
    ends = ends[order].reshape(-1, 2, 2)  # the two edges at each vertex of degree 2
    middle = ends[:, 0, 0]
    a = vertices[ends[:, 0, 1]] - vertices[middle]
    b = vertices[ends[:, 1, 1]] - vertices[middle]
    cosine = np.einsum("ij,ij->i", a, b) / np.maximum(
        np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300
    )
    turning = middle[cosine > -np.cos(np.radians(_TURN))]
    return np.union1d(np.flatnonzero((degree > 0) & (degree != 2)), turning)


def branch_counts(lines: FeatureLines, spacing: float) -> np.ndarray:
    """How many samples each branch holds between its corners.

    A branch of length L from corner to corner, with a sample at each corner, holds
    round(L / spacing) - 1 samples of its own; a closed loop round(L / spacing).

    Parameters
    ----------
    lines : FeatureLines
    spacing : float
        Distance between neighbouring samples along a line (length unit).

    Returns
    -------
    (b,) int array
        At least one per branch.
    """
    per_branch = np.rint(lines.branch_lengths / spacing) - np.where(lines.branch_closed, 0, 1)
    return np.maximum(per_branch, 1).astype(np.int64)


def project_onto_lines(
    lines: FeatureLines, points: np.ndarray, branch: np.ndarray | None = None
) -> LineProjection:
    """The closest point of the feature lines, or of one branch of them, to each point.

    Parameters
    ----------
    lines : FeatureLines
    points : (n, 3) float array
    branch : (n,) int array, optional
        The branch each point goes onto (any branch when omitted).

    Returns
    -------
    LineProjection

    Notes
    -----
    The pieces whose midpoints are among the point's nearest eight are tried; with pieces
    shorter than the distances of interest this finds the closest piece.
    """
    points = np.asarray(points, dtype=np.float64)
    k = min(_CANDIDATES, len(lines.starts))
    if branch is None:
        candidate = lines.tree.query(points, k=k)[1].reshape(len(points), k)
    else:
        candidate = np.empty((len(points), k), dtype=np.int64)
        for b in np.unique(branch):
            rows = np.flatnonzero(branch == b)
            pieces = lines.branch_pieces[b]
            k_b = min(k, len(pieces))
            found = lines.branch_trees[b].query(points[rows], k=k_b)[1].reshape(len(rows), k_b)
            # fewer pieces than candidates: the last one repeated
            candidate[rows] = pieces[found[:, np.minimum(np.arange(k), k_b - 1)]]
    a, b = lines.starts[candidate], lines.ends[candidate]
    direction = b - a
    span = np.einsum("nkj,nkj->nk", direction, direction)
    t = np.einsum("nkj,nkj->nk", points[:, None, :] - a, direction) / np.maximum(span, 1e-300)
    closest = a + np.clip(t, 0.0, 1.0)[..., None] * direction
    gap = np.linalg.norm(closest - points[:, None, :], axis=2)
    best = np.argmin(gap, axis=1)
    rows = np.arange(len(points))
    piece = candidate[rows, best]
    along = direction[rows, best]
    along /= np.maximum(np.linalg.norm(along, axis=1, keepdims=True), 1e-300)
    return LineProjection(
        points=closest[rows, best],
        normals=lines.normals[piece],
        face_index=lines.faces[piece],
        distance=gap[rows, best],
        directions=along,
    )
