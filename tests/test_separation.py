import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

import surfwbn
from surfwbn.analysis import spacing_stats
from surfwbn.mesh.projection import build_projector, project
from surfwbn.mesh.surface import make_surface, refine, unit_square
from surfwbn.sampler import SamplerConfig
from surfwbn.transport.separation import close_pairs, separate


@pytest.fixture(scope="module")
def square_projector():
    square = unit_square()
    return build_projector(square, refine(square, 0.1))


def test_close_pairs_and_their_deficits():
    points = np.array([[0.0, 0, 0], [0.05, 0, 0], [0.5, 0, 0], [0.58, 0, 0]])
    pairs, deficit = close_pairs(points, np.full(4, 0.05))
    np.testing.assert_array_equal(pairs, [[0, 1], [2, 3]])
    np.testing.assert_allclose(deficit, [0.05, 0.02])
    # pairs of two fixed points are left out
    pairs, _ = close_pairs(points, np.full(4, 0.05), fixed=np.array([True, True, False, False]))
    np.testing.assert_array_equal(pairs, [[2, 3]])


def test_pairs_near_moved_points_are_every_such_pair_once():
    # the later steps' search: every pair within reach with a point of the subset, found
    # around the current positions in a tree of earlier ones, each once with i < j
    from surfwbn.transport.separation import _pairs_near

    rng = np.random.default_rng(3)
    earlier = rng.random((400, 3))
    # a cluster of 40 within reach of each other: more than one search returns at once
    earlier[:40] = earlier[0] + rng.normal(0, 0.01, (40, 3))
    points = earlier + rng.normal(0, 0.002, earlier.shape)
    subset = np.sort(rng.choice(400, 90, replace=False))
    reach = 0.12
    found = _pairs_near(points, subset, cKDTree(earlier), reach)
    moved = np.zeros(400, bool)
    moved[subset] = True
    gap = np.linalg.norm(points[:, None] - earlier[None], axis=2)
    # a pair counts when the moved point's current position is within reach of the other's
    # earlier one
    i, j = np.nonzero((gap < reach) & moved[:, None] & ~np.eye(400, dtype=bool))
    expected = np.unique(np.sort(np.stack([i, j], 1), axis=1), axis=0)
    np.testing.assert_array_equal(found, expected)
    assert (found[:, 0] < found[:, 1]).all()


def test_fixed_points_stay_and_their_partners_move_the_whole_way(square_projector):
    points = np.array([[0.5, 0.5, 0], [0.52, 0.5, 0], [0.2, 0.2, 0], [0.2, 0.2, 0], [0.8, 0.8, 0]])
    normals = np.tile([0.0, 0.0, 1.0], (5, 1))
    fixed = np.array([True, False, False, False, False])
    done = separate(square_projector, points, normals, np.zeros(5, int), np.full(5, 0.05), fixed=fixed)
    np.testing.assert_array_equal(done.points[0], points[0])
    # the partner moved away along the chord, to the sum of the radii and the margin
    assert done.points[1, 0] >= 0.6 and abs(done.points[1, 1] - 0.5) < 1e-12
    # the coincident pair parted, the lone point stayed
    assert np.linalg.norm(done.points[2] - done.points[3]) >= 0.1
    np.testing.assert_array_equal(done.points[4], points[4])
    assert done.overlapping_after == 0 and done.moved == 3
    assert np.all(done.points[:, 2] == 0)


def test_runs_end_with_no_pair_closer_than_the_bound():
    # a small run leaves close pairs; the separation removes them, moving only a few
    n = 300
    plain = surfwbn.sample(unit_square(), n, seed=2, max_iter=4, config=SamplerConfig(min_distance=None))
    # pushed apart at the end only, so that the rest matches the plain run
    result = surfwbn.sample(unit_square(), n, seed=2, max_iter=4, separate_last=0)
    d_hex = spacing_stats(plain.points, 1.0).d_hex
    gap = cKDTree(plain.points).query(plain.points, k=2)[0][:, 1]
    assert gap.min() < 0.7 * d_hex
    assert spacing_stats(result.points, 1.0).delta_min >= 0.7
    moved = np.any(result.points != plain.points, axis=1)
    assert moved.sum() == result.separated
    assert 0 < result.separated <= 4 * np.sum(gap < 0.7 * d_hex)
    # a bound of 0.6 moves fewer
    lower = surfwbn.sample(
        unit_square(), n, seed=2, max_iter=4, config=SamplerConfig(min_distance=0.6, separate_last=0)
    )
    assert lower.separated < result.separated


