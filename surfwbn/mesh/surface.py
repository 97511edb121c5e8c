"""The sampling domain: a triangle surface, its areas and normals, and its refinement."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .._validate import points_array, positive_float
from . import _kernels
from .attributes import SurfaceColours, check_colours

__all__ = [
    "Surface",
    "RefinedSurface",
    "make_surface",
    "flipped_edges",
    "DEGENERATE_AREA",
    "planar_rectangle",
    "unit_square",
    "refine",
    "piece_count",
    "principal_frame",
    "vertex_normals",
]


@dataclass(frozen=True)
class Surface:
    """A triangle surface with its non-degenerate faces.

    Attributes
    ----------
    vertices : (n_v, 3) float array
        Vertex positions (any unit; every statistic is reported relative to the area).
    faces : (n_f, 3) int array
        Vertex indices of the faces of positive area.
    face_areas : (n_f,) float array
        Area of each face.
    face_normals : (n_f, 3) float array
        Unit normal of each face (right-hand rule on the vertex order).
    source_face : (n_f,) int array
        Index of each face in the input face list (degenerate input faces are dropped,
        so this maps back to the caller's numbering).
    area : float
        Total area.
    planar_extent : (float, float) or None
        Width and height of a planar rectangle [0, w] x [0, h] at z = 0 made by
        :func:`planar_rectangle` (or :func:`unit_square`), which then gets a regular grid
        quadrature; None for any other surface.
    dropped_faces : int
        Input faces dropped as degenerate (area below ``DEGENERATE_AREA`` times the
        squared bounding-box diagonal).
    dropped_area : float
        Their total area.
    colours : SurfaceColours or None
        The colour of the surface (vertex or face colours, or a texture) where the mesh has
        one; sampled into ``SampleResult.colors``.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_areas: np.ndarray
    face_normals: np.ndarray
    source_face: np.ndarray
    area: float
    planar_extent: tuple[float, float] | None = None
    dropped_faces: int = 0
    dropped_area: float = 0.0
    colours: SurfaceColours | None = None

    @property
    def centre(self) -> np.ndarray:
        """(3,) float array: the centre of the bounding box of the faces' vertices.

        The sampler works on the mesh moved by ``-centre`` (see :func:`centred`): a mesh
        far from the origin keeps the digits its own size needs.
        """
        low, high = self._used_bounds
        return 0.5 * (low + high)

    @property
    def extent(self) -> float:
        """The diagonal of the faces' bounding box: the mesh's own length scale."""
        low, high = self._used_bounds
        return float(np.linalg.norm(high - low))

    @cached_property
    def _used_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        # (3,) lowest and highest coordinates of the vertices the faces use (min and max
        # are exact: the same as over the faces' corners, without gathering them)
        used = np.zeros(len(self.vertices), dtype=bool)
        used[self.faces.ravel()] = True
        vertices = self.vertices[used]
        return vertices.min(axis=0), vertices.max(axis=0)

    @property
    def planar_square(self) -> bool:
        """Whether this is the unit square of :func:`unit_square`."""
        return self.planar_extent == (1.0, 1.0)

    @cached_property
    def corners(self) -> np.ndarray:
        """(n_f, 3, 3) float array: the corners of each face, not to be written to.

        Gathered once and shared by the refinements, the projector and the quadrature's
        frame, which all start from it (it stays writeable: the compiled kernels take it
        as it is, without a read-only variant of each).
        """
        return self.vertices[self.faces]

    @cached_property
    def _edge_shape(self) -> tuple[np.ndarray, np.ndarray]:
        # (n_f,) longest edge and height over it of each face: what a refinement plan
        # needs of every face, whatever its edge bound
        if _kernels.AVAILABLE:
            return _kernels.face_shape(self.corners)
        edges = self.corners - np.roll(self.corners, 1, axis=1)  # edge i ends at corner i
        longest = np.linalg.norm(edges, axis=2).max(axis=1)
        double_area = np.linalg.norm(np.cross(edges[:, 1], edges[:, 2]), axis=1)
        height = double_area / np.maximum(longest, np.finfo(float).tiny)
        return longest, height


def _triangle_cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    corners = vertices[faces]
    return np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])


