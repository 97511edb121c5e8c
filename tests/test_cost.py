import numpy as np
import pytest

from surfwbn.transport import _kernels
from surfwbn.transport import cost as cost_module
from surfwbn.transport.cost import (
    bend_factor,
    crease_corrected_cost,
    crease_factor,
    euclidean_cost,
    neighbour_count,
    neighbour_table,
    quad_trees,
    refreshed_table,
)


@pytest.fixture()
def clouds():
    rng = np.random.default_rng(0)
    return rng.random((200, 3)), rng.random((3000, 3))


def _kept(cost, shape):
    kept = np.zeros(shape, dtype=bool)
    kept[cost.table.rows, cost.table.indices] = True
    return kept


def test_every_pair_within_the_radius_is_kept_with_its_cost(clouds):
    samples, quad = clouds
    radius = 0.15
    table = neighbour_table(samples, quad, radius)
    cost = euclidean_cost(table, samples, quad, radius)
    dense = ((quad[:, None, :] - samples[None, :, :]) ** 2).sum(-1)
    inside = dense <= radius**2
    kept = _kept(cost, dense.shape)
    assert np.all(kept[inside])
    np.testing.assert_allclose(cost.cost, dense[table.rows, table.indices], rtol=1e-5)
    # beyond the radius only a row's nearest sample, and only for rows with none inside
    outside_kept = kept & ~inside
    assert np.all(outside_kept.sum(axis=1) <= 1)
    assert np.all(~outside_kept.any(axis=1) | ~inside.any(axis=1))
    # CSR layout: rows sorted, none empty, samples increasing within a row (no pair twice)
    assert np.all(np.diff(table.rows) >= 0) and np.all(np.diff(table.indptr) >= 1)
    key = table.rows.astype(np.int64) * len(samples) + table.indices
    assert np.all(np.diff(key) > 0)
    assert cost.n_pairs == int(inside.sum())


def test_rows_with_no_sample_in_range_keep_the_nearest(clouds):
    samples, quad = clouds
    table = neighbour_table(samples, quad, 1e-6)
    assert table.n_pairs == len(quad)
    nearest = ((quad[:, None, :] - samples[None]) ** 2).sum(-1).argmin(axis=1)
    np.testing.assert_array_equal(table.indices, nearest)


def test_reuse_is_allowed_only_within_the_slack(clouds):
    samples, quad = clouds
    table = neighbour_table(samples, quad, 0.1, slack=0.02)
    assert table.is_current(samples + 0.01)
    moved = samples.copy()
    moved[7, 0] += 0.03
    assert not table.is_current(moved)
    # a reused table still holds every pair within the cut-off after small moves
    shifted = samples + np.random.default_rng(1).normal(scale=0.005, size=samples.shape)
    assert table.is_current(shifted)
    cost = euclidean_cost(table, shifted, quad, 0.1)
    dense = ((quad[:, None, :] - shifted[None]) ** 2).sum(-1)
    assert np.all(_kept(cost, dense.shape)[dense <= 0.01])


def _pair_set(table):
    return set(zip(table.rows.tolist(), table.indices.tolist(), strict=True))


