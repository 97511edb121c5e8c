import numpy as np
import pytest

from surfwbn.mesh.projection import build_projector, project
from surfwbn.mesh.surface import make_surface, refine
from surfwbn.transport.quadrature import quadrature_spacing

from .conftest import distance_to_mesh


@pytest.fixture(scope="module")
def spot_projector(spot):
    return build_projector(spot, refine(spot, 0.5 * quadrature_spacing(spot.area, 5000)))


def test_projected_points_lie_on_the_surface_and_are_closest(spot, spot_projector):
    import trimesh

    rng = np.random.default_rng(0)
    mesh = trimesh.Trimesh(spot.vertices, spot.faces, process=False)
    base, _ = trimesh.sample.sample_surface(mesh, 3000, seed=1)
    spacing = np.sqrt(spot.area / 5000)
    points = base + rng.normal(scale=0.3 * spacing, size=base.shape)
    projection = project(spot_projector, points)
    reference, reference_distance, _ = trimesh.proximity.closest_point(mesh, points)
    # on the surface: a point of the reported face, to rounding
    assert distance_to_mesh(spot, projection.points).max() < 1e-12
    corners = spot.vertices[spot.faces[projection.face_index]]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    assert np.abs(np.einsum("ij,ij->i", projection.points - corners[:, 0], normal)).max() < 1e-12
    # closest: never farther than trimesh's search, and the same point almost everywhere
    # (trimesh's candidate search misses the closest face for a few points, ours does not)
    assert np.all(projection.distance <= reference_distance + 1e-12)
    same = np.linalg.norm(projection.points - reference, axis=1) < 1e-9
    assert same.mean() > 0.99


def test_points_on_the_surface_stay_put(spot, spot_projector):
    import trimesh

    mesh = trimesh.Trimesh(spot.vertices, spot.faces, process=False)
    points, faces = trimesh.sample.sample_surface(mesh, 2000, seed=2)
    projection = project(spot_projector, points)
    assert projection.distance.max() < 1e-12
    assert np.mean(projection.face_index == faces) > 0.99


def test_points_beyond_an_edge_land_on_the_edge():
    surface = make_surface([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    projector = build_projector(surface, refine(surface, 0.2))
    projection = project(projector, np.array([[0.5, -0.3, 0.2], [2.0, 2.0, 0.0], [0.2, 0.2, 1.0]]))
    np.testing.assert_allclose(projection.points, [[0.5, 0, 0], [0.5, 0.5, 0], [0.2, 0.2, 0]], atol=1e-12)
    np.testing.assert_array_equal(projection.on_boundary, [True, True, False])
