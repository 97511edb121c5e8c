"""Distances along a triangle surface, within the cost's reach: the graph and the table of exceptions.

The sampler's cost is the squared distance between a sample x and a quadrature point y.
In space that is the chord |x - y|; on a surface the paper's stated choice is the geodesic
distance d(x, y), which is longer across sharp creases and much longer between two parts
that lie close in space but far apart along the surface (two sides of a thin shell, a
sheet folded over, a tail lying against a body). Two facts make geodesic costs cheap:

1. The chord never exceeds the geodesic, so every pair within the cost's cut-off radius
   along the surface is among the pairs of the Euclidean KD-tree search: the sparse
   neighbour table is the same, only some costs grow.
2. On smooth parts the two agree to second order at the kernel's reach, so only a few
   pairs need more than the chord. They are found once, before the iterations, between
   quadrature points, and stored as a sparse table of *exceptions*.

The graph (:func:`surface_graph`). Its nodes are the quadrature points; two are joined
where they lie within 2.3 quadrature spacings of each other *along the mesh*, as found by
short bounded searches on an auxiliary graph: the mesh, merged and subdivided to edges of
at most the quadrature spacing, with its edges, the straight lines between the two
vertices opposite each interior edge once its triangles are unfolded into a plane, and
each quadrature point joined to the nearby vertices of its own connected part that face
its way. The edge length is the chord, stretched across a sharp crease by
:func:`~surfwbn.transport.cost.crease_factor` of the two normals, or the way round a fold tighter
than the spacing where that is longer. Edges follow the mesh's connectivity only, so the
graph never jumps across a gap and separate components stay separate. Shortest paths in
it are within 3 % of great circles on a sphere and of straight lines on a plane.

The table (:func:`geodesic_table`). Bounded Dijkstra searches
(:func:`scipy.sparse.csgraph.dijkstra` with ``limit``) from every quadrature point, on
local sub-graphs block by block, give the graph distance D(a, j) to every quadrature point
j within reach; the pairs with D(a, j) > kappa |y_a - y_j| (kappa = 1.05, above the
metrication of the graph) are stored, with the first step of their path. Memory grows with
those pairs, never with n * m.

The cost along the surface (:mod:`surfwbn.transport.geodesic_cost`) reads the table for the
samples' pairs every iteration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from ..mesh.projection import build_projector, project
from ..mesh.surface import Surface, make_surface, refine
from ..threads import query_workers
from .cost import crease_factor
from .quadrature import Quadrature

__all__ = [
    "ANCHOR_COSINE",
    "GeodesicTable",
    "SurfaceGraph",
    "surface_graph",
    "geodesic_table",
]

#: A sample's anchor, and a quadrature point's vertices, face its way: normals within this cosine
ANCHOR_COSINE = 0.5
# quadrature points join up to this many nearest mesh vertices facing their way
_ATTACH_CANDIDATES = 8


@dataclass(frozen=True)
class SurfaceGraph:
    """Sparse graph along a surface: subdivided mesh vertices, then quadrature points.

    Attributes
    ----------
    adjacency : (n_nodes, n_nodes) scipy.sparse.csr_matrix
        Symmetric edge lengths (length units).
    positions : (n_nodes, 3) float array
        Node positions; nodes ``n_vertices:`` are the quadrature points, in order.
    n_vertices : int
        Number of subdivided mesh vertices.
    """

    adjacency: sp.csr_matrix
    positions: np.ndarray
    n_vertices: int

    @property
    def n_edges(self) -> int:
        """Number of undirected edges."""
        return self.adjacency.nnz // 2


@dataclass(frozen=True)
class GeodesicTable:
    """The quadrature pairs whose graph distance exceeds ``kappa`` times their chord.

    Attributes
    ----------
    keys : (n_exceptions,) int64 array
        ``a * m + j`` for anchor quadrature point a and quadrature point j, sorted.
    distance : (n_exceptions,) float64 array
        Graph distance D(a, j), at most ``limit`` (pairs not connected within the limit
        carry ``limit``).
    previous : (n_exceptions,) int32 array
        The quadrature point before j on the shortest path from a (-1 where not
        connected): looked up for (j, a), the first step from a towards j.
    has_exception : (m,) bool array
        Quadrature points that are the anchor of at least one exception.
    quad_tree : scipy.spatial.cKDTree
        Over the quadrature points, for the samples' anchors.
    quad_normals : (m, 3) float array
    reach : float
        Chord length up to which the exceptions are complete, from the anchor.
    anchor_reach : float
        Largest sample-to-anchor distance for which the table is complete.
    limit : float
        Bound of the graph searches, ``kappa * reach``.
    kappa : float
        Metrication factor of the graph.
    component : (m,) int array
        Connected component of each quadrature point in the graph (parts joined along
        the surface).
    graph_nodes, graph_edges : int
        Size of the graph searched.
    """

    keys: np.ndarray
    distance: np.ndarray
    previous: np.ndarray
    has_exception: np.ndarray
    quad_tree: cKDTree
    quad_normals: np.ndarray
    reach: float
    anchor_reach: float
    limit: float
    kappa: float
    component: np.ndarray
    graph_nodes: int
    graph_edges: int

    @property
    def size(self) -> int:
        """Number of quadrature points m."""
        return len(self.quad_normals)

    @property
    def n_exceptions(self) -> int:
        """Number of stored pairs."""
        return len(self.keys)

    def lookup(self, anchors: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where (anchor, target) quadrature pairs are stored.

        Parameters
        ----------
        anchors, targets : (p,) int arrays
            Quadrature indices.

        Returns
        -------
        hit : (p,) bool array
            Pairs that are exceptions.
        position : (p,) int array
            Their entry in ``keys``; -1 where not a hit.
        """
        position = np.full(len(anchors), -1, dtype=np.int64)
        candidates = np.flatnonzero(self.has_exception[anchors])
        if len(candidates):
            query = anchors[candidates].astype(np.int64) * self.size + targets[candidates]
            # sorted queries search several times faster (memory locality)
            order = np.argsort(query)
            entry = np.empty(len(query), dtype=np.int64)
            entry[order] = np.minimum(np.searchsorted(self.keys, query[order]), len(self.keys) - 1)
            found = self.keys[entry] == query
            position[candidates[found]] = entry[found]
        return position >= 0, position