@pytest.mark.parametrize("compiled", [True, False])
def test_a_refreshed_table_searches_again_only_the_samples_that_moved_too_far(clouds, monkeypatch, compiled):
    if compiled and not _kernels.AVAILABLE:
        pytest.skip("numba is not installed")
    monkeypatch.setattr(_kernels, "AVAILABLE", compiled and _kernels.AVAILABLE)
    monkeypatch.setattr(cost_module, "_PARTIAL_MIN_PAIRS", 0)  # a small table, refreshed in part
    samples, quad = clouds
    radius, slack = 0.1, 0.02
    trees = quad_trees(quad, 2)
    table = neighbour_table(samples, quad, radius, slack=slack, trees=trees)
    assert refreshed_table(table, samples + 0.01, quad, radius, slack=slack, trees=trees) is table
    moved = samples.copy()
    movers = [3, 50, 51, 120]
    moved[movers] += [0.3, -0.2, 0.05]  # far from where they were searched
    refreshed = refreshed_table(table, moved, quad, radius, slack=slack, trees=trees)
    # the movers' pairs are those of a fresh search from their new places, the others'
    # are kept as they were (a row left with no pair gets its nearest sample), and only
    # the movers take new anchors
    fresh = _pair_set(neighbour_table(moved, quad, radius, slack=slack))
    pairs = _pair_set(refreshed)
    stayed = set(range(len(samples))) - set(movers)
    before = {p for p in _pair_set(table) if p[1] in stayed}
    after = {p for p in pairs if p[1] in stayed}
    assert before <= after
    lengths = np.diff(refreshed.indptr)
    assert all(lengths[row] == 1 for row, _ in after - before)
    mover_pairs = {p for p in pairs if p[1] in movers}
    reach = radius + slack
    within = {(j, k) for j, k in fresh if k in movers and np.linalg.norm(quad[j] - moved[k]) <= reach}
    assert within and within <= mover_pairs
    np.testing.assert_array_equal(refreshed.anchors[movers], moved[movers])
    stayed_rows = np.setdiff1d(np.arange(len(samples)), movers)
    np.testing.assert_array_equal(refreshed.anchors[stayed_rows], samples[stayed_rows])
    # CSR order: rows ascending, samples ascending within a row, no row empty
    assert np.all(np.diff(refreshed.indptr) >= 1)
    np.testing.assert_array_equal(refreshed.rows, np.repeat(np.arange(len(quad)), np.diff(refreshed.indptr)))
    for j in range(len(quad)):
        row = refreshed.indices[refreshed.indptr[j] : refreshed.indptr[j + 1]]
        assert np.all(np.diff(row) > 0)
    # every pair within the cut-off of the moved samples is there
    cost = euclidean_cost(refreshed, moved, quad, radius)
    dense = ((quad[:, None, :] - moved[None]) ** 2).sum(-1)
    assert np.all(_kept(cost, dense.shape)[dense <= radius**2])
    # below the size where a merge pays, a full search
    monkeypatch.setattr(cost_module, "_PARTIAL_MIN_PAIRS", table.n_pairs + 1)
    small = refreshed_table(table, moved, quad, radius, slack=slack, trees=trees)
    np.testing.assert_array_equal(small.anchors, moved)
    assert _pair_set(small) == fresh
    monkeypatch.setattr(cost_module, "_PARTIAL_MIN_PAIRS", 0)
    # many movers: a full search
    everyone = samples + 0.05
    full = refreshed_table(table, everyone, quad, radius, slack=slack, trees=trees)
    assert _pair_set(full) == _pair_set(neighbour_table(everyone, quad, radius, slack=slack))


def test_movers_found_by_ball_queries_have_the_pairs_of_a_dual_tree_search(clouds, monkeypatch):
    from scipy.spatial import cKDTree

    samples, quad = clouds
    trees = quad_trees(quad, 2)
    movers = np.array([3, 50, 51, 120, 199], dtype=np.int32)
    tree = cKDTree(samples[movers])
    by_ball = cost_module._search_pairs(tree, movers, 0.12, trees, movers=True)
    monkeypatch.setattr(cost_module, "_FEW_MOVERS", 0)
    by_dual_tree = cost_module._search_pairs(tree, movers, 0.12, trees, movers=True)
    pairs = set(zip(*by_ball, strict=True))
    assert pairs and pairs == set(zip(*by_dual_tree, strict=True))
    assert len(pairs) == len(by_ball[0])  # no pair twice


def test_first_guess_of_the_count_follows_the_density():
    assert neighbour_count(1.0, 10.0) == int(np.ceil(2.0 * np.pi * 10))
    assert neighbour_count(1e-3, 1.0) == 8


