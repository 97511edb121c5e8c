import dataclasses

import numpy as np
import pytest
from scipy.spatial import cKDTree

import surfwbn
from surfwbn.analysis import bond_orientational_order, interior_mask_square, spacing_stats
from surfwbn.mesh.surface import make_surface, unit_square
from surfwbn.sampler import SamplerConfig, initial_state, prepare, separate_close_pairs, step

from .conftest import dense_capacity, distance_to_mesh, shared_mesh


@pytest.fixture(scope="module")
def square_result():
    return surfwbn.sample(unit_square(), 1024, seed=0)


def test_square_matches_table_one(square_result):
    points = square_result.points
    assert points.shape == (1024, 3)
    assert np.all(points[:, 2] == 0)
    assert points[:, :2].min() >= 0 and points[:, :2].max() <= 1
    mask = interior_mask_square(points)
    stats = spacing_stats(points, 1.0, mask=mask)
    assert stats.delta_min >= 0.73
    assert stats.delta_avg >= 0.86
    # more ordered than random points (about 0.35) and far from a hexagonal lattice (1)
    assert 0.4 < bond_orientational_order(points, mask=mask) < 0.75


def test_random_points_fail_the_square_bar():
    # the same statistic on uniform random points: the bar is not trivially met
    points = np.random.default_rng(0).random((1024, 2))
    stats = spacing_stats(points, 1.0, mask=interior_mask_square(points))
    assert stats.delta_min < 0.1 and stats.delta_avg < 0.6


def test_eps_controls_regularity_as_in_table_one():
    # Table I: smaller eps -> more regular; large eps -> clumping
    averages = []
    for eps in (0.15, 0.3, 1.5):
        result = surfwbn.sample(unit_square(), 400, seed=1, eps=eps, config=SamplerConfig(min_distance=None))
        averages.append(spacing_stats(result.points, 1.0, mask=interior_mask_square(result.points)).delta_avg)
    assert averages[0] > averages[1] > averages[2]
    assert averages[2] < 0.75


def test_same_seed_same_output_other_seed_other_output():
    first = surfwbn.sample(unit_square(), 200, seed=5, max_iter=10)
    again = surfwbn.sample(unit_square(), 200, seed=5, max_iter=10)
    other = surfwbn.sample(unit_square(), 200, seed=6, max_iter=10)
    np.testing.assert_array_equal(first.points, again.points)
    assert not np.allclose(first.points, other.points)


def test_step_api_drives_the_same_loop_as_sample():
    # pushing close pairs apart only at the end: the loop, then the separation
    config = SamplerConfig(max_iter=6, tol=1e-12, separate_last=0)
    problem = prepare(unit_square(), 150, config)
    state = initial_state(problem, 3)
    for _ in range(6):
        state = step(problem, state)
        assert state.separated == 0
    state, moved = separate_close_pairs(problem, state)
    result = surfwbn.sample(unit_square(), 150, config=config, seed=3)
    np.testing.assert_array_equal(state.points, result.points)
    assert result.separated == moved == result.settings()["separated"] > 0
    assert state.iteration == result.iterations == 6
    assert len(result.energy_history) == 6


def test_steps_push_close_pairs_apart_in_the_last_iterations():
    config = SamplerConfig(max_iter=6, tol=1e-12, separate_last=2)
    problem = prepare(unit_square(), 150, config)
    state = initial_state(problem, 3)
    d_hex = spacing_stats(state.points, 1.0).d_hex
    closest, moved = [], []
    for _ in range(6):
        state = step(problem, state)
        closest.append(cKDTree(state.points).query(state.points, k=2)[0][:, 1].min() / d_hex)
        moved.append(state.separated)
    # the first four steps leave the transport's close pairs, the last two push them apart
    assert moved[:4] == [0] * 4 and min(closest[:4]) < 0.7
    assert all(count > 0 for count in moved[4:]) and min(closest[4:]) >= 0.7
    # sample() runs the same steps and has nothing left to push at the end
    result = surfwbn.sample(unit_square(), 150, config=config, seed=3)
    np.testing.assert_array_equal(state.points, result.points)
    assert result.separated == moved[-1]
    assert separate_close_pairs(problem, state)[1] == 0


