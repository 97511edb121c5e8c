"""The compiled kernels against the numpy code they replace (the fallback without numba)."""

import numpy as np
import pytest

from surfwbn import kernels
from surfwbn.mesh import _kernels as mesh_kernels
from surfwbn.mesh.projection import build_projector, project
from surfwbn.mesh.surface import refine
from surfwbn.transport import _kernels as transport_kernels
from surfwbn.transport.cost import crease_corrected_cost, euclidean_cost, neighbour_table
from surfwbn.transport.quadrature import quadrature_spacing
from surfwbn.transport.sinkhorn import sinkhorn

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")


@pytest.fixture
def numpy_only(monkeypatch):
    def run(function, *args, **kwargs):
        with monkeypatch.context() as patch:
            for module in kernels.kernel_modules():
                patch.setattr(module, "AVAILABLE", False)
            return function(*args, **kwargs)

    return run


def _clouds(seed=0, n=300, m=3000):
    rng = np.random.default_rng(seed)
    samples, quads = rng.random((n, 3)), rng.random((m, 3))
    normals = rng.normal(size=(n, 3))
    quad_normals = rng.normal(size=(m, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    quad_normals /= np.linalg.norm(quad_normals, axis=1, keepdims=True)
    return samples, quads, normals, quad_normals


def test_pair_costs_match_the_numpy_code(numpy_only):
    samples, quads, normals, quad_normals = _clouds()
    table = neighbour_table(samples, quads, 0.15)

    def costs():
        cost = euclidean_cost(table, samples, quads, 0.15)
        return cost.cost, crease_corrected_cost(cost, normals, quad_normals).cost

    compiled, reference = costs(), numpy_only(costs)
    # the same float32 operations in the same order
    np.testing.assert_array_equal(compiled[0], reference[0])
    np.testing.assert_allclose(compiled[1], reference[1], rtol=1e-6)
    # and the squared distances themselves, from float64
    rows = np.repeat(np.arange(len(quads)), np.diff(table.indptr))
    exact = np.sum((samples[table.indices] - quads[rows]) ** 2, axis=1)
    np.testing.assert_allclose(compiled[0], exact, rtol=1e-5, atol=1e-7)


def test_neighbour_tables_match_the_numpy_code(numpy_only):
    samples, quads, _, _ = _clouds(seed=3)
    quads[:5] += 5.0  # far from every sample: each keeps its nearest one only
    # the counting sort into rows against numpy's stable argsort
    compiled = neighbour_table(samples, quads, 0.2)
    reference = numpy_only(neighbour_table, samples, quads, 0.2)
    np.testing.assert_array_equal(compiled.indptr, reference.indptr)
    np.testing.assert_array_equal(compiled.indices, reference.indices)
    assert np.all(np.diff(compiled.indptr)[:5] == 1)
    # every pair within the radius, and only those (a row with none keeps its nearest)
    distance = np.linalg.norm(quads[5:, None, :] - samples[None, :, :], axis=2)
    inside = np.maximum((distance <= 0.2).sum(axis=1), 1)
    np.testing.assert_array_equal(np.diff(compiled.indptr)[5:], inside)


def test_sinkhorn_plans_match_the_numpy_code(numpy_only):
    samples, quads, _, _ = _clouds(seed=1)
    table = neighbour_table(samples, quads, 0.2)
    cost = euclidean_cost(table, samples, quads, 0.2)
    a, b = np.full(len(samples), 1 / len(samples)), np.full(len(quads), 1 / len(quads))
    warm = np.random.default_rng(2).normal(scale=1e-3, size=len(samples))
    options = dict(eps=5e-3, sample_potential=warm, tol=1e-4, max_iter=2000)
    compiled, reference = sinkhorn(cost, a, b, **options), numpy_only(sinkhorn, cost, a, b, **options)
    assert compiled.converged and reference.converged
    np.testing.assert_allclose(compiled.values, reference.values, rtol=1e-3, atol=1e-9)
    np.testing.assert_allclose(compiled.quad_marginal(), b, rtol=1e-5)
    assert compiled.cost == pytest.approx(reference.cost, rel=1e-5)


def test_projection_matches_the_numpy_code(spot, numpy_only):
    projector = build_projector(spot, refine(spot, 0.5 * quadrature_spacing(spot.area, 3000)))
    rng = np.random.default_rng(3)
    spacing = np.sqrt(spot.area / 3000)
    corners = spot.vertices[spot.faces[rng.integers(len(spot.faces), size=2000)]]
    weights = rng.dirichlet(np.ones(3), size=2000)
    points = np.einsum("ij,ijk->ik", weights, corners) + rng.normal(scale=0.5 * spacing, size=(2000, 3))
    compiled, reference = project(projector, points), numpy_only(project, projector, points)
    np.testing.assert_allclose(compiled.distance, reference.distance, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(compiled.points, reference.points, atol=1e-9 * spacing)
    # a point whose closest point is a shared edge or corner may name either face
    differ = compiled.face_index != reference.face_index
    assert np.all(compiled.on_boundary[differ] & reference.on_boundary[differ])
    np.testing.assert_array_equal(compiled.on_boundary[~differ], reference.on_boundary[~differ])


def test_quadrature_lloyd_step_matches_the_numpy_code(spot, numpy_only):
    from surfwbn.transport.quadrature import surface_quadrature

    compiled = surface_quadrature(spot, 6000)
    reference = numpy_only(surface_quadrature, spot, 6000)
    np.testing.assert_array_equal(compiled.points, reference.points)
    np.testing.assert_array_equal(compiled.masses, reference.masses)


def test_listed_clusters_give_the_nearest_cluster_or_leave_the_piece_to_a_search():
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(4)
    clusters, cluster_normals = rng.random((400, 3)), rng.normal(size=(400, 3))
    cluster_normals /= np.linalg.norm(cluster_normals, axis=1, keepdims=True)
    # pieces scattered about the clusters, as a grid's cells leave them
    own = rng.integers(0, 400, 20000)
    pieces = clusters[own] + rng.normal(0, 0.04, (20000, 3))
    piece_normals = cluster_normals[own] + rng.normal(0, 0.2, (20000, 3))
    piece_normals /= np.linalg.norm(piece_normals, axis=1, keepdims=True)
    scale = 0.05
    features = np.hstack([clusters, scale * cluster_normals])
    tree = cKDTree(features)
    nearest = tree.query(np.hstack([pieces, scale * piece_normals]))[1]
    # each piece's own cluster: the nearest for most, a random one for some
    own = np.where(rng.random(20000) < 0.8, nearest, own)
    shares = []
    for listed in (3, 8):
        distance, neighbours = tree.query(features, k=listed + 1)
        found = transport_kernels.nearest_listed(
            pieces, piece_normals, scale, clusters, cluster_normals, own, neighbours[:, 1:], distance[:, -1]
        )
        decided = found >= 0
        # every decision is the nearest cluster of all; the longer list decides more
        np.testing.assert_array_equal(found[decided], nearest[decided])
        shares.append(decided.mean())
    assert 0.3 < shares[0] < shares[1]
    assert shares[1] > 0.8
    # a list that proves nothing decides nothing
    none = transport_kernels.nearest_listed(
        pieces, piece_normals, scale, clusters, cluster_normals, own, neighbours[:, 1:], np.zeros(400)
    )
    assert np.all(none == -1)


def test_grid_clusters_match_the_numpy_code(spot, numpy_only):
    from surfwbn.transport.quadrature import _cluster_by_grid

    pieces = refine(spot, 0.02)
    normals = spot.face_normals[pieces.parent_face]
    # a cell small enough that the grid has more cells than the table allows, and larger ones
    for cell in (0.004, 0.03, 0.1):
        compiled = _cluster_by_grid(pieces.centroids, normals, pieces.areas, cell)
        reference = numpy_only(_cluster_by_grid, pieces.centroids, normals, pieces.areas, cell)
        np.testing.assert_array_equal(compiled, reference)
        # dense labels: every number from 0 to the count is used
        assert np.array_equal(np.unique(compiled), np.arange(compiled.max() + 1))


def test_refinement_matches_the_numpy_code(spot, numpy_only):
    from surfwbn.mesh.surface import refine

    for edge in (0.02, 0.05):
        compiled, reference = refine(spot, edge), numpy_only(refine, spot, edge)
        # the same pieces in the same order, bit for bit
        np.testing.assert_array_equal(compiled.centroids, reference.centroids)
        np.testing.assert_array_equal(compiled.areas, reference.areas)
        np.testing.assert_array_equal(compiled.parent_face, reference.parent_face)
        assert len(np.unique(compiled.parent_face)) == len(spot.faces)


def test_cell_extents_match_the_numpy_code(numpy_only, monkeypatch):
    from surfwbn.pointcloud import areas
    from surfwbn.pointcloud.areas import _directions, _empty_radii

    # the numpy code in blocks of 10 points
    monkeypatch.setattr(areas, "_CHUNK", 10 * 64 * 24)

    rng = np.random.default_rng(3)
    planar = rng.normal(size=(500, 24, 2))
    half_square = 0.5 * np.einsum("bkd,bkd->bk", planar, planar)
    # neighbours that do not bound the cell: infinitely far, or at the point itself
    half_square[:, -3:] = np.inf
    planar[:, -1] = 0.0
    # a point with every neighbour behind one direction: unbounded ahead of it
    planar[0] = -np.abs(planar[0])
    half_square[0] = 0.5 * np.einsum("kd,kd->k", planar[0], planar[0])
    directions = _directions(64)
    compiled = _empty_radii(planar, half_square, directions)
    reference = numpy_only(_empty_radii, planar, half_square, directions)
    np.testing.assert_allclose(compiled, reference, rtol=1e-12)
    assert np.isinf(compiled[0]).any() and np.isfinite(compiled[1:]).all()


def _needles_and_spot(spot):
    # the spot mesh and, beside it, fans of needle faces (long and thin: refined in strips)
    from surfwbn.mesh.surface import make_surface

    rng = np.random.default_rng(4)
    tips = rng.normal(size=(40, 3))
    along = rng.normal(size=(40, 3))
    across = 1e-3 * rng.normal(size=(40, 3))
    needles = np.concatenate([tips, tips + along, tips + 0.5 * along + across])
    vertices = np.concatenate([spot.vertices, needles + 3.0])
    start = len(spot.vertices)
    fan = start + np.arange(40)
    faces = np.concatenate([spot.faces, np.stack([fan, fan + 40, fan + 80], axis=1)])

    def fresh():
        # a new surface each time: its cached face geometry is computed by the code under test
        return make_surface(vertices, faces)

    return fresh


def test_refinement_with_strips_matches_the_numpy_code(spot, numpy_only):
    fresh = _needles_and_spot(spot)
    for edge in (0.02, 0.1):
        compiled, reference = refine(fresh(), edge), numpy_only(refine, fresh(), edge)
        np.testing.assert_array_equal(compiled.centroids, reference.centroids)
        np.testing.assert_array_equal(compiled.areas, reference.areas)
        np.testing.assert_array_equal(compiled.parent_face, reference.parent_face)
        surface = fresh()
        assert len(np.unique(compiled.parent_face)) == len(surface.faces)
        assert compiled.areas.sum() == pytest.approx(surface.area, rel=1e-12)


def test_face_shapes_match_the_numpy_code(spot, numpy_only):
    fresh = _needles_and_spot(spot)
    compiled, reference = fresh()._edge_shape, numpy_only(lambda: fresh()._edge_shape)
    for got, expected in zip(compiled, reference, strict=True):
        np.testing.assert_array_equal(got, expected)
    # the longest edge and the height over it span twice the area
    longest, height = compiled
    np.testing.assert_allclose(longest * height, 2 * fresh().face_areas, rtol=1e-9)


def test_morton_codes_match_the_numpy_code(numpy_only):
    from surfwbn.sampler.start import _morton_codes

    points = np.random.default_rng(5).normal(size=(5000, 3))
    points[:10] = points[10]  # repeated points share a code
    compiled, reference = _morton_codes(points), numpy_only(_morton_codes, points)
    np.testing.assert_array_equal(compiled, reference)
    assert compiled.dtype == np.uint64 and len(np.unique(compiled[:11])) == 1


@pytest.mark.parametrize("size", [1, 63, 64, 65, 1000, 100_000])
def test_dense_ranks_number_the_distinct_keys_in_order(size):
    keys = np.random.default_rng(size).integers(0, size, 3000)
    keys[0] = size - 1  # the last possible key
    ranks = np.empty(len(keys), dtype=np.int64)
    count = transport_kernels._dense_ranks(keys, size, ranks)
    distinct, inverse = np.unique(keys, return_inverse=True)
    assert count == len(distinct)
    np.testing.assert_array_equal(ranks, inverse.ravel())


def test_pair_order_is_the_stable_order_of_the_pairs():
    rng = np.random.default_rng(6)
    first, second = rng.integers(0, 50, 4000), rng.integers(0, 50, 4000)
    expected = np.argsort(first * 50 + second, kind="stable")
    np.testing.assert_array_equal(mesh_kernels.pair_order(first, second, 50), expected)
    assert len(mesh_kernels.pair_order(first[:0], second[:0], 50)) == 0


def test_edge_faces_match_the_numpy_code(spot, numpy_only):
    from surfwbn.mesh.features import _edge_faces
    from surfwbn.mesh.surface import make_surface

    compiled, reference = _edge_faces(spot.faces), numpy_only(_edge_faces, spot.faces)
    for got, expected in zip(compiled, reference, strict=True):
        np.testing.assert_array_equal(got, expected)
    box = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    faces = np.array([[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads])
    edges, faces_at = _edge_faces(make_surface(box, faces).faces)
    # a closed cube of 12 triangles: 18 edges, each of two faces that both hold it
    assert len(edges) == 18 and len(np.unique(edges, axis=0)) == 18
    for (a, b), pair in zip(edges, faces_at, strict=True):
        assert all({a, b} <= set(faces[f]) for f in pair) and pair[0] != pair[1]