def test_crease_factor_is_path_over_chord_squared():
    # theta = angle between the normals; interior angle of the crease is pi - theta
    theta = np.array([0.0, 0.3, 1.2, np.pi / 2, 2 * np.pi / 3, 0.9 * np.pi])
    a = 0.7
    chord = 2 * a * np.cos(theta / 2)
    expected = np.minimum((2 * a / chord) ** 2, 2.0)
    np.testing.assert_allclose(crease_factor(np.cos(theta)), expected, rtol=1e-12)
    np.testing.assert_allclose(crease_factor(np.cos(theta), cap=4.0), np.minimum((2 * a / chord) ** 2, 4.0))


def test_bend_factor_is_arc_over_chord_squared():
    # points on a circle of radius r whose normals differ by theta: arc r theta, chord 2 r sin(theta / 2)
    theta = np.array([0.0, 1e-4, 0.3, 1.2, np.pi / 2, 2 * np.pi / 3, 0.9 * np.pi, np.pi])
    r = 0.7
    arc, chord = r * theta, 2 * r * np.sin(theta / 2)
    expected = np.divide(arc, chord, out=np.ones_like(theta), where=chord > 0) ** 2
    # a series below 60 degrees (2e-5 off at 60), the arcsine beyond, on both paths
    np.testing.assert_allclose(bend_factor(np.cos(theta)), expected, rtol=3e-5)
    np.testing.assert_allclose(bend_factor(np.cos(theta).astype(np.float32)), expected, rtol=3e-5)
    dense = np.linspace(0.0, np.pi, 2001)
    exact = np.divide(dense / 2, np.sin(dense / 2), out=np.ones_like(dense), where=dense > 0) ** 2
    np.testing.assert_allclose(bend_factor(np.cos(dense).astype(np.float32)), exact, rtol=3e-5)


def test_crease_correction_gives_squared_arc_lengths_on_a_cylinder():
    # a sample and quadrature points on a cylinder of radius 0.5 about the x axis, normals
    # pointing out: the corrected cost is the squared distance round the cylinder
    radius = 0.5
    angles = np.array([0.2, 1.0, np.pi / 2, 2.5])
    samples = np.array([[0.0, 0.0, radius]])
    normals = np.array([[0.0, 0.0, 1.0]])
    quad_normals = np.stack([np.zeros_like(angles), np.sin(angles), np.cos(angles)], axis=1)
    table = neighbour_table(samples, radius * quad_normals, np.inf)
    cost = euclidean_cost(table, samples, radius * quad_normals, np.inf)
    corrected = crease_corrected_cost(cost, normals, quad_normals)
    order = np.argsort(table.indices)
    np.testing.assert_allclose(corrected.cost[order], (radius * angles) ** 2, rtol=1e-5)


def test_crease_correction_beside_a_sharp_crease():
    # the quadrature point is on the other face of a 90-degree crease along the x axis;
    # marked as beside a sharp crease it takes the path over the crease, else the arc's
    samples = np.array([[0.0, 0.5, 0.0]])  # on the face z = 0 (normal +z)
    quad = np.array([[0.0, 0.0, -0.5], [0.0, 0.9, 0.0]])  # on the face y = 0 (normal -y), same face
    table = neighbour_table(samples, quad, np.inf)
    cost = euclidean_cost(table, samples, quad, np.inf)
    normals, quad_normals = np.array([[0.0, 0.0, 1.0]]), np.array([[0, -1.0, 0], [0, 0, 1.0]])
    sharp = crease_corrected_cost(cost, normals, quad_normals, sharp=np.array([True, True]))
    np.testing.assert_allclose(sharp.cost, [1.0, 0.16], rtol=1e-6)  # path 0.5 + 0.5; flat 0.4
    bent = crease_corrected_cost(cost, normals, quad_normals, sharp=np.array([False, True]))
    np.testing.assert_allclose(bent.cost, [0.5 * np.pi**2 / 8, 0.16], rtol=3e-5)  # a quarter circle
