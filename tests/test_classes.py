import numpy as np
import pytest

import surfwbn
from surfwbn.analysis import interior_mask_square, low_frequency_power, spacing_stats
from surfwbn.transport.classes import build_measures, class_spec, default_weights, parse_combos


def test_default_weights_are_the_papers():
    np.testing.assert_allclose(class_spec([5, 5]).weights, np.array([1, 1, 2]) / 4)
    three = class_spec([5, 5, 5], combos="all")
    assert three.members == ((0,), (1,), (2,), (0, 1), (0, 2), (1, 2), (0, 1, 2))
    np.testing.assert_allclose(three.weights, np.array([1, 1, 1, 2, 2, 2, 9]) / 18)
    np.testing.assert_allclose(class_spec([5] * 7).weights, np.array([1] * 7 + [7]) / 14)
    assert class_spec(10).members == ((0,),) and class_spec(10).weights == (1.0,)
    np.testing.assert_allclose(default_weights([(0,), (1,)], 2), [0.5, 0.5])


def test_explicit_combos_and_weights():
    spec = class_spec([3, 4, 5], combos="0+1, 2+1", weights=[1, 1, 1, 3, 3])
    assert spec.combos == ((0, 1), (1, 2))
    np.testing.assert_allclose(spec.weights, np.array([1, 1, 1, 3, 3]) / 9)
    assert parse_combos([[1, 0], [0, 1]], 2) == ((0, 1),)
    assert parse_combos("none", 3) == ()


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"counts": [10, 0]}, ValueError, "count of class 1 must be a positive integer"),
        ({"counts": [10, -2]}, ValueError, "count of class 1"),
        ({"counts": [10, 2.5]}, TypeError, "count of class 1"),
        ({"counts": [10, 10], "combos": "0+2"}, ValueError, "names class 2"),
        ({"counts": [10, 10], "combos": "0+x"}, ValueError, "combos must be"),
        ({"counts": [10, 10], "combos": [[1]]}, ValueError, "at least two classes"),
        ({"counts": [10, 10], "weights": [1, 1]}, ValueError, "one value per measure"),
        ({"counts": [10, 10], "weights": [1, -1, 1]}, ValueError, "non-negative"),
        ({"counts": [10, 10], "weights": [0, 0, 0]}, ValueError, "not all be zero"),
        ({"counts": [10, 10], "weights": [1, 0, 0]}, ValueError, "class 1 is in no measure"),
    ],
)
def test_bad_specifications(kwargs, error, message):
    counts = kwargs.pop("counts")
    with pytest.raises(error, match=message):
        class_spec(counts, **kwargs)


def test_measures_give_each_member_class_an_equal_share():
    spec = class_spec([10, 30], combos="union")
    uniform = np.full(100, 0.01)
    ramp = np.linspace(0, 1, 100)
    ramp /= ramp.sum()
    measures, classes = build_measures(spec, [uniform, ramp], area=2.0, eps=0.25, cutoff=3.0)
    np.testing.assert_array_equal(classes, [0] * 10 + [1] * 30)
    union = measures[2]
    assert union.members == (0, 1)
    np.testing.assert_allclose(union.sample_masses[:10], 1 / 20)  # 1 / (2 * 10): larger samples
    np.testing.assert_allclose(union.sample_masses[10:], 1 / 60)
    np.testing.assert_allclose(union.sample_masses.sum(), 1.0)
    # the union's density is the mean of its members'; the ramp's zero is left out of class 1
    np.testing.assert_allclose(union.quad_masses, (uniform + ramp) / 2)
    assert len(measures[1].quad_index) == 99
    assert measures[2].eps == pytest.approx(0.25 * 2.0 / 40)


@pytest.fixture(scope="module")
def two_classes():
    return surfwbn.sample(surfwbn.unit_square(), [1000, 1000], seed=0)


def _stats(points):
    return spacing_stats(points, 1.0, mask=interior_mask_square(points))


def test_each_class_and_the_union_are_blue_noise(two_classes):
    result = two_classes
    assert [int((result.classes == c).sum()) for c in (0, 1)] == [1000, 1000]
    random_power = low_frequency_power(np.random.default_rng(0).random((1000, 2)))
    assert random_power > 0.6
    for points in (result.points[result.classes == 0], result.points[result.classes == 1], result.points):
        assert _stats(points).delta_avg >= 0.80
        assert low_frequency_power(points) < 0.25 * random_power


def test_weight_trade_off_of_figure_six(two_classes):
    favoured = surfwbn.sample(surfwbn.unit_square(), [1000, 1000], seed=0, weights=[4, 1, 2])
    first = _stats(favoured.points[favoured.classes == 0]).delta_avg
    second = _stats(favoured.points[favoured.classes == 1]).delta_avg
    balanced = _stats(two_classes.points[two_classes.classes == 0]).delta_avg
    assert first > second + 0.02
    assert first > balanced