def test_energy_decreases(square_result):
    energy = square_result.energy_history
    assert energy[-1] < energy[0]
    assert np.all(np.diff(energy[len(energy) // 3 :]) <= 1e-4 * energy[0])


def _assert_surface_quality(surface, result):
    # the core bar: on the surface, evenly spaced, each sample capturing an equal area
    stats = spacing_stats(result.points, surface.area)
    assert distance_to_mesh(surface, result.points).max() <= 1e-6 * stats.d_hex
    assert stats.delta_avg >= 0.87
    assert stats.delta_min >= 0.55
    assert stats.p01 >= 0.70
    assert dense_capacity(result.points, surface).cv <= 0.05


def test_bunny_quality_and_samples_on_the_surface(bunny):
    result = surfwbn.sample(bunny, 5000, seed=0)
    assert result.points.shape == (5000, 3)
    _assert_surface_quality(bunny, result)
    # the closest pairs pushed apart to the bound (Open3D's Poisson-disk samples: 0.69)
    assert spacing_stats(result.points, bunny.area).delta_min >= 0.7 and 0 < result.separated < 50
    # normals are unit normals of the faces the samples lie on
    np.testing.assert_allclose(np.linalg.norm(result.normals, axis=1), 1.0)
    face_normals = bunny.face_normals[np.searchsorted(bunny.source_face, result.face_index)]
    np.testing.assert_allclose(result.normals, face_normals)


_COARSE_TIPS = pytest.mark.xfail(
    reason="the cow's coarse facets (edges sharper than 30 degrees along 1600 spacings) and its "
    "parts thinner than the spacing hold delta_avg at 0.86 against the bar's 0.87; its capacity "
    "cv meets its bar (docs/design.md, Limits)",
    strict=False,
)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    ["spot.obj", "fandisk.obj", pytest.param("cow.obj", marks=_COARSE_TIPS)],
)
def test_quality_on_other_meshes(name):
    from surfwbn.exchange import load_surface

    surface = load_surface(shared_mesh(name))
    _assert_surface_quality(surface, surfwbn.sample(surface, 5000, seed=0))


def test_scale_and_rotation_do_not_change_the_statistics(bunny):
    angle = np.radians([30, 50, -20])
    cx, cy, cz = np.cos(angle)
    sx, sy, sz = np.sin(angle)
    rotation = (
        np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
        @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
        @ np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    )
    shift = np.array([1.0, -2.0, 3.0])
    variants = {
        "1e-3": (make_surface(bunny.vertices * 1e-3, bunny.faces), lambda x: x * 1e-3),
        "1e3": (make_surface(bunny.vertices * 1e3, bunny.faces), lambda x: x * 1e3),
        "rotated": (
            make_surface(bunny.vertices @ rotation.T + shift, bunny.faces),
            lambda x: x @ rotation.T + shift,
        ),
    }
    n, seed = 1000, 2
    problem = prepare(bunny, n)
    first = step(problem, initial_state(problem, seed)).points
    reference = spacing_stats(surfwbn.sample(bunny, n, seed=seed, max_iter=25).points, bunny.area)
    for name, (surface, moved) in variants.items():
        # the same start and, to rounding, the same first iteration, moved with the mesh
        # (float32 costs round differently, which can stop a Sinkhorn solve a sweep
        # sooner, and a few samples at near-ties of the projection go another way: from
        # there the runs part, as runs of two seeds do)
        transformed = prepare(surface, n)
        own_first = step(transformed, initial_state(transformed, seed)).points
        scale = np.linalg.norm(moved(bunny.vertices[1]) - moved(bunny.vertices[0])) / np.linalg.norm(
            bunny.vertices[1] - bunny.vertices[0]
        )
        gap = np.linalg.norm(own_first - moved(first), axis=1) / (scale * reference.d_hex)
        assert np.median(gap) < 1e-5, name
        stats = spacing_stats(surfwbn.sample(surface, n, seed=seed, max_iter=25).points, surface.area)
        # delta_min, the closest pair of 1000, spans 0.50-0.59 over seeds 0-5
        assert abs(stats.delta_min - reference.delta_min) < 0.06, name
        assert abs(stats.delta_avg - reference.delta_avg) < 0.01, name


def test_open_boundary_and_duplicate_vertices():
    # a square made of two triangles that do not share vertices: open boundary, duplicates
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    surface = make_surface(vertices, [[0, 1, 2], [3, 4, 5]])
    result = surfwbn.sample(surface, 300, seed=0)
    assert result.points.shape == (300, 3)
    assert np.abs(result.points[:, 2]).max() < 1e-12
    assert result.points[:, :2].min() >= 0 and result.points[:, :2].max() <= 1
    stats = spacing_stats(result.points, 1.0, mask=interior_mask_square(result.points, 0.1))
    assert stats.delta_min > 0.6


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"eps": 0}, "eps must be a positive"),
        ({"eps": -1.0}, "eps must be a positive"),
        ({"theta": 2.0}, "theta must lie in"),
        ({"quad_ratio": 0.9}, "quad_ratio"),
        ({"max_iter": 0}, "max_iter must be a positive integer"),
        ({"separate_last": -1}, "separate_last must be a non-negative integer"),
        ({"separate_last": 2.5}, "separate_last must be a non-negative integer"),
    ],
)
def test_bad_settings_are_rejected(settings, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(SamplerConfig(), **settings)


@pytest.mark.parametrize(
    ("n", "error", "message"), [(0, ValueError, "positive"), (2.5, TypeError, "integer")]
)
def test_bad_counts_are_rejected(n, error, message):
    with pytest.raises(error, match=message):
        surfwbn.sample(unit_square(), n)


def test_too_many_samples_for_the_quadrature_are_rejected():
    # a single tiny triangle of 3 refinement pieces cannot hold 1000 samples at ratio 1/2
    surface = make_surface([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    with pytest.raises(ValueError, match="too large for the quadrature|too many samples"):
        surfwbn.sample(surface, 10**9)


def test_unknown_setting_is_rejected():
    with pytest.raises(TypeError, match="unknown sampler setting"):
        surfwbn.sample(unit_square(), 10, epsilon=0.2)


def test_a_request_beyond_the_memory_available_is_refused_up_front(monkeypatch):
    from surfwbn import sampler
    from surfwbn.sampler import memory, preparation

    need = sampler.memory_estimate(unit_square(), 2_000_000, SamplerConfig())
    # the estimate grows linearly with n (nothing of size n * m)
    ratio = need / sampler.memory_estimate(unit_square(), 200_000, SamplerConfig())
    assert 8 < ratio < 10.5
    monkeypatch.setattr(memory, "_available_memory", lambda: need // 2)
    with monkeypatch.context() as patch:
        # refused before any quadrature is built
        patch.setattr(preparation, "surface_quadrature", lambda *args, **kwargs: pytest.fail("built"))
        with pytest.raises(ValueError, match=r"n = 2000000 .* needs about [0-9.]+ GiB, more than the"):
            sampler.prepare(unit_square(), 2_000_000)
    monkeypatch.setattr(memory, "_available_memory", lambda: need * 2)
    assert sampler.prepare(unit_square(), 1000).n == 1000


def test_the_default_eps_follows_the_domain(bunny):
    from surfwbn.sampler import PLANAR_EPS, SURFACE_EPS, config_for, default_eps, memory_estimate

    assert default_eps(unit_square()) == PLANAR_EPS and default_eps(bunny) == SURFACE_EPS
    assert SURFACE_EPS < PLANAR_EPS
    assert surfwbn.sample(unit_square(), 64, seed=0, max_iter=2).config.eps == PLANAR_EPS
    assert surfwbn.sample(bunny, 64, seed=0, max_iter=2).config.eps == SURFACE_EPS
    # an explicit value is kept; the memory estimate counts the pairs of the eps used
    assert config_for(bunny, SamplerConfig(eps=0.4)).eps == 0.4
    assert memory_estimate(bunny, 5000, SamplerConfig()) == memory_estimate(
        bunny, 5000, SamplerConfig(eps=SURFACE_EPS)
    )


def test_momentum_carries_the_last_move_only_when_the_classes_share_a_target():
    square = unit_square()

    def moved_by_momentum(counts, **options):
        plain = surfwbn.sample(square, counts, seed=1, max_iter=6, momentum=0.0, **options)
        carried = surfwbn.sample(square, counts, seed=1, max_iter=6, momentum=0.25, **options)
        return float(np.abs(plain.points - carried.points).max())

    assert moved_by_momentum(200) > 1e-3
    assert moved_by_momentum([100, 100]) > 1e-3
    # classes of different densities: no momentum, whatever the setting
    ramps = [lambda p: 1.0 + p[:, 0], lambda p: 2.0 - p[:, 0]]
    assert moved_by_momentum([100, 100], density=ramps) == 0.0
    with pytest.raises(ValueError, match="momentum must lie in"):
        SamplerConfig(momentum=1.0)