def make_surface(
    vertices: object,
    faces: object,
    *,
    planar_extent: tuple[float, float] | None = None,
    colours: SurfaceColours | None = None,
) -> Surface:
    """Validate a triangle mesh and build a :class:`Surface`.

    Parameters
    ----------
    vertices : (n_v, 3) float array_like
        Vertex positions; all must be finite.
    faces : (n_f, 3) int array_like
        Triangles as vertex indices. Faces of zero area (repeated or collinear vertices, or
        an area below ``DEGENERATE_AREA`` of the squared bounding-box diagonal) are dropped;
        duplicate vertices and several connected components are fine.
    planar_extent : (float, float), optional
        Set by :func:`planar_rectangle` only (see :class:`Surface`).
    colours : SurfaceColours, optional
        The mesh's colours: per vertex, per face of ``faces`` or a texture.

    Returns
    -------
    Surface

    Raises
    ------
    ValueError
        If there are no faces, an index is out of range, a coordinate is NaN or infinite,
        the total area is zero, the dropped faces hold more than 1 % of the area, or the
        colours do not fit the mesh (:func:`~surfwbn.mesh.attributes.check_colours`).
    """
    vertex_array = points_array(vertices, "vertices")
    face_array = np.asarray(faces)
    if face_array.size == 0:
        raise ValueError("the mesh has no faces (is it a point cloud?)")
    if face_array.ndim != 2 or face_array.shape[1] != 3:
        raise ValueError(f"faces must have shape (n_f, 3) (triangles), got {face_array.shape}")
    if not np.issubdtype(face_array.dtype, np.integer):
        raise ValueError(f"faces must hold integer vertex indices, got dtype {face_array.dtype}")
    face_array = face_array.astype(np.int64)
    if face_array.min() < 0 or face_array.max() >= len(vertex_array):
        raise ValueError(
            f"face indices must lie in [0, {len(vertex_array) - 1}], "
            f"got [{face_array.min()}, {face_array.max()}]"
        )
    # areas and normals from the corners moved to the bounding box's centre: far from the
    # origin the differences stay exact and the threshold follows the mesh's own size
    used = vertex_array[face_array]
    low, high = used.min(axis=(0, 1)), used.max(axis=(0, 1))
    cross = _triangle_cross(vertex_array - 0.5 * (low + high), face_array)
    double_area = np.linalg.norm(cross, axis=1)
    diagonal = float(np.linalg.norm(high - low))
    keep = double_area > 2 * DEGENERATE_AREA * max(diagonal, np.finfo(float).tiny) ** 2
    if not keep.any():
        raise ValueError(
            f"the mesh has zero area: all {len(face_array)} faces are degenerate "
            f"(area below {DEGENERATE_AREA:.0e} of the squared bounding-box diagonal)"
        )
    areas = 0.5 * double_area[keep]
    dropped_area = float(0.5 * double_area[~keep].sum())
    _check_dropped(int((~keep).sum()), dropped_area, dropped_area + float(areas.sum()))
    if colours is not None:
        colours = check_colours(colours, len(vertex_array), face_array)
    return Surface(
        vertices=vertex_array,
        faces=face_array[keep],
        face_areas=areas,
        face_normals=cross[keep] / double_area[keep, None],
        source_face=np.flatnonzero(keep),
        area=float(areas.sum()),
        planar_extent=planar_extent,
        dropped_faces=int((~keep).sum()),
        dropped_area=dropped_area,
        colours=colours,
    )


# A face is degenerate below this area relative to the squared diagonal of the mesh's
# bounding box (rounding of the cross product is about 1e-16 of it); at most this share of
# the area may be dropped as degenerate
DEGENERATE_AREA = 1e-14
_DROPPED_SHARE = 0.01


def _check_dropped(count: int, dropped: float, total: float) -> None:
    # more than a sliver of the area in degenerate faces: the mesh is not what it seems
    if total > 0 and dropped > _DROPPED_SHARE * total:
        raise ValueError(
            f"{count} degenerate faces hold {100 * dropped / total:.2g} % of the mesh's area, "
            f"more than {100 * _DROPPED_SHARE:g} %: the mesh is too thin for its bounding box"
        )


