"""Planar rectangles, equal-size combined classes, effective-area eps and point-set targets."""

import numpy as np
import pytest

import surfwbn
from surfwbn.mesh.surface import planar_rectangle
from surfwbn.sampler import prepare
from surfwbn.transport.classes import build_measures, class_spec, effective_area, point_measures
from surfwbn.transport.quadrature import surface_quadrature


def test_rectangle_gets_a_grid_of_square_cells():
    surface = planar_rectangle(3.0, 1.0)
    assert surface.area == pytest.approx(3.0) and surface.planar_extent == (3.0, 1.0)
    assert not surface.planar_square and surfwbn.unit_square().planar_square
    quadrature = surface_quadrature(surface, 1200)
    assert quadrature.size == 60 * 20
    steps = [np.diff(np.unique(quadrature.points[:, a])) for a in (0, 1)]
    np.testing.assert_allclose(np.concatenate(steps), 0.05)
    with pytest.raises(ValueError, match="width must be a positive finite number"):
        planar_rectangle(0.0, 1.0)


def test_equal_sizes_give_every_sample_of_the_union_the_same_mass():
    spec = class_spec([10, 30], equal_sizes=True)
    uniform, ramp = np.full(100, 0.01), np.linspace(0, 1, 100)
    ramp /= ramp.sum()
    measures, _ = build_measures(spec, [uniform, ramp], area=1.0, eps=0.25, cutoff=3.0)
    np.testing.assert_allclose(measures[2].sample_masses, 1 / 40)
    # the union's target weighs each class by its share of the samples
    np.testing.assert_allclose(measures[2].quad_masses, 0.25 * uniform + 0.75 * ramp)


def test_eps_follows_the_effective_area_of_a_density():
    areas = np.full(100, 0.01)
    half = np.where(np.arange(100) < 50, 0.02, 0.0)
    assert effective_area(half, areas, 2.0) == pytest.approx(1.0)
    spec = class_spec([10, 10], combos="none")
    measures, _ = build_measures(spec, [areas, half], 2.0, 0.25, 3.0, area_fractions=areas)
    assert measures[0].eps == pytest.approx(0.25 * 2.0 / 10)
    assert measures[1].eps == pytest.approx(0.25 * 1.0 / 10)


def test_a_density_on_part_of_the_square_is_as_regular_as_a_uniform_one():
    from surfwbn.analysis import spacing_stats

    left = surfwbn.sample(surfwbn.unit_square(), 256, seed=0, density=lambda p: (p[:, 0] < 0.5) * 1.0)
    assert left.points[:, 0].max() < 0.5 + 0.02
    inner = np.all((left.points[:, :2] > 0.05) & (left.points[:, :2] < [0.45, 0.95]), axis=1)
    assert spacing_stats(left.points, 0.5, mask=inner).delta_avg > 0.85


def test_point_targets_are_the_quadrature():
    rng = np.random.default_rng(0)
    points = np.vstack([rng.random((400, 2)) * 0.4, 0.6 + rng.random((300, 2)) * 0.4])
    labels = np.repeat([0, 1], [400, 300])
    targets = point_measures(points, labels)
    problem = prepare(surfwbn.unit_square(), [20, 15], targets=targets)
    assert problem.quadrature.size == 700
    np.testing.assert_allclose(problem.quadrature.masses, targets.masses.mean(axis=0))
    result = surfwbn.sample(surfwbn.unit_square(), [20, 15], targets=targets, seed=0, max_iter=30)
    # each class stays on its own points' square
    first, second = result.points[result.classes == 0], result.points[result.classes == 1]
    assert first[:, :2].max() < 0.4 and second[:, :2].min() > 0.6


def test_point_targets_errors():
    targets = point_measures(np.random.default_rng(0).random((30, 2)), np.repeat([0, 1], 15))
    with pytest.raises(ValueError, match="class 1 asks for 16 samples but its measure has only 15 points"):
        prepare(surfwbn.unit_square(), [5, 16], targets=targets)
    with pytest.raises(ValueError, match="point measures have 2 classes, the counts 3"):
        prepare(surfwbn.unit_square(), [5, 5, 5], targets=targets)
    with pytest.raises(ValueError, match="either a density or point measures"):
        prepare(surfwbn.unit_square(), [5, 5], targets=targets, density=lambda p: p[:, 0])
