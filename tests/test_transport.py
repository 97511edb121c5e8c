import numpy as np
import pytest

from surfwbn.transport.cost import euclidean_cost, neighbour_table
from surfwbn.transport.sinkhorn import sinkhorn

ot = pytest.importorskip("ot")


def _problem(n=30, m=400, seed=0):
    rng = np.random.default_rng(seed)
    samples, quad = rng.random((n, 2)), rng.random((m, 2))
    samples = np.column_stack([samples, np.zeros(n)])
    quad = np.column_stack([quad, np.zeros(m)])
    a = rng.random(n) + 0.5
    b = rng.random(m) + 0.5
    return samples, quad, a / a.sum(), b / b.sum()


def test_full_neighbourhood_matches_dense_log_sinkhorn_of_pot():
    samples, quad, a, b = _problem()
    eps = 0.01
    table = neighbour_table(samples, quad, np.inf)
    plan = sinkhorn(euclidean_cost(table, samples, quad, np.inf), a, b, eps, tol=1e-7, max_iter=5000)
    dense_cost = ((quad[:, None, :] - samples[None]) ** 2).sum(-1)
    reference = ot.sinkhorn(b, a, dense_cost, eps, method="sinkhorn_log", numItermax=20000, stopThr=1e-12)
    ours = plan.to_dense()
    assert plan.converged
    np.testing.assert_allclose(ours, reference, atol=2e-6 * reference.max(), rtol=0)
    assert plan.cost == pytest.approx(float((reference * dense_cost).sum()), rel=1e-4)


def test_plan_is_nonnegative_with_the_right_marginals():
    samples, quad, a, b = _problem(seed=1)
    table = neighbour_table(samples, quad, 0.4)
    plan = sinkhorn(euclidean_cost(table, samples, quad, 0.4), a, b, 0.01, tol=1e-6, max_iter=20000)
    assert plan.converged
    assert plan.values.min() >= 0
    np.testing.assert_allclose(plan.sample_marginal(), a, atol=1e-6)
    np.testing.assert_allclose(plan.quad_marginal(), b, rtol=1e-5)
    assert np.abs(plan.sample_marginal() - a).sum() == pytest.approx(plan.marginal_error, abs=1e-6)


def test_warm_start_from_the_potentials_converges_at_once():
    samples, quad, a, b = _problem(seed=2)
    cost = euclidean_cost(neighbour_table(samples, quad, np.inf), samples, quad, np.inf)
    cold = sinkhorn(cost, a, b, 0.01, tol=1e-6, max_iter=5000)
    warm = sinkhorn(cost, a, b, 0.01, sample_potential=cold.sample_potential, tol=1e-5, max_iter=5000)
    assert cold.iterations > 10
    assert warm.iterations <= 1
    np.testing.assert_allclose(warm.to_dense(), cold.to_dense(), atol=1e-7)


def test_small_eps_needs_absorption_and_stays_finite():
    samples, quad, a, b = _problem(seed=3)
    cost = euclidean_cost(neighbour_table(samples, quad, np.inf), samples, quad, np.inf)
    plan = sinkhorn(cost, a, b, 1e-4, tol=1e-4, max_iter=20000)
    assert np.all(np.isfinite(plan.sample_potential)) and np.all(np.isfinite(plan.values))
    assert plan.converged
    np.testing.assert_allclose(plan.sample_marginal(), a, atol=1e-4)


def test_transpose_apply_gives_barycentres():
    samples, quad, a, b = _problem(seed=4)
    cost = euclidean_cost(neighbour_table(samples, quad, np.inf), samples, quad, np.inf)
    plan = sinkhorn(cost, a, b, 0.01, tol=1e-7, max_iter=5000)
    dense = plan.to_dense()
    np.testing.assert_allclose(plan.transpose_apply(quad), dense.T @ quad, rtol=1e-5, atol=1e-9)