def flipped_edges(surface: Surface) -> tuple[int, int]:
    """Interior edges whose two faces run them the same way, a sign of flipped faces.

    Two consistently oriented faces traverse the edge they share in opposite directions;
    only edges of exactly two faces (by vertex index) count, so an unwelded mesh has none.

    Parameters
    ----------
    surface : Surface

    Returns
    -------
    flipped : int
        Interior edges traversed the same way by both their faces.
    interior : int
        Edges shared by exactly two faces.

    Examples
    --------
    >>> flipped_edges(unit_square())
    (0, 1)
    """
    start = surface.faces.ravel()
    end = np.roll(surface.faces, -1, axis=1).ravel()
    key = np.minimum(start, end) * len(surface.vertices) + np.maximum(start, end)
    _, inverse, count = np.unique(key, return_inverse=True, return_counts=True)
    forward = np.bincount(inverse.ravel(), weights=start < end, minlength=len(count))
    interior = count == 2
    return int((interior & (forward != 1)).sum()), int(interior.sum())


def planar_rectangle(width: float, height: float) -> Surface:
    """The planar rectangle [0, width] x [0, height] at z = 0 (an image's domain).

    Parameters
    ----------
    width, height : float
        Side lengths, positive.

    Returns
    -------
    Surface
        Two triangles, normal +z, with ``planar_extent=(width, height)``: its quadrature
        is a regular grid of square cells.

    Examples
    --------
    >>> planar_rectangle(2.0, 0.5).area
    1.0
    """
    width, height = positive_float(width, "width"), positive_float(height, "height")
    vertices = np.array([[0, 0, 0], [width, 0, 0], [width, height, 0], [0, height, 0]], dtype=np.float64)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    return make_surface(vertices, faces, planar_extent=(width, height))


def unit_square() -> Surface:
    """The planar unit square [0, 1]^2 at z = 0, the paper's 2D setting.

    Returns
    -------
    Surface
        ``planar_rectangle(1, 1)``.

    Examples
    --------
    >>> unit_square().area
    1.0
    """
    return planar_rectangle(1.0, 1.0)


@dataclass(frozen=True)
class RefinedSurface:
    """A fine, exact partition of a :class:`Surface` into small equal-area pieces.

    Each face is split into k^2 congruent sub-triangles (a regular barycentric lattice) with
    k chosen per face so that no sub-triangle edge is longer than ``max_edge``; each piece
    is represented by its centroid and area.

    Attributes
    ----------
    centroids : (n_p, 3) float array
        Centroid of each piece.
    areas : (n_p,) float array
        Area of each piece; they sum to the surface area.
    parent_face : (n_p,) int array
        Index into ``Surface.faces`` of the face each piece lies in.
    max_edge : float
        The edge-length bound used.
    """

    centroids: np.ndarray
    areas: np.ndarray
    parent_face: np.ndarray
    max_edge: float


def _lattice_centroids(k: int) -> np.ndarray:
    # barycentric (b1, b2) of the centroids of the k^2 sub-triangles of a k-lattice
    i, j = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    up = (i + j) <= k - 1
    down = (i + j) <= k - 2
    upward = np.column_stack([i[up] + 1 / 3, j[up] + 1 / 3])
    downward = np.column_stack([i[down] + 2 / 3, j[down] + 2 / 3])
    return np.vstack([upward, downward]) / k


# A face whose height over its longest edge is at most this share of the edge bound, and
# whose longest edge takes at least _STRIP_DIVISIONS divisions, is cut into strips across
# its length (about 2 l / max_edge pieces) instead of the k^2 of a lattice
_STRIP_HEIGHT = 0.5
_STRIP_DIVISIONS = 4


@dataclass(frozen=True)
class _Plan:
    # how each face is refined: lattice divisions k (k^2 pieces), or strips (strip faces
    # split at the foot of the height into two right triangles of k1 and k2 steps)
    divisions: np.ndarray
    strip: np.ndarray
    tip: np.ndarray
    top: np.ndarray
    steps: np.ndarray

    @property
    def count(self) -> int:
        lattice = self.divisions[~self.strip]
        return int((lattice.astype(np.float64) ** 2).sum() + (2 * self.steps - 1).sum())


