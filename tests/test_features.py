import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

import surfwbn
from surfwbn.analysis import spacing_stats
from surfwbn.mesh.features import branch_counts, project_onto_lines, sharp_lines
from surfwbn.mesh.surface import make_surface
from surfwbn.sampler import SamplerConfig, prepare

from .conftest import dense_capacity, distance_to_mesh

EXTENTS = np.array([1.0, 1.3, 0.8])


@pytest.fixture(scope="module")
def box():
    # a box of 12 edges (lengths 1, 1.3, 0.8, four each) and 8 corners, each face split
    # into 32 triangles: the diagonals inside the faces are flat, not features
    mesh = trimesh.creation.box(EXTENTS).subdivide().subdivide()
    return make_surface(mesh.vertices, mesh.faces)


def _box_edges():
    # the 12 edges of the box as (start, end) pairs
    half = EXTENTS / 2
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    edges = [(a, b) for i, a in enumerate(corners) for b in corners[i + 1 :] if np.sum(a != b) == 1]
    return corners, np.array(edges)


def _distance_to_box_edges(points):
    _, edges = _box_edges()
    a, b = edges[:, 0], edges[:, 1]
    direction = b - a
    t = np.einsum("nej,ej->ne", points[:, None] - a, direction) / np.einsum("ej,ej->e", direction, direction)
    closest = a + np.clip(t, 0, 1)[..., None] * direction
    return np.linalg.norm(points[:, None] - closest, axis=2).min(axis=1)


def test_box_edges_and_corners_are_found(box):
    spacing = 0.05
    lines = sharp_lines(box, angle=60, spacing=spacing)
    corners, _ = _box_edges()
    # the eight corners, once each
    assert len(lines.corners) == 8
    np.testing.assert_allclose(np.sort(lines.corners, axis=0), np.sort(corners, axis=0))
    # 12 branches, corner to corner, none closed; their lengths are the box's
    assert lines.n_branches == 12 and not lines.branch_closed.any()
    np.testing.assert_allclose(np.sort(lines.branch_lengths), np.sort(np.repeat(EXTENTS, 4)))
    # every piece lies on a box edge, is at most a quarter spacing long, and keeps 0.8
    # spacings from the corners
    assert _distance_to_box_edges(lines.starts).max() < 1e-12
    assert _distance_to_box_edges(lines.ends).max() < 1e-12
    assert lines.lengths.max() <= 0.25 * spacing + 1e-12
    gap = np.linalg.norm(lines.midpoints[:, None] - corners, axis=2).min(axis=1)
    assert gap.min() >= 0.8 * spacing
    # the pieces cover the edges but for the corners' stretches
    np.testing.assert_allclose(
        lines.total_length, 4 * EXTENTS.sum() - 24 * 0.8 * spacing, atol=12 * 0.25 * spacing
    )
    # normals: the mean of two faces' normals, at 45 degrees to both
    assert np.allclose(np.abs(lines.normals), np.sqrt(0.5) * (np.abs(lines.normals) > 0.1))
    # branch_counts: round(L / spacing) - 1 between two corners
    np.testing.assert_array_equal(
        branch_counts(lines, spacing), np.rint(lines.branch_lengths / spacing).astype(int) - 1
    )


def test_short_branches_and_smooth_meshes_have_no_lines(box):
    # box edges of 0.8-1.3 are shorter than six spacings of 0.3: no features
    assert sharp_lines(box, angle=60, spacing=0.3) is None
    # an icosphere's dihedral angles are all below 20 degrees
    sphere = trimesh.creation.icosphere(subdivisions=3)
    assert sharp_lines(make_surface(sphere.vertices, sphere.faces), angle=60, spacing=0.01) is None
    # a gentler threshold than the box's 90 degrees still finds them, a steeper one not
    assert sharp_lines(box, angle=89, spacing=0.05) is not None
    assert sharp_lines(box, angle=91, spacing=0.05) is None
    with pytest.raises(ValueError, match="feature angle"):
        sharp_lines(box, angle=0, spacing=0.05)


