import numpy as np
import pytest

from surfwbn.mesh.surface import make_surface, principal_frame, refine, unit_square


def test_single_triangle_area_and_normal():
    surface = make_surface([[0, 0, 0], [2, 0, 0], [0, 3, 0]], [[0, 1, 2]])
    assert surface.area == pytest.approx(3.0)
    np.testing.assert_allclose(surface.face_normals[0], [0, 0, 1])


def test_degenerate_faces_are_dropped_and_indices_map_back():
    vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [0, 0, 0]]  # 4 duplicates 0
    faces = [[0, 1, 3], [0, 1, 2], [0, 4, 2], [1, 2, 4]]  # collinear, good, repeated vertex, good
    surface = make_surface(vertices, faces)
    np.testing.assert_array_equal(surface.source_face, [1, 3])
    assert surface.area == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("vertices", "faces", "message"),
    [
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.zeros((0, 3), int), "no faces"),
        ([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], "zero area"),
        ([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "NaN or infinite"),
        ([[0, 0, np.inf], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "NaN or infinite"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]], "face indices"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1]], "triangles"),
    ],
)
def test_bad_meshes_are_rejected(vertices, faces, message):
    with pytest.raises(ValueError, match=message):
        make_surface(vertices, faces)


def test_refine_partitions_each_face_exactly():
    rng = np.random.default_rng(0)
    vertices = rng.random((30, 3))
    faces = np.array([rng.choice(30, 3, replace=False) for _ in range(12)])
    surface = make_surface(vertices, faces)
    refined = refine(surface, 0.1)
    per_face = np.bincount(refined.parent_face, weights=refined.areas, minlength=len(surface.faces))
    np.testing.assert_allclose(per_face, surface.face_areas, rtol=1e-12)
    # every piece centroid lies inside its parent triangle (barycentric coordinates >= 0)
    corners = surface.vertices[surface.faces[refined.parent_face]]
    e1, e2 = corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    rhs = refined.centroids - corners[:, 0]
    gram = np.stack(
        [
            np.stack([(e1 * e1).sum(1), (e1 * e2).sum(1)], 1),
            np.stack([(e1 * e2).sum(1), (e2 * e2).sum(1)], 1),
        ],
        1,
    )
    coords = np.linalg.solve(gram, np.stack([(rhs * e1).sum(1), (rhs * e2).sum(1)], 1)[..., None])[..., 0]
    assert coords.min() > 0 and coords.sum(axis=1).max() < 1
    # the sub-triangle edge bound: area of a piece at most that of an equilateral triangle of edge 0.1
    longest = np.max(np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2), axis=1)
    k = np.sqrt(surface.face_areas[refined.parent_face] / refined.areas)
    assert np.all(longest / k <= 0.1 + 1e-12)


def test_principal_frame_turns_with_the_points():
    rng = np.random.default_rng(1)
    points = rng.random((500, 3)) * [3, 2, 1]
    weights = rng.random(500)
    angle = 0.7
    rotation = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    origin, axes = principal_frame(points, weights)
    origin_r, axes_r = principal_frame(points @ rotation.T + 5, weights)
    local = (points - origin) @ axes.T
    local_r = (points @ rotation.T + 5 - origin_r) @ axes_r.T
    np.testing.assert_allclose(local, local_r, atol=1e-10)


def test_unit_square():
    square = unit_square()
    assert square.area == 1.0 and square.planar_square


def test_the_degeneracy_threshold_follows_the_mesh_not_its_position():
    # a unit triangle and one a million times smaller in area: kept at the origin and at 1e7
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1e-3, 0, 1], [0, 1e-3, 1]], float)
    faces = [[0, 1, 2], [3, 4, 5]]
    for offset in (0.0, 1e7):
        surface = make_surface(vertices + offset, faces)
        assert len(surface.faces) == 2 and surface.dropped_faces == 0
        np.testing.assert_allclose(surface.face_areas, [0.5, 5e-7], rtol=1e-6)
        np.testing.assert_allclose(surface.face_normals, [[0, 0, 1], [0, 0, 1]], atol=1e-6)
    # a face below DEGENERATE_AREA of the squared diagonal is dropped and counted
    thin = np.vstack([vertices[:3], [[0, 0, 0], [1, 0, 0], [0.5, 1e-16, 0]]])
    surface = make_surface(thin, [[0, 1, 2], [3, 4, 5]])
    assert surface.dropped_faces == 1 and 0 < surface.dropped_area < 1e-15
    np.testing.assert_array_equal(surface.source_face, [0])


def test_flipped_edges_finds_faces_run_the_wrong_way():
    from surfwbn.mesh.surface import flipped_edges

    square = unit_square()
    assert flipped_edges(square) == (0, 1)
    flipped = make_surface(square.vertices, [[0, 1, 2], [0, 3, 2]])
    assert flipped_edges(flipped) == (1, 1)


def test_piece_count_is_the_refinement_size():
    from surfwbn.mesh.surface import piece_count

    vertices = np.array([[0, 0, 0], [1, 0, 0], [0.3, 0.8, 0], [0, 0, 1], [5, 0, 1], [2.5, 0.01, 1]], float)
    surface = make_surface(vertices, [[0, 1, 2], [3, 4, 5]])
    for edge in (0.5, 0.1, 0.02, 0.007):
        pieces = refine(surface, edge)
        assert piece_count(surface, edge) == len(pieces.areas)
        np.testing.assert_allclose(np.bincount(pieces.parent_face, weights=pieces.areas), surface.face_areas)


def test_centre_extent_and_corners_follow_the_faces_only():
    # vertex 3 is used by no face: the bounds are the triangle's
    vertices = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0], [9.0, 9.0, 9.0]])
    surface = make_surface(vertices, [[0, 1, 2]])
    np.testing.assert_array_equal(surface.centre, [1.0, 0.5, 0.0])
    assert surface.extent == pytest.approx(np.sqrt(5.0))
    np.testing.assert_array_equal(surface.corners, vertices[[[0, 1, 2]]])
    # gathered once: the projector's triangles are the surface's corners, not a copy
    from surfwbn.mesh.projection import build_projector

    projector = build_projector(surface, refine(surface, 0.5))
    assert np.shares_memory(projector.triangles, surface.corners)
    surface.corners[0, 0, 0] = 0.25  # (a test may write to them)
    assert projector.triangles[0, 0, 0] == 0.25