def _plan(surface: Surface, max_edge: float) -> _Plan:
    # lattice divisions from the longest edge; needles cut into strips along it
    longest, height = surface._edge_shape
    divisions = np.maximum(np.ceil(longest / max_edge - 1e-9), 1).astype(np.int64)
    strip = (height <= _STRIP_HEIGHT * max_edge) & (divisions >= _STRIP_DIVISIONS)
    faces = np.flatnonzero(strip)
    corners = surface.corners[faces]
    lengths = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2)
    # the longest edge runs from corner e-1 to corner e; the apex is corner e+1; the foot
    # of the height splits the face into two right triangles, each a tip, the foot and the apex
    e = lengths.argmax(axis=1)
    rows = np.arange(len(faces))
    start, end, apex = (corners[rows, (e + shift) % 3] for shift in (-1, 0, 1))
    base = end - start
    t = np.clip(np.einsum("ij,ij->i", apex - start, base) / np.einsum("ij,ij->i", base, base), 0, 1)
    foot = start + t[:, None] * base
    step = np.sqrt(max_edge**2 - height[faces] ** 2)
    tip = np.concatenate([start, end])
    top = np.concatenate([apex, apex])
    legs = np.linalg.norm(np.concatenate([foot - start, end - foot]), axis=1)
    steps = np.maximum(np.ceil(legs / np.concatenate([step, step]) - 1e-9), 1).astype(np.int64)
    feet = np.concatenate([foot, foot])
    return _Plan(divisions, strip, np.stack([tip, feet, top], axis=1), np.concatenate([t, 1 - t]), steps)


def piece_count(surface: Surface, max_edge: float) -> int:
    """The number of pieces ``refine(surface, max_edge)`` makes, counted without making them.

    Parameters
    ----------
    surface : Surface
    max_edge : float

    Returns
    -------
    int

    Examples
    --------
    >>> piece_count(unit_square(), 0.25)
    72
    """
    return _plan(surface, max_edge).count