def test_projection_onto_lines_is_the_closest_point(box):
    lines = sharp_lines(box, angle=60, spacing=0.05)
    rng = np.random.default_rng(0)
    # points near the edge x = 0.5, y = 0.65 (along z), away from its corners
    z = rng.uniform(-0.3, 0.3, 200)
    points = np.column_stack([0.5 + rng.normal(0, 0.01, 200), 0.65 + rng.normal(0, 0.01, 200), z])
    projected = project_onto_lines(lines, points)
    np.testing.assert_allclose(projected.points[:, :2], np.tile([0.5, 0.65], (200, 1)), atol=1e-12)
    np.testing.assert_allclose(projected.points[:, 2], z, atol=1e-12)
    np.testing.assert_allclose(projected.distance, np.linalg.norm(points - projected.points, axis=1))
    # restricted to another branch, the same points land on that branch only
    other = lines.branch[np.argmin(np.linalg.norm(lines.midpoints - [0.0, 0.65, 0.4], axis=1))]
    onto_other = project_onto_lines(lines, points, np.full(200, other))
    pieces = lines.branch_pieces[other]
    ends = np.vstack([lines.starts[pieces], lines.ends[pieces]])
    assert np.all(np.abs(onto_other.points[:, 1] - 0.65) < 1e-12)
    assert np.all(np.abs(onto_other.points[:, 2] - 0.4) < 1e-12)
    assert onto_other.points[:, 0].min() >= ends[:, 0].min() - 1e-12


def test_samples_on_the_box_sit_on_its_edges_and_corners(box):
    n = 1500
    result = surfwbn.sample(box, n, seed=1)
    problem = prepare(box, n)
    assert result.points.shape == (n, 3)
    assert distance_to_mesh(box, result.points).max() < 1e-9
    held = result.on_features
    np.testing.assert_array_equal(held, problem.held)
    # each branch holds its count, each corner one sample, all exactly on the edges
    spacing = np.sqrt(2 * box.area / (np.sqrt(3) * n))
    expected = branch_counts(problem.lines, spacing).sum() + 8
    assert held.sum() == expected == result.settings()["feature_samples"]
    assert _distance_to_box_edges(result.points[held]).max() < 1e-12
    corners, _ = _box_edges()
    np.testing.assert_allclose(np.sort(result.points[problem.at_corners], axis=0), np.sort(corners, axis=0))
    # the free samples keep the separation's bound from the held rows (exact, not tuned) and
    # stay off the edges: over seeds 0-5 the closest came 0.29 spacings from an edge, next to
    # a corner, where the corner's sample holds 0.8 spacings of line on its own
    free = result.points[~held]
    nearest_held, _ = cKDTree(result.points[held]).query(free)
    assert nearest_held.min() >= SamplerConfig().min_distance * spacing * (1 - 1e-3)
    assert _distance_to_box_edges(free).min() > 0.2 * spacing
    np.testing.assert_allclose(np.linalg.norm(result.normals, axis=1), 1.0)
    # across the edges, neighbours keep their distance: more even than without lines (seeds
    # 0-5 at n = 1500: delta_avg higher by 0.010-0.018, p01 by 0.003-0.064, capacity cv
    # 0.041-0.053 with lines and 0.043-0.045 without)
    plain = surfwbn.sample(box, n, seed=1, config=SamplerConfig(feature_angle=None))
    assert not plain.on_features.any()
    with_lines, without = spacing_stats(result.points, box.area), spacing_stats(plain.points, box.area)
    assert with_lines.delta_avg > without.delta_avg + 0.005
    assert with_lines.delta_min >= 0.6 and with_lines.p01 > without.p01
    assert dense_capacity(result.points, box).cv <= 0.06


def test_lines_only_for_one_uniform_class(box):
    assert prepare(box, 600).lines is not None
    assert prepare(box, 600, SamplerConfig(feature_angle=None)).lines is None
    assert prepare(box, [300, 300]).lines is None
    assert prepare(box, 600, density=lambda x: 1.0 + x[:, 0] ** 2).lines is None
    assert prepare(box, 600, SamplerConfig(metric="geodesic")).lines is None
    for angle in (0, 180, -5):
        with pytest.raises(ValueError, match="feature_angle"):
            SamplerConfig(feature_angle=angle)