def _require_mesh(surface: Surface) -> None:
    faces = getattr(surface, "faces", None)
    if faces is None or len(faces) == 0:
        raise ValueError(
            "geodesic costs need a triangle mesh; this surface has no faces (use metric='euclidean')"
        )


def _undirected(rows: np.ndarray, cols: np.ndarray, weights: np.ndarray, count: int) -> sp.csr_matrix:
    # symmetric CSR with the shortest of duplicate edges
    rows, cols = np.concatenate([rows, cols]), np.concatenate([cols, rows])
    weights = np.concatenate([weights, weights])
    keep = rows != cols
    key = rows[keep].astype(np.int64) * count + cols[keep]
    weights = weights[keep]
    order = np.argsort(key)
    key, weights = key[order], weights[order]
    first = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
    weights = np.minimum.reduceat(weights, first)
    key = key[first]
    # an edge of zero length would be dropped as a sparse zero: keep it tiny instead
    weights = np.maximum(weights, np.finfo(np.float64).tiny)
    return sp.csr_matrix((weights, (key // count, key % count)), shape=(count, count))


def _unfolded_diagonals(vertices: np.ndarray, shared: np.ndarray, opposite: np.ndarray):
    # distance between the two vertices opposite a shared edge once the two triangles are
    # unfolded into one plane; valid (a straight geodesic) where it crosses the edge
    p, q = vertices[shared[:, 0]], vertices[shared[:, 1]]
    edge = q - p
    length = np.linalg.norm(edge, axis=1)
    unit = edge / length[:, None]
    along, height = [], []
    for side in (0, 1):
        offset = vertices[opposite[:, side]] - p
        x = np.einsum("ij,ij->i", offset, unit)
        along.append(x)
        height.append(np.linalg.norm(offset - x[:, None] * unit, axis=1))
    total = height[0] + height[1]
    crossing = along[0] + (along[1] - along[0]) * height[0] / np.maximum(total, np.finfo(float).tiny)
    valid = (crossing >= 0) & (crossing <= length) & (total > 0)
    distance = np.sqrt((along[0] - along[1]) ** 2 + total**2)
    return valid, distance


def _mesh_graph(surface: Surface, quadrature: Quadrature, edge: float) -> SurfaceGraph:
    # subdivided mesh vertices joined by their edges and the unfolded diagonals, and each
    # quadrature point joined to the nearby vertices of its part facing its way
    import trimesh

    mesh = trimesh.Trimesh(surface.vertices, surface.faces, process=False)
    mesh.merge_vertices()
    longest = float(mesh.edges_unique_length.max())
    iterations = int(np.ceil(np.log2(max(longest / edge, 1.0)))) + 2
    vertices, faces = trimesh.remesh.subdivide_to_size(
        mesh.vertices, mesh.faces, max_edge=edge, max_iter=iterations
    )
    fine = make_surface(vertices, faces)
    mesh = trimesh.Trimesh(fine.vertices, fine.faces, process=False)
    n_vertices = len(fine.vertices)
    rows = [mesh.edges_unique[:, 0]]
    cols = [mesh.edges_unique[:, 1]]
    weights = [mesh.edges_unique_length]
    valid, across = _unfolded_diagonals(
        fine.vertices, mesh.face_adjacency_edges, mesh.face_adjacency_unshared
    )
    rows.append(mesh.face_adjacency_unshared[valid, 0])
    cols.append(mesh.face_adjacency_unshared[valid, 1])
    weights.append(across[valid])
    # each quadrature point joins the vertices of its own part (the connected component
    # of the face it projects onto) near it and facing its way, at least its own face's
    vertex_part = connected_components(
        sp.csr_matrix((np.ones(len(mesh.edges_unique)), mesh.edges_unique.T), shape=(n_vertices,) * 2),
        directed=False,
    )[1]
    projector = build_projector(fine, refine(fine, edge), candidates=4)
    own_face = fine.faces[project(projector, quadrature.points).face_index]
    k = int(min(_ATTACH_CANDIDATES, n_vertices))
    distance, nearest = cKDTree(fine.vertices).query(quadrature.points, k=k, workers=query_workers())
    distance = np.hstack(
        [
            distance.reshape(-1, k),
            np.linalg.norm(fine.vertices[own_face] - quadrature.points[:, None], axis=2),
        ]
    )
    nearest = np.hstack([nearest.reshape(-1, k), own_face])
    facing = np.einsum("ikd,id->ik", np.asarray(mesh.vertex_normals)[nearest], quadrature.normals)
    attach = (facing >= ANCHOR_COSINE) & (distance <= 2.0 * edge)
    attach &= vertex_part[nearest] == vertex_part[own_face[:, :1]]
    attach[:, k:] |= ~attach.any(axis=1, keepdims=True)
    quad_row, slot = np.nonzero(attach)
    rows.append(n_vertices + quad_row)
    cols.append(nearest[quad_row, slot])
    weights.append(distance[quad_row, slot])
    count = n_vertices + quadrature.size
    adjacency = _undirected(
        np.concatenate(rows).astype(np.int64),
        np.concatenate(cols).astype(np.int64),
        np.concatenate(weights).astype(np.float64),
        count,
    )
    return SurfaceGraph(
        adjacency=adjacency, positions=np.vstack([fine.vertices, quadrature.points]), n_vertices=n_vertices
    )


def _blocks(points: np.ndarray, side: float) -> list[np.ndarray]:
    cells = np.floor((points - points.min(axis=0)) / side).astype(np.int64)
    _, label = np.unique(cells, axis=0, return_inverse=True)
    order = np.argsort(label.ravel(), kind="stable")
    bounds = np.flatnonzero(np.diff(label.ravel()[order])) + 1
    return np.split(order, bounds)


def _quad_searches(graph: SurfaceGraph, quad_points: np.ndarray, limit: float, block_side: float, select):
    """Bounded Dijkstra from every quadrature point on local sub-graphs, block by block.

    ``select(sources, targets, along, chord)`` gets, for a block, the graph distances
    ``along`` (sources x local quadrature targets, capped at ``limit``) and chords, and
    returns a boolean mask of the pairs to keep. Returns the kept (source, target, along,
    previous), ``previous`` the node before the target on the path (-1 if none), as a
    quadrature index where it is a quadrature point and -2 where it is a mesh vertex.
    """
    node_tree = cKDTree(graph.positions)
    kept_sources, kept_targets, kept_along, kept_previous = [], [], [], []
    for sources in _blocks(quad_points, block_side):
        source_points = quad_points[sources]
        centre = 0.5 * (source_points.min(axis=0) + source_points.max(axis=0))
        spread = np.linalg.norm(source_points - centre, axis=1).max()
        # every path shorter than the limit stays within the limit of its source
        local = np.sort(np.asarray(node_tree.query_ball_point(centre, spread + limit), dtype=np.int64))
        sub = graph.adjacency[local][:, local]
        start = np.searchsorted(local, graph.n_vertices + sources)
        distance, predecessor = dijkstra(
            sub, directed=True, indices=start, limit=limit, return_predecessors=True
        )
        quad_columns = np.flatnonzero(local >= graph.n_vertices)
        targets = local[quad_columns] - graph.n_vertices
        along = np.minimum(distance[:, quad_columns], limit)
        chord = cdist(source_points, quad_points[targets])
        row, column = np.nonzero(select(sources[:, None], targets[None, :], along, chord))
        kept_sources.append(sources[row])
        kept_targets.append(targets[column])
        kept_along.append(along[row, column])
        previous = predecessor[row, quad_columns[column]]
        node = np.where(previous >= 0, local[np.maximum(previous, 0)] - graph.n_vertices, -1)
        kept_previous.append(np.where((previous >= 0) & (node < 0), -2, node))
    return (
        np.concatenate(kept_sources),
        np.concatenate(kept_targets),
        np.concatenate(kept_along),
        np.concatenate(kept_previous),
    )


def surface_graph(
    surface: Surface, quadrature: Quadrature, *, radius: float | None = None, kappa: float = 1.3
) -> SurfaceGraph:
    """The graph along the surface over the quadrature points.

    Two quadrature points are joined where they are within ``radius`` along the surface,
    as measured on an auxiliary graph over the mesh (its vertices after subdivision to
    edges of at most the quadrature spacing, its edges, the unfolded diagonals across its
    edges, and each quadrature point joined to the nearby vertices facing its way). The
    edge length is ``max(chord * sqrt(g), D_mesh / kappa - s_a - s_j)``: the chord,
    stretched by :func:`~surfwbn.transport.cost.crease_factor` g of the two normals across a sharp
    crease, unless the path along the mesh, less the two points' shortest ways s onto
    the mesh, is longer (around a fold tighter than the spacing).

    Parameters
    ----------
    surface : Surface
        A triangle mesh (several components are fine; each stays separate).
    quadrature : Quadrature
    radius : float, optional
        Reach of the edges; 2.3 quadrature spacings when omitted (about 20 neighbours;
        lattice steps (2, 1) are in reach, which keeps the paths within 3 % of straight).
    kappa : float
        Metrication allowance of the auxiliary mesh graph.

    Returns
    -------
    SurfaceGraph
        Nodes are the quadrature points only (``n_vertices`` is 0).
    """
    _require_mesh(surface)
    spacing = quadrature.spacing
    radius = float(2.3 * spacing if radius is None else radius)
    mesh_graph = _mesh_graph(surface, quadrature, spacing)
    limit = kappa * radius
    source, target, along, _ = _quad_searches(
        mesh_graph,
        quadrature.points,
        limit,
        16.0 * spacing,
        lambda s, t, d, c: (d < limit) & (t > s),
    )
    points, normals = quadrature.points, quadrature.normals
    chord = np.linalg.norm(points[source] - points[target], axis=1)
    cosine = np.einsum("ij,ij->i", normals[source], normals[target])
    # the mesh path less the two ways onto the mesh: a lower bound of the way round a fold
    quad_rows = mesh_graph.adjacency[mesh_graph.n_vertices :]
    attach = np.minimum.reduceat(quad_rows.data, quad_rows.indptr[:-1])
    length = np.maximum(
        chord * np.sqrt(crease_factor(cosine)), along / kappa - attach[source] - attach[target]
    )
    adjacency = _undirected(source.astype(np.int64), target.astype(np.int64), length, quadrature.size)
    return SurfaceGraph(adjacency=adjacency, positions=points, n_vertices=0)


def geodesic_table(
    surface: Surface,
    quadrature: Quadrature,
    search_radius: float,
    *,
    kappa: float = 1.05,
    anchor_reach: float | None = None,
    block: int = 256,
    graph: SurfaceGraph | None = None,
) -> GeodesicTable:
    """Find the quadrature pairs within reach whose distance along the surface exceeds the chord.

    Parameters
    ----------
    surface : Surface
        A triangle mesh.
    quadrature : Quadrature
    search_radius : float
        Largest neighbour-search radius of the cost (cut-off plus slack), length units.
    kappa : float
        Metrication factor: graph distances are at most this many times the geodesic.
    anchor_reach : float, optional
        Largest sample-to-anchor distance to provide for; two quadrature spacings when
        omitted (a sample's nearest quadrature points are about half a spacing away).
    block : int
        About this many sources per local Dijkstra search.
    graph : SurfaceGraph, optional
        Built by :func:`surface_graph` when omitted.

    Returns
    -------
    GeodesicTable

    Raises
    ------
    ValueError
        If the surface has no faces (a point cloud).
    """
    _require_mesh(surface)
    if graph is None:
        graph = surface_graph(surface, quadrature)
    m = quadrature.size
    anchor_reach = float(2.0 * quadrature.spacing if anchor_reach is None else anchor_reach)
    reach = float(search_radius) + anchor_reach
    limit = kappa * reach
    source, target, along, previous = _quad_searches(
        graph,
        quadrature.points,
        limit,
        np.sqrt(block) * quadrature.spacing,
        lambda s, t, d, c: (c <= reach) & (d > kappa * c),
    )
    keys = source.astype(np.int64) * m + target
    order = np.argsort(keys, kind="stable")
    keys = keys[order]
    has_exception = np.zeros(m, dtype=bool)
    has_exception[keys // m] = True
    return GeodesicTable(
        keys=keys,
        distance=along[order],
        previous=previous[order].astype(np.int32),
        has_exception=has_exception,
        quad_tree=cKDTree(quadrature.points),
        quad_normals=quadrature.normals,
        reach=reach,
        anchor_reach=anchor_reach,
        limit=float(limit),
        kappa=float(kappa),
        component=connected_components(graph.adjacency, directed=False)[1],
        graph_nodes=graph.adjacency.shape[0],
        graph_edges=graph.n_edges,
    )