def _strip_pieces(plan: _Plan, areas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # centroids and areas of the strips of right triangles (tip, foot, apex) cut into
    # ``steps`` steps from the tip: step i is the triangles (b_i, b_i+1, t_i+1) and, but for
    # the first, (b_i, t_i+1, t_i), where b and t run from the tip to the foot and the apex
    tip, foot, apex = plan.tip[:, 0], plan.tip[:, 1], plan.tip[:, 2]
    k = plan.steps
    owner = np.repeat(np.arange(len(k)), 2 * k - 1)
    first = np.cumsum(2 * k - 1) - (2 * k - 1)
    rank = np.arange(len(owner)) - first[owner]
    lower = rank < k[owner]
    i = np.where(lower, rank, rank - k[owner] + 1).astype(np.float64)
    kk = k[owner].astype(np.float64)
    along = np.where(lower, 2 * i + 1, i) / (3 * kk)
    across = np.where(lower, i + 1, 2 * i + 1) / (3 * kk)
    centroids = tip[owner] + along[:, None] * (foot - tip)[owner] + across[:, None] * (apex - tip)[owner]
    share = np.where(lower, i + 1, i) / kk**2
    return centroids, areas[owner] * plan.top[owner] * share


def refine(surface: Surface, max_edge: float) -> RefinedSurface:
    """Split every face into pieces with edges at most ``max_edge``.

    A face is split into k^2 equal sub-triangles, k from its longest edge; a needle (its
    height at most half of ``max_edge``) is cut into strips across its length instead,
    about 2 l / ``max_edge`` pieces rather than (l / ``max_edge``)^2.

    Parameters
    ----------
    surface : Surface
    max_edge : float
        Edge-length bound, in the surface's units.

    Returns
    -------
    RefinedSurface

    Examples
    --------
    >>> r = refine(unit_square(), 0.25)  # diagonal sqrt(2): k = 6, 36 pieces a triangle
    >>> len(r.areas), round(float(r.areas.sum()), 12)
    (72, 1.0)
    """
    plan = _plan(surface, max_edge)
    lattice = np.flatnonzero(~plan.strip)
    strips = np.flatnonzero(plan.strip)
    if _kernels.AVAILABLE:
        # the same pieces in the same order (faces grouped by k), in one compiled pass
        # that leaves room for the strips' pieces
        order = lattice[_stable_order(plan.divisions[lattice])]
        room = int((2 * plan.steps - 1).sum())
        centroids, areas, parents = _kernels.lattice_pieces(
            surface.corners, order, plan.divisions[order], surface.face_areas, room
        )
        if room:
            start = len(areas) - room
            centroids[start:], areas[start:], parents[start:] = _strip_parts(surface, plan, strips)
        return RefinedSurface(centroids=centroids, areas=areas, parent_face=parents, max_edge=float(max_edge))
    centroids, areas, parents = _lattice(surface, surface.corners, lattice, plan.divisions)
    if len(strips):
        strip_parts = _strip_parts(surface, plan, strips)
        for parts, strip_part in zip((centroids, areas, parents), strip_parts, strict=True):
            parts.append(strip_part)
    return RefinedSurface(
        centroids=np.concatenate(centroids),
        areas=np.concatenate(areas),
        parent_face=np.concatenate(parents),
        max_edge=float(max_edge),
    )


def _strip_parts(
    surface: Surface, plan: _Plan, strips: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # the centroids, areas and faces of the pieces of the strip faces ``strips``
    centroids, areas = _strip_pieces(plan, np.concatenate([surface.face_areas[strips]] * 2))
    return centroids, areas, np.repeat(np.concatenate([strips, strips]), 2 * plan.steps - 1)


def _stable_order(divisions: np.ndarray) -> np.ndarray:
    # the stable argsort of the divisions; as int16 where they fit, which numpy sorts by
    # radix, several times faster than int64 and the same order (a stable sort has one)
    if len(divisions) and divisions.max() < np.iinfo(np.int16).max:
        divisions = divisions.astype(np.int16)
    return np.argsort(divisions, kind="stable")


def _lattice(
    surface: Surface, corners: np.ndarray, lattice: np.ndarray, divisions: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    # the k^2 equal sub-triangles of the faces ``lattice``, grouped by k (numpy; the
    # compiled pass of refine lays the same)
    edge1 = corners[:, 1] - corners[:, 0]
    edge2 = corners[:, 2] - corners[:, 0]
    centroids, areas, parents = [np.empty((0, 3))], [np.empty(0)], [np.empty(0, dtype=np.int64)]
    for k in np.unique(divisions[lattice]):
        faces = lattice[divisions[lattice] == k]
        points = _lattice_centroids(int(k))
        points = (
            corners[faces, None, 0]
            + points[None, :, 0, None] * edge1[faces, None]
            + points[None, :, 1, None] * edge2[faces, None]
        )
        centroids.append(points.reshape(-1, 3))
        areas.append(np.repeat(surface.face_areas[faces] / k**2, k**2))
        parents.append(np.repeat(faces, k**2))
    return centroids, areas, parents


def principal_frame(points: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A frame attached to a weighted point set: its centroid and principal axes.

    Grids and space-filling curves laid in this frame move with the surface, so that
    rotating or translating a mesh rotates or translates the samples with it.

    Parameters
    ----------
    points : (m, 3) float array
    weights : (m,) float array
        Non-negative, not all zero (e.g. areas).

    Returns
    -------
    origin : (3,) float array
        Weighted centroid.
    axes : (3, 3) float array
        Rows are the principal axes, by decreasing variance, each oriented so that the
        weighted third moment along it is positive; ``(points - origin) @ axes.T`` gives
        coordinates in the frame.
    """
    weights = weights / weights.sum()
    origin = weights @ points
    centred = points - origin
    covariance = (centred * weights[:, None]).T @ centred
    _, vectors = np.linalg.eigh(covariance)
    axes = vectors[:, ::-1].T.copy()
    local = centred @ axes.T
    skew = weights @ (local * local * local)
    axes[skew < 0] *= -1
    if np.linalg.det(axes) < 0:
        axes[2] *= -1
    return origin, axes


def vertex_normals(surface: Surface) -> tuple[np.ndarray, np.ndarray]:
    """The distinct vertex positions the faces use, with the area-weighted normals of the faces around them.

    Copies of a vertex along a seam are merged: a mesh as a point cloud of its vertices.

    Parameters
    ----------
    surface : Surface

    Returns
    -------
    positions : (n, 3) float array
    normals : (n, 3) float array
        Sums of the face normals around each position weighted by the faces' areas (not
        normalised).
    """
    positions, slot = np.unique(surface.vertices[surface.faces.ravel()], axis=0, return_inverse=True)
    weighted = np.repeat(surface.face_normals * surface.face_areas[:, None], 3, axis=0)
    sums = np.zeros_like(positions)
    np.add.at(sums, slot.ravel(), weighted)
    return positions, sums