def test_different_sizes_run_and_report_radii():
    result = surfwbn.sample(surfwbn.unit_square(), [62, 250, 1000], seed=0)
    assert [int((result.classes == c).sum()) for c in range(3)] == [62, 250, 1000]
    radii = result.class_radii
    np.testing.assert_allclose(radii[0] / radii[2], np.sqrt(1000 / 62))
    # the class of the largest objects keeps blue noise (the paper's Fig. 1)
    assert _stats(result.points[result.classes == 0]).delta_avg > 0.8


def test_random_weights_are_seeded():
    first = surfwbn.sample(surfwbn.unit_square(), [100, 100], seed=3, random_weights=True, max_iter=8)
    again = surfwbn.sample(surfwbn.unit_square(), [100, 100], seed=3, random_weights=True, max_iter=8)
    plain = surfwbn.sample(surfwbn.unit_square(), [100, 100], seed=3, max_iter=8)
    np.testing.assert_array_equal(first.points, again.points)
    assert not np.allclose(first.points, plain.points)


def test_conflicts_ratio_is_far_below_random(two_classes):
    from surfwbn.analysis import conflicts_ratio
    from surfwbn.transport.quadrature import square_grid_quadrature

    dense = square_grid_quadrature(250**2)
    ours = conflicts_ratio(two_classes.points, two_classes.classes, dense.points, dense.masses)
    rng = np.random.default_rng(0)
    scattered = np.column_stack([rng.random((2000, 2)), np.zeros(2000)])
    reference = conflicts_ratio(scattered, two_classes.classes, dense.points, dense.masses)
    assert 0 < ours < 0.3 * reference


def _settled(counts, eps, iterations=40, seed=3):
    from surfwbn.sampler import SamplerConfig, initial_state, prepare, step

    problem = prepare(surfwbn.unit_square(), counts, SamplerConfig(eps=eps, max_iter=iterations))
    state = initial_state(problem, seed)
    while state.iteration < iterations and not state.converged:
        state = step(problem, state)
    return problem, state


def test_desired_centroids_are_the_dense_plans_barycentres():
    ot = pytest.importorskip("ot")
    from surfwbn.sampler import desired_centroids

    problem, state = _settled([40, 40], 0.25, iterations=6)
    d_hex = np.sqrt(2 / (np.sqrt(3) * problem.n))
    for measure, centroids in zip(problem.measures, desired_centroids(problem, state), strict=True):
        quad = problem.quadrature_of(measure).points
        points = state.points[measure.samples]
        cost = ((points[:, None, :] - quad[None, measure.quad_index, :]) ** 2).sum(-1)
        plan = ot.sinkhorn(
            measure.sample_masses,
            measure.quad_masses,
            cost,
            measure.eps,
            method="sinkhorn_log",
            stopThr=1e-9,
            numItermax=20000,
        )
        reference = plan @ quad[measure.quad_index] / plan.sum(axis=1, keepdims=True)
        assert np.abs(centroids - reference).max() < 0.005 * d_hex


def test_plan_conflicts_ratio_falls_as_eps_grows():
    # Fig. 9: a larger eps spreads the plans, so class and union ask for closer places
    from surfwbn.analysis import plan_conflicts_ratio

    # (through the paper's working range 1/200 to 1/120, ours 0.15 to 0.4; past it the
    # pattern starts to clump and R rises again: benchmarks/bench_classes.py)
    ratios = [plan_conflicts_ratio(*_settled([200, 200], eps)) for eps in (0.05, 0.15, 0.35)]
    assert ratios[0] > 1.2 * ratios[1] > 1.2**2 * ratios[2] > 0
    with pytest.raises(ValueError, match="several classes"):
        plan_conflicts_ratio(*_settled([100], 0.25, iterations=2))


@pytest.mark.slow
@pytest.mark.parametrize(
    ("counts", "combos", "weights"), [([1024] * 3, "all", None), ([512] * 7, "union", None)]
)
def test_three_and_seven_classes(counts, combos, weights):
    result = surfwbn.sample(surfwbn.unit_square(), counts, combos=combos, weights=weights, seed=0)
    # random points: delta_avg about 0.5, low-frequency power about 1
    for c in range(len(counts)):
        points = result.points[result.classes == c]
        assert _stats(points).delta_avg > 0.7
        assert low_frequency_power(points) < 0.3
    assert _stats(result.points).delta_avg > 0.8


def test_class_measures_get_quadratures_of_their_own_size():
    from surfwbn.sampler import SamplerConfig, prepare

    problem = prepare(surfwbn.unit_square(), [300, 100], SamplerConfig(quad_ratio=1 / 8))
    shared = problem.quadrature.size
    assert shared >= 0.95 * 8 * 400
    for measure in problem.measures:
        quadrature = problem.quadrature_of(measure)
        wanted = 8 * len(measure.samples)
        if len(measure.members) == 2:
            assert measure.level == 0 and quadrature is problem.quadrature
        else:
            assert measure.level > 0 and 0.95 * wanted <= quadrature.size <= 1.1 * wanted
        np.testing.assert_allclose(measure.quad_masses.sum(), 1.0)
        assert measure.quad_index.max() < quadrature.size
    # the start reads each class's target on the shared quadrature
    from surfwbn.sampler import quadrature_masses_of

    assert quadrature_masses_of(problem, 1).shape == (shared,)