def test_quadrature_beside_the_lines_is_within_the_cost_radius_of_the_box_edges(box):
    # the quadrature points whose pairs take the sharp crease's correction: those within a
    # cost's cut-off radius of the lines, which here are the box's edges
    problem = prepare(box, 600)
    reach = max(measure.radius for measure in problem.measures)
    distance = _distance_to_box_edges(problem.quadrature.points)
    assert problem.beside_lines.shape == (problem.quadrature.size,)
    assert 0.1 < problem.beside_lines.mean() < 0.9
    np.testing.assert_array_equal(problem.beside_lines, distance <= reach)
    assert prepare(box, 600, SamplerConfig(feature_angle=None)).beside_lines is None


def test_command_line_reports_the_feature_samples(tmp_path, box, capsys):
    from data_gen.meshes import write_mesh
    from surfwbn.cli import main

    mesh = tmp_path / "box.obj"
    write_mesh(mesh, box.vertices, box.faces)
    out = tmp_path / "box.npz"
    assert main(["sample", str(mesh), "-n", "600", "-o", str(out), "--max-iter", "4"]) == 0
    held = prepare(box, 600).held.sum()
    assert f"{held} on feature lines" in capsys.readouterr().out
    assert (
        main(["sample", str(mesh), "-n", "600", "-o", str(out), "--max-iter", "4", "--feature-angle", "0"])
        == 0
    )
    assert "on feature lines" not in capsys.readouterr().out


@pytest.fixture(scope="module")
def touching_boxes():
    # separate closed parts that touch, with short creases and a step whose two creases
    # run 0.005 apart (see data_gen.meshes.touching_boxes)
    from data_gen.meshes import touching_boxes

    return make_surface(*touching_boxes())


def _spacing(surface, n):
    return np.sqrt(2 * surface.area / (np.sqrt(3) * n))


def test_lines_side_by_side_share_one_row(touching_boxes):
    spacing = _spacing(touching_boxes, 1500)
    lines = sharp_lines(touching_boxes, angle=60, spacing=spacing)
    # no two branches within a spacing of each other
    pairs = cKDTree(lines.midpoints).query_pairs(spacing, output_type="ndarray")
    assert not np.any(lines.branch[pairs[:, 0]] != lines.branch[pairs[:, 1]])
    # the step's two creases (x = 0.8, z = 0.25 and 0.255) hold one row between them
    step = np.abs(lines.midpoints[:, 0] - 0.8) < 1e-9
    assert step.sum() > 0
    assert len(np.unique(np.round(lines.midpoints[step, 2], 9))) == 1
    # every branch holds at least three spacings of line, and its count of samples
    held = np.bincount(lines.branch, weights=lines.lengths)
    assert held.min() >= 3 * spacing
    assert np.all(branch_counts(lines, spacing) >= 1)
    # the short creases of the small cubes (0.08 and less) hold none
    x, y, z = lines.midpoints.T
    cubes = (y > 0.42 - 1e-9) & (x < 0.42 + 1e-9) & (z > 0.1 + 1e-9)
    assert not cubes.any()


def test_feature_samples_of_touching_parts_keep_apart(touching_boxes):
    # before lines shared rows and line samples could be pushed apart, this mesh gave
    # delta_min 0.31 and 11 pairs closer than 0.6 d_hex at n = 1500, seed 0 (measured
    # after: 0.62 and none)
    n = 1500
    result = surfwbn.sample(touching_boxes, n, seed=0)
    assert result.on_features.sum() > 100
    stats = spacing_stats(result.points, touching_boxes.area)
    assert stats.delta_min >= 0.6
    assert len(cKDTree(result.points).query_pairs(1e-9)) == 0
    # the samples held on lines stay on the mesh's edges
    assert distance_to_mesh(touching_boxes, result.points).max() < 1e-9