def test_no_separation_for_adaptive_densities():
    # a global bound does not fit a density that varies: those runs stay as they are
    result = surfwbn.sample(unit_square(), 300, seed=0, max_iter=4, density=lambda x: 1 + 8 * x[:, 0])
    assert result.separated == 0
    assert spacing_stats(result.points, 1.0).delta_min < 0.7


@pytest.mark.parametrize("bound", [0, 1, -0.5, 1.5])
def test_bad_bounds(bound):
    with pytest.raises(ValueError, match="min_distance"):
        SamplerConfig(min_distance=bound)


def test_pairs_across_a_thin_gap_stay_when_asked_and_part_otherwise():
    # a slab 0.02 thick: a point on the top face and one under it on the bottom face are
    # 0.02 apart through the gap, far apart along the surface
    slab = trimesh.creation.box((1.0, 1.0, 0.02)).subdivide().subdivide()
    surface = make_surface(slab.vertices, slab.faces)
    projector = build_projector(surface, refine(surface, 0.05))
    points = np.array([[0.1, 0.1, 0.01], [0.1, 0.1, -0.01], [-0.2, 0.0, 0.01], [-0.18, 0.0, 0.01]])
    normals = np.array([[0, 0, 1.0], [0, 0, -1.0], [0, 0, 1.0], [0, 0, 1.0]])
    faces = project(projector, points).face_index
    radii = np.full(4, 0.05)

    def across(points, normals, pairs):
        return np.einsum("ij,ij->i", normals[pairs[:, 0]], normals[pairs[:, 1]]) < 0

    kept = separate(projector, points, normals, faces, radii, apart=across)
    np.testing.assert_array_equal(kept.points[:2], points[:2])
    assert np.linalg.norm(kept.points[2] - kept.points[3]) >= 0.1
    pushed = separate(projector, points, normals, faces, radii)
    assert np.linalg.norm(pushed.points[0] - pushed.points[1]) >= 0.1


def test_samples_on_a_line_slide_along_it_and_stay_on_it():
    from surfwbn.mesh.features import sharp_lines

    box = trimesh.creation.box([1.0, 1.3, 0.8]).subdivide().subdivide()
    surface = make_surface(box.vertices, box.faces)
    lines = sharp_lines(surface, angle=60, spacing=0.05)
    projector = build_projector(surface, refine(surface, 0.05))
    # the branch along z at x = 0.5, y = 0.65
    branch = lines.branch[np.argmin(np.linalg.norm(lines.midpoints - [0.5, 0.65, 0.0], axis=1))]
    # two coincident samples and a third close by on the line, a free sample beside it
    # on the face x = 0.5, and a lone free one
    points = np.array(
        [[0.5, 0.65, 0.0], [0.5, 0.65, 0.0], [0.5, 0.65, 0.02], [0.5, 0.63, 0.1], [0.5, 0.0, 0.0]]
    )
    landed = project(projector, points)
    on_line = np.array([branch, branch, branch, -1, -1])
    radii = np.full(5, 0.025)
    done = separate(
        projector, points, landed.normals, landed.face_index, radii, lines=lines, line_branch=on_line
    )
    # the line samples are still exactly on the edge, and no pair is closer than 0.05
    np.testing.assert_allclose(done.points[:3, :2], np.tile([0.5, 0.65], (3, 1)), atol=1e-12)
    gaps = np.linalg.norm(done.points[:, None] - done.points, axis=2)[np.triu_indices(5, 1)]
    assert gaps.min() >= 0.05 and done.overlapping_after == 0
    # the free sample beside the line moved off it across the face (the line samples
    # cannot move that way); the lone one stayed
    assert abs(done.points[3, 0] - 0.5) < 1e-9 and done.points[3, 1] < 0.63
    np.testing.assert_array_equal(done.points[4], points[4])
    with pytest.raises(ValueError, match="line_branch must hold one branch per point"):
        separate(projector, points, landed.normals, landed.face_index, radii, lines=lines, line_branch=[0])
