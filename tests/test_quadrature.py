import numpy as np
import pytest
from scipy.spatial import cKDTree

from surfwbn.analysis import spacing_stats
from surfwbn.quadrature import square_grid_quadrature, surface_quadrature
from surfwbn.surface import make_surface, unit_square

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
    from surfwbn.io import load_surface

    cow = load_surface(shared_mesh("cow.obj"))
    centroid_spacing = spacing_stats(cow.vertices[cow.faces].mean(axis=1), cow.area)
    quadrature = surface_quadrature(cow, 30000)
    spacing = spacing_stats(quadrature.points, cow.area)
    assert centroid_spacing.p01 < 0.35
    assert spacing.p01 > 0.5
    assert spacing.delta_avg > 0.75
    # each point carries the area around it: no mass more than 4x the mean
    assert quadrature.masses.max() < 4 * quadrature.masses.mean()


def test_square_surface_uses_the_grid():
    quadrature = surface_quadrature(unit_square(), 10000)
    assert quadrature.size == 10000
    np.testing.assert_allclose(quadrature.masses, 1e-4)
