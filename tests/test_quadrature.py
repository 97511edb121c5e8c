import numpy as np
import pytest
from scipy.spatial import cKDTree

from surfwbn.analysis import spacing_stats
from surfwbn.mesh.surface import make_surface, unit_square
from surfwbn.transport.quadrature import square_grid_quadrature, surface_quadrature

from .conftest import distance_to_mesh, shared_mesh


def test_square_grid_is_regular():
    quadrature = square_grid_quadrature(400)
    assert quadrature.size == 400
    assert quadrature.masses.sum() == pytest.approx(1.0)
    distance, _ = cKDTree(quadrature.points).query(quadrature.points, k=2)
    np.testing.assert_allclose(distance[:, 1], 1 / 20)
    assert quadrature.points[:, :2].min() == pytest.approx(1 / 40)


def test_masses_are_area_fractions_and_points_hug_the_surface(spot):
    quadrature = surface_quadrature(spot, 20000)
    assert quadrature.masses.sum() == pytest.approx(1.0, abs=1e-12)
    assert quadrature.masses.min() > 0
    assert abs(quadrature.size - 20000) <= 0.1 * 20000
    # area centroids of small patches: off the surface by far less than the spacing
    assert distance_to_mesh(spot, quadrature.points).max() < 0.2 * quadrature.spacing


def test_several_components_get_mass_by_area():
    # two unit squares far apart, the second twice as large (area 4)
    vertices = np.array(
        [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [10, 0, 0], [12, 0, 0], [12, 2, 0], [10, 2, 0]], float
    )
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    quadrature = surface_quadrature(make_surface(vertices, faces), 2000)
    first = quadrature.points[:, 0] < 5
    assert quadrature.masses[first].sum() == pytest.approx(0.2, abs=1e-9)
    assert quadrature.masses[~first].sum() == pytest.approx(0.8, abs=1e-9)


def test_even_in_space_on_an_uneven_triangulation():
    # cow: face areas span 50x; face centroids alone are badly uneven
    from surfwbn.exchange import load_surface

    cow = load_surface(shared_mesh("cow.obj"))
    centroid_spacing = spacing_stats(cow.vertices[cow.faces].mean(axis=1), cow.area)
    quadrature = surface_quadrature(cow, 30000)
    spacing = spacing_stats(quadrature.points, cow.area)
    assert centroid_spacing.p05 < 0.3
    # (the lowest percentiles are pairs across the narrow gap between tail and body)
    assert spacing.p05 > 0.6
    assert spacing.delta_avg > 0.75
    # each point carries the area around it: no mass more than 4x the mean
    assert quadrature.masses.max() < 4 * quadrature.masses.mean()


def test_normals_are_unit_and_match_the_faces(spot):
    quadrature = surface_quadrature(spot, 5000)
    np.testing.assert_allclose(np.linalg.norm(quadrature.normals, axis=1), 1.0)
    # each normal agrees with the face nearest to its point
    import trimesh

    mesh = trimesh.Trimesh(spot.vertices, spot.faces, process=False)
    _, _, face = trimesh.proximity.closest_point(mesh, quadrature.points)
    agreement = np.einsum("ij,ij->i", quadrature.normals, spot.face_normals[face])
    assert np.median(agreement) > 0.99 and agreement.min() > 0


def test_the_two_sides_of_a_thin_sheet_stay_apart():
    # two parallel unit squares 1/20 apart facing away from each other; cells of 1/10
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    top = vertices + [0, 0, 0.05]
    surface = make_surface(np.vstack([vertices, top]), [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7]])
    quadrature = surface_quadrature(surface, 200)
    up = quadrature.normals[:, 2] > 0
    np.testing.assert_allclose(np.abs(quadrature.normals[:, 2]), 1.0)
    assert quadrature.masses[up].sum() == pytest.approx(0.5, abs=1e-9)
    np.testing.assert_allclose(quadrature.points[up, 2], 0.05)
    np.testing.assert_allclose(quadrature.points[~up, 2], 0.0, atol=1e-15)


def test_square_surface_uses_the_grid():
    quadrature = surface_quadrature(unit_square(), 10000)
    assert quadrature.size == 10000
    np.testing.assert_allclose(quadrature.masses, 1e-4)


@pytest.mark.parametrize("held_count", [0, 40])
def test_lloyd_steps_are_repeated_voronoi_centroids(spot, held_count):
    from surfwbn.transport.quadrature import lloyd_steps, voronoi_centroids

    quadrature = surface_quadrature(spot, 8000)
    rng = np.random.default_rng(2)
    start = quadrature.points[rng.choice(quadrature.size, 500, replace=False)]
    moving, held = start[held_count:], start[:held_count]
    expected = moving
    for _ in range(4):
        expected = voronoi_centroids(np.vstack([expected, held]), quadrature.points, quadrature.masses)[
            : len(moving)
        ]
    found = lloyd_steps(moving, quadrature.points, quadrature.masses, 4, held=held if held_count else None)
    np.testing.assert_allclose(found, expected, rtol=0, atol=1e-12)
    # and they did move: the steps spread the random start
    assert spacing_stats(found, spot.area).delta_avg > spacing_stats(moving, spot.area).delta_avg + 0.1
