import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from surfwbn.pointcloud import find_holes, make_point_surface, mls_project, voronoi_pieces
from surfwbn.sampler import SamplerConfig, prepare, sample_surface
from surfwbn.transport.quadrature import surface_quadrature

from .conftest import dense_capacity, distance_to_mesh


def _sphere_points(n, seed, radius=1.0, dense_ratio=1.0):
    # points on a sphere, dense_ratio times denser on the half z > 0
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(4 * n, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    keep = (points[:, 2] > 0) | (rng.random(len(points)) < 1.0 / dense_ratio)
    return radius * points[keep][:n]


def _rotation(seed):
    return np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))[0]


@pytest.fixture(scope="module")
def sphere_cloud():
    return make_point_surface(_sphere_points(6000, 0, radius=2.0))


def test_plane_points_project_exactly():
    rng = np.random.default_rng(1)
    rotation, shift = _rotation(2), np.array([3.0, -1.0, 2.0])
    flat = np.column_stack([rng.uniform(size=(3000, 2)), np.zeros(3000)])
    cloud = make_point_surface(flat @ rotation.T + shift, np.tile(rotation[:, 2], (3000, 1)))
    queries = np.column_stack([rng.uniform(0.2, 0.8, size=(200, 2)), rng.normal(scale=0.05, size=200)])
    projected = mls_project(cloud, queries @ rotation.T + shift)
    height = (projected.points - shift) @ rotation[:, 2]
    assert np.abs(height).max() < 1e-12
    # straight down: the in-plane coordinates do not move
    in_plane = (projected.points - shift) @ rotation[:, :2]
    np.testing.assert_allclose(in_plane, queries[:, :2], atol=1e-12)
    np.testing.assert_allclose(np.abs(projected.normals @ rotation[:, 2]), 1.0, atol=1e-12)


def test_a_plane_fitted_with_a_vanishing_curvature_still_projects_onto_it():
    # normals tilted by 1e-160 radians: the fit's curvature u4 is about 1e-161, whose
    # sphere centre squared overflows; the plane it stands for must still take the points
    rng = np.random.default_rng(2)
    flat = np.column_stack([rng.uniform(size=(2000, 2)), np.zeros(2000)])
    normals = np.tile([0, 0, 1.0], (2000, 1))
    normals[::2, 0] = 1e-160
    cloud = make_point_surface(flat, normals)
    queries = np.column_stack([rng.uniform(0.3, 0.7, size=(50, 2)), np.full(50, 0.02)])
    with np.errstate(over="raise"):
        projected = mls_project(cloud, queries)
    assert np.abs(projected.points[:, 2]).max() < 1e-12


def test_points_near_a_sphere_cloud_project_onto_the_sphere(sphere_cloud):
    # normals estimated by open3d (none given); queries up to 5 % of the radius off
    assert sphere_cloud.normals_estimated
    rng = np.random.default_rng(3)
    base = _sphere_points(500, 4, radius=2.0)
    queries = base * (1 + rng.uniform(-0.05, 0.05, size=(500, 1)))
    projected = mls_project(sphere_cloud, queries)
    assert np.abs(np.linalg.norm(projected.points, axis=1) - 2.0).max() < 1e-3 * 2.0
    outward = np.einsum("ij,ij->i", projected.normals, projected.points / 2.0)
    assert outward.min() > 0.999


def test_area_elements_follow_the_geometry_not_the_density():
    cloud = make_point_surface(_sphere_points(8000, 5, dense_ratio=10.0))
    upper = cloud.points[:, 2] > 0
    assert upper.sum() > 5 * (~upper).sum()  # about ten times denser above
    assert cloud.area == pytest.approx(4 * np.pi, rel=0.02)
    # the sparse half has only about 700 points, 0.09 radii apart
    assert cloud.area_elements[upper].sum() == pytest.approx(2 * np.pi, rel=0.05)
    assert cloud.area_elements[~upper].sum() == pytest.approx(2 * np.pi, rel=0.05)


def test_cells_of_a_sparse_curved_cloud_keep_the_chord_lengths():
    # 1000 points on the unit sphere, 0.1 radii apart (no noise): neighbours projected
    # straight onto the tangent plane come 0.5 % short in area; at their chord lengths,
    # 0.1 % or better. make_point_surface reads this sparse sphere's curvature as noise
    # (noise_ratio 0.45) and lengthens less, so the cells are built here as for a clean scan
    points = _sphere_points(1000, 3)
    pieces = voronoi_pieces(points, points, cKDTree(points))
    assert pieces.areas.sum() == pytest.approx(4 * np.pi, rel=1e-3)


def test_cells_stop_at_a_hole_wider_than_the_spacing():
    # a unit square with a hole of radius 0.1, about 5.5 spacings of its 3000 points: the
    # points across the hole do not bound the cells of its rim, which end near the rim
    rng = np.random.default_rng(4)
    flat = rng.uniform(size=(12000, 2))
    flat = flat[np.linalg.norm(flat - 0.5, axis=1) >= 0.1][:3000]
    cloud = make_point_surface(np.column_stack([flat, np.zeros(3000)]), np.tile([0, 0, 1.0], (3000, 1)))
    assert cloud.area == pytest.approx(1 - np.pi * 0.1**2, rel=0.06)
    rim = np.linalg.norm(cloud.points[:, :2] - 0.5, axis=1) < 0.13
    assert cloud.area_elements[rim].sum() < 1.35 * np.pi * (0.13**2 - 0.1**2)


def _holed_square(n, hole_spacings, seed):
    # n uniform points on the unit square around a hole of hole_spacings mean spacings
    # (1 / sqrt(n)) at its middle, with its normals
    rng = np.random.default_rng(seed)
    radius = hole_spacings / np.sqrt(n)
    flat = rng.uniform(size=(4 * n, 2))
    flat = flat[np.linalg.norm(flat - 0.5, axis=1) >= radius][:n]
    return np.column_stack([flat, np.zeros(n)]), np.tile([0, 0, 1.0], (n, 1)), radius


def test_a_random_square_has_its_area_with_its_border_cells_ending_near_the_border():
    # a random scan leaves its border between its last points and a spacing beyond: cells
    # that end half a spacing past the border points gave 1.019 of the area
    rng = np.random.default_rng(0)
    for _ in range(3):
        flat = np.column_stack([rng.uniform(size=(3000, 2)), np.zeros(3000)])
        cloud = make_point_surface(flat, np.tile([0, 0, 1.0], (3000, 1)))
        assert cloud.area == pytest.approx(1.0, abs=0.01)


def test_a_hole_four_spacings_wide_is_found_and_left_out_of_the_cells():
    # a hole of radius 4 spacings: the rim's own empty disks are as wide as a random gap's
    # at few of its points, so no single point tells it; its disks together do
    points, normals, radius = _holed_square(3000, 4.0, seed=1)
    cloud = make_point_surface(points, normals)
    holes = cloud.holes
    centre_distance = np.linalg.norm(holes.centres[:, :2] - 0.5, axis=1)
    in_hole = centre_distance < radius
    # the hole's disks, and the square's border (its disks reach out of the square); no
    # disk inside the square elsewhere
    spacing = 1 / np.sqrt(3000)
    plane = holes.centres[:, :2]
    near_edge = (plane.min(axis=1) < 1.5 * spacing) | (plane.max(axis=1) > 1 - 1.5 * spacing)
    assert in_hole.sum() >= 5 and (in_hole | near_edge).all()
    assert np.abs(holes.normals[:, 2]).min() > 0.999

    def covered(pieces):
        inside = np.linalg.norm(pieces.centroids[:, :2] - 0.5, axis=1) < radius
        return pieces.areas[inside].sum() / (np.pi * radius**2)

    without = covered(voronoi_pieces(cloud.points, cloud.normals, cloud.tree, 32))
    with_holes = covered(voronoi_pieces(cloud.points, cloud.normals, cloud.tree, 32, holes=holes))
    # the rim's cells end a quarter of a spacing short of the disks, which touch the rim
    assert with_holes < 0.1 and with_holes < 0.5 * without, (with_holes, without)
    assert cloud.area == pytest.approx(1 - np.pi * radius**2, abs=0.01)


def test_a_closed_cloud_ten_times_denser_on_one_half_has_no_holes():
    # the density step leaves wide empty disks beside the dense points, bounded by the
    # sparse ones at their own spacing: no hole
    for seed in range(3):
        points = _sphere_points(20000, seed, dense_ratio=10.0)
        holes = find_holes(points, points, cKDTree(points))
        assert holes.size == 0 and holes.holes == 0


def test_holes_are_found_alike_under_rotation_and_scaling():
    points, normals, radius = _holed_square(3000, 4.0, seed=2)
    holes = find_holes(points, normals, cKDTree(points))
    # scaled and moved: the same disks, scaled
    moved_points = 3.0 * points + 1.0
    moved = find_holes(moved_points, normals, cKDTree(moved_points))
    assert moved.size == holes.size and moved.holes == holes.holes
    np.testing.assert_allclose(moved.centres, 3.0 * holes.centres + 1.0, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(moved.radii, 3.0 * holes.radii, rtol=1e-9)
    # rotated: the same regions, up to the wedges' directions, which follow the frames
    rotation = _rotation(5)
    turned = find_holes(points @ rotation.T, normals @ rotation.T, cKDTree(points @ rotation.T))
    assert turned.holes == holes.holes

    def in_hole(found, to_plane):
        return int((np.linalg.norm((found.centres @ to_plane)[:, :2] - 0.5, axis=1) < radius).sum())

    assert in_hole(turned, rotation) == pytest.approx(in_hole(holes, np.eye(3)), rel=0.25)


def test_area_is_invariant_under_rotation_and_scales_with_the_square():
    points = _sphere_points(3000, 6)
    cloud = make_point_surface(points, points)
    moved = make_point_surface(3.0 * points @ _rotation(7).T + 5.0, points @ _rotation(7).T)
    # up to the wedges' discretisation, whose directions follow the coordinate axes
    assert moved.area == pytest.approx(9.0 * cloud.area, rel=1e-3)


def test_quadrature_of_an_uneven_cloud_is_even_and_sums_to_one():
    cloud = make_point_surface(_sphere_points(8000, 8, dense_ratio=10.0))
    quadrature = surface_quadrature(cloud, 2000)
    assert abs(quadrature.masses.sum() - 1) < 1e-12 and abs(quadrature.size - 2000) < 200
    # on the sphere, a mass per half that follows the area (not the point count)
    upper = quadrature.points[:, 2] > 0
    assert quadrature.masses[upper].sum() == pytest.approx(0.5, abs=0.02)
    assert np.abs(np.linalg.norm(quadrature.points, axis=1) - 1).max() < 5e-3

    def spacing_cv(points):
        distance, _ = cKDTree(points).query(points, k=2)
        return distance[:, 1].std() / distance[:, 1].mean()

    # the raw scan's nearest-neighbour distances vary widely, the quadrature's little
    assert spacing_cv(cloud.points) > 0.5
    assert spacing_cv(quadrature.points) < 0.2


def test_outliers_are_dropped_and_surface_points_kept():
    rng = np.random.default_rng(9)
    surface = _sphere_points(4000, 10)
    far = rng.uniform(-3, 3, size=(200, 3))
    far = far[np.abs(np.linalg.norm(far, axis=1) - 1) > 0.5][:40]
    cloud = make_point_surface(np.vstack([surface, far]))
    assert cloud.outliers_removed == len(far)
    assert np.abs(np.linalg.norm(cloud.points, axis=1) - 1).max() < 1e-12


def test_noisy_scans_get_wider_neighbourhoods():
    rng = np.random.default_rng(11)
    clean = _sphere_points(5000, 12)
    noisy = clean + rng.normal(scale=0.02, size=clean.shape)
    quiet, loud = make_point_surface(clean, clean), make_point_surface(noisy, clean)
    assert quiet.noise_ratio < 0.2 < 0.6 < loud.noise_ratio
    assert quiet.neighbours == 16 and loud.neighbours == 128


def test_duplicates_are_merged():
    points = _sphere_points(500, 13)
    cloud = make_point_surface(np.vstack([points, points[:100]]))
    assert cloud.size == 500 and cloud.duplicates_removed == 100


@pytest.mark.parametrize(
    ("points", "normals", "message"),
    [
        (np.zeros((0, 3)), None, "has no points"),
        (np.array([[0.0, 0, np.nan]] * 3 + [[1.0, 2, 3]] * 20), None, "NaN or infinite"),
        (np.outer(np.arange(50.0), [1, 2, 3]), None, "all 50 distinct points are collinear"),
        (np.tile([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]], (10, 1)), None, r"3 distinct points \(27 duplicates"),
        (np.random.default_rng(0).normal(size=(50, 3)), np.zeros((50, 3)), "50 normals are zero"),
        (np.random.default_rng(0).normal(size=(50, 3)), np.ones((49, 3)), "normals must have shape"),
    ],
)
def test_bad_clouds_raise_one_line(points, normals, message):
    with pytest.raises(ValueError, match=message):
        make_point_surface(points, normals)


def _scan_of(kind, surface, n=12000):
    # the patterns users bring: a density step drawn by area or as a random subsample, a
    # smooth gradient, a noisy step with outliers, registered overlapping range scans
    from data_gen.range_scans import make_range_scan
    from data_gen.scans import make_scan

    v, f = surface.vertices, surface.faces
    if kind == "range":
        return make_range_scan(v, f, views=8, pitch=0.015, misregistration=0.001, seed=2)
    options = {"noisy": dict(noise=0.002, outliers=0.01)}.get(kind, dict(density=kind))
    return make_scan(v, f, n, density_ratio=10.0, seed=2, **options)


def _halves(cloud, surface, dense):
    # the area of the cells' pieces on each half, by the face of the nearest piece of a fine
    # exact partition of the mesh, over that half's true area: where the area lies, whichever
    # point carries it (a dense point's cell at the step reaches into the sparse half)
    from surfwbn.mesh.surface import refine

    pieces = voronoi_pieces(
        cloud.points, cloud.normals, cloud.tree, noise=cloud.noise_ratio, holes=cloud.holes
    )
    fine = refine(surface, np.sqrt(surface.area / 200000))
    on_dense = dense[fine.parent_face[cKDTree(fine.centroids).query(pieces.centroids)[1]]]
    truth = surface.face_areas[dense].sum()
    return pieces.areas[on_dense].sum() / truth, pieces.areas[~on_dense].sum() / (surface.area - truth)


@pytest.fixture(scope="module")
def small_sphere():
    from data_gen.meshes import sphere
    from surfwbn.mesh.surface import make_surface

    return make_surface(*sphere(1.0, 4))


@pytest.mark.parametrize(
    ("mesh", "kind"),
    [
        pytest.param("spot", "step", marks=pytest.mark.slow),  # the subsample's law
        ("spot", "subsample"),
        ("spot", "gradient"),
        ("spot", "noisy"),
        ("spot", "range"),
        ("sphere", "subsample"),
        ("sphere", "range"),
    ],
)
def test_uneven_and_range_scans_of_closed_meshes_have_no_holes_and_their_area(mesh, kind, spot, small_sphere):
    from data_gen.scans import dense_faces

    surface = spot if mesh == "spot" else small_sphere
    scan = _scan_of(kind, surface)
    cloud = make_point_surface(scan.points, scan.normals)
    assert cloud.holes.holes == 0 and cloud.holes.size == 0
    dense, sparse = _halves(cloud, surface, dense_faces(surface.vertices, surface.faces))
    assert dense == pytest.approx(1.0, abs=0.05) and sparse == pytest.approx(1.0, abs=0.05), (dense, sparse)


@pytest.mark.parametrize("seed", [1, 2])
def test_a_hole_four_spacings_wide_in_the_sparse_half_of_a_step_is_found(small_sphere, seed):
    # ten times sparser on one half, the points a random subsample; a hole of four of the
    # sparse half's spacings, as far from the dense half as it gets
    from data_gen.scans import dense_faces, make_scan

    surface = small_sphere
    scan = make_scan(surface.vertices, surface.faces, 20000, density_ratio=10, density="subsample", seed=seed)
    sparse = ~dense_faces(surface.vertices, surface.faces)[scan.face_index]
    spacing = np.sqrt(0.5 * surface.area / sparse.sum())
    centre = scan.points[sparse][np.argmax(cKDTree(scan.points[~sparse]).query(scan.points[sparse])[0])]
    keep = np.linalg.norm(scan.points - centre, axis=1) > 4 * spacing
    points, normals = scan.points[keep], scan.normals[keep]
    holes = find_holes(points, normals, cKDTree(points))
    assert holes.holes == 1
    assert (np.linalg.norm(holes.centres - centre, axis=1) < 4 * spacing).all()


def test_range_scans_that_miss_parts_have_holes_there_and_only_there(small_sphere):
    # three views keeping returns up to 60 degrees from head-on leave parts of a sphere
    # unseen; their rows are stretched up to twice the pitch where the sphere slants
    from data_gen.range_scans import _view_directions, make_range_scan

    scan = make_range_scan(
        small_sphere.vertices, small_sphere.faces, views=3, pitch=0.008, max_angle=60, seed=0
    )
    cloud = make_point_surface(scan.points, scan.normals)
    assert cloud.holes.holes >= 1
    # every disk outside what the views saw: beyond 60 degrees from each view's head-on point
    centre = cloud.holes.centres / np.linalg.norm(cloud.holes.centres, axis=1, keepdims=True)
    seen_at = np.degrees(np.arccos(np.clip(centre @ -_view_directions(3).T, -1, 1))).min(axis=1)
    assert seen_at.min() > 60


def _cylinder(grid):
    rng = np.random.default_rng(3)
    if grid:
        a, h = np.meshgrid(np.linspace(0, 2 * np.pi, 120, endpoint=False), np.linspace(0, 2, 40))
        a, h = a.ravel(), h.ravel()
    else:
        a, h = rng.uniform(0, 2 * np.pi, 5000), rng.uniform(0, 2, 5000)
    points = np.column_stack([np.cos(a), np.sin(a), h])
    return points, np.column_stack([points[:, :2], np.zeros(len(points))])


def _plane(grid):
    rng = np.random.default_rng(4)
    if grid:
        flat = np.stack(np.meshgrid(np.arange(60.0), np.arange(60.0)), -1).reshape(-1, 2) / 60
    else:
        flat = rng.uniform(size=(4000, 2))
    rotation = _rotation(8)
    points = np.column_stack([flat, np.zeros(len(flat))]) @ rotation.T
    return points, np.tile(rotation[:, 2], (len(points), 1))


@pytest.mark.parametrize(
    "shape", ["random plane", "grid plane", "random cylinder", "grid cylinder", "cospherical grid"]
)
def test_normals_of_degenerate_clouds_are_estimated_and_consistent(shape):
    # co-planar and co-circular points fail open3d's triangulation-based orientation
    # (a Qhull precision error); the spanning tree over the k-NN graph still orients them
    if shape.endswith("plane"):
        points, truth = _plane(shape.startswith("grid"))
    elif shape.endswith("cylinder"):
        points, truth = _cylinder(shape.startswith("grid"))
    else:
        theta, phi = np.meshgrid(
            np.linspace(0.2, np.pi - 0.2, 40), np.linspace(0, 2 * np.pi, 80, endpoint=False)
        )
        points = np.column_stack(
            [
                np.sin(theta.ravel()) * np.cos(phi.ravel()),
                np.sin(theta.ravel()) * np.sin(phi.ravel()),
                np.cos(theta.ravel()),
            ]
        )
        truth = points
    cloud = make_point_surface(points)
    agreement = np.einsum("ij,ij->i", cloud.normals, truth[cloud.source_index])
    if shape.endswith("plane"):
        agreement *= np.sign(agreement[0])  # a plane has no outside
    assert agreement.min() > 0.99


@pytest.mark.parametrize("grid", [False, True])
def test_orient_normals_undoes_random_flips(grid):
    from surfwbn.pointcloud import orient_normals

    points, truth = _cylinder(grid)
    flips = np.where(np.random.default_rng(5).random(len(points)) < 0.5, -1.0, 1.0)[:, None]
    oriented = orient_normals(points, flips * truth)
    np.testing.assert_allclose(np.einsum("ij,ij->i", oriented, truth), 1.0, atol=1e-12)
    # two separate parts: each oriented on its own
    two = np.vstack([points, points + [5.0, 0, 0]])
    normals = orient_normals(two, np.vstack([flips * truth, -flips * truth]))
    np.testing.assert_allclose(np.einsum("ij,ij->i", normals, np.vstack([truth, truth])), 1.0, atol=1e-12)


def test_a_failing_open3d_orientation_falls_back_to_the_spanning_tree(monkeypatch):
    import open3d as o3d

    def fail(self, k):
        raise RuntimeError("QH6239 Qhull precision error: initial Delaunay input sites are cocircular")

    monkeypatch.setattr(o3d.geometry.PointCloud, "orient_normals_consistent_tangent_plane", fail)
    points = _sphere_points(3000, 15)
    cloud = make_point_surface(points)
    assert np.einsum("ij,ij->i", cloud.normals, cloud.points).min() > 0.99


def test_no_normals_without_open3d(monkeypatch):
    monkeypatch.setitem(sys.modules, "open3d", None)
    with pytest.raises(ValueError, match="no normals and open3d.*is not installed"):
        make_point_surface(_sphere_points(200, 14))


def test_sampling_a_cloud_gives_new_points_on_its_surface(sphere_cloud):
    result = sample_surface(sphere_cloud, 300, SamplerConfig(max_iter=15), seed=1)
    assert result.points.shape == (300, 3) and np.all(result.face_index == -1)
    assert np.abs(np.linalg.norm(result.points, axis=1) - 2.0).max() < 1e-3 * 2.0
    # not a subset of the input: every sample lies between the cloud's points
    gap, _ = sphere_cloud.tree.query(result.points)
    assert gap.min() > 1e-9
    np.testing.assert_allclose(np.linalg.norm(result.normals, axis=1), 1.0, atol=1e-12)
    assert np.einsum("ij,ij->i", result.normals, result.points / 2.0).min() > 0.999
    again = sample_surface(sphere_cloud, 300, SamplerConfig(max_iter=15), seed=1)
    np.testing.assert_array_equal(again.points, result.points)


def test_cloud_sampling_refuses_too_few_points_and_closest_projection(sphere_cloud):
    with pytest.raises(ValueError, match=r"6000 points, fewer than 4 N = 6004"):
        prepare(sphere_cloud, 1501)
    with pytest.raises(ValueError, match="closest-point projection needs a mesh"):
        prepare(sphere_cloud, 100, SamplerConfig(projection="closest"))
    with pytest.raises(ValueError, match="projection must be"):
        SamplerConfig(projection="nearest")


def test_mls_projection_on_a_mesh(spot):
    config = SamplerConfig(projection="mls", max_iter=10)
    result = sample_surface(spot, 500, config, seed=0)
    spacing = np.sqrt(spot.area / 500)
    assert result.points.shape == (500, 3)
    assert distance_to_mesh(spot, result.points).max() < 0.05 * spacing
    assert np.all((result.face_index >= 0) & (result.face_index < len(spot.faces)))


def _bunny_scan(bunny, n, **options):
    from data_gen.scans import make_scan

    return make_scan(bunny.vertices, bunny.faces, n, seed=1, **options)


@pytest.fixture(scope="module")
def uneven_bunny_runs(bunny):
    # a cloud of the bunny ten times denser on one half, and the mesh, at the same n
    n = 2000
    scan = _bunny_scan(bunny, 40000, density_ratio=10.0)
    cloud = sample_surface(make_point_surface(scan.points), n, seed=0)
    mesh = sample_surface(bunny, n, seed=0)
    return n, cloud.points, mesh.points


def _away_from_border(surface, points, distance):
    # points farther than ``distance`` from the mesh's boundary edges
    import trimesh

    mesh = trimesh.Trimesh(surface.vertices, surface.faces, process=False)
    edges, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    ends = mesh.vertices[edges[counts == 1]]
    along = np.linspace(0, 1, 10)[:, None, None]
    border = (ends[None, :, 0] * (1 - along) + ends[None, :, 1] * along).reshape(-1, 3)
    return cKDTree(border).query(points)[0] > distance


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_the_bunny_s_wide_base_holes_are_found_on_its_uneven_scan_and_nothing_else(bunny, seed):
    # 40,000 points, ten times sparser on the half its base holes lie on, normals estimated:
    # the two widest (about three scan spacings in radius) are found, and every disk lies at
    # a real hole
    from data_gen.scans import make_scan

    scan = make_scan(bunny.vertices, bunny.faces, 40000, seed=seed, density_ratio=10.0)
    cloud = make_point_surface(scan.points)
    assert cloud.holes.holes >= 2
    sparse_spacing = np.sqrt(bunny.area / len(scan.points) * 5.5)
    # each disk within its radius and a few spacings of the mesh's border
    assert not _away_from_border(bunny, cloud.holes.centres, cloud.holes.radii + 3 * sparse_spacing).any()


@pytest.mark.slow
def test_uneven_bunny_cloud_samples_like_the_mesh_away_from_its_holes(bunny, uneven_bunny_runs):
    from surfwbn.analysis import hex_spacing
    from surfwbn.mesh.surface import refine

    n, cloud_points, mesh_points = uneven_bunny_runs
    d_hex = hex_spacing(bunny.area, n)
    assert distance_to_mesh(bunny, cloud_points).mean() < 0.05 * d_hex
    pieces = refine(bunny, np.sqrt(bunny.area / (150 * n)))

    def interior_cv(points):
        _, owner = cKDTree(points).query(pieces.centroids)
        captured = np.bincount(owner, weights=pieces.areas, minlength=n)
        keep = _away_from_border(bunny, points, 1.5 * d_hex)
        return captured[keep].std() / captured[keep].mean()

    # tangent-plane cells from neighbours at their projected distances: 0.063 against 0.042
    assert interior_cv(cloud_points) < interior_cv(mesh_points) + 0.015


@pytest.mark.slow
@pytest.mark.xfail(
    reason="the bunny's five holes lie on the scan's sparse half: the two widest (about 3 scan "
    "spacings in radius) are found and left out, the three narrower (1-1.5 spacings across in "
    "places) leave empty disks no wider than the random scan's own gaps, so cells cover them "
    "and samples sit there (capacity cv 0.085 against 0.041)",
    strict=True,
)
def test_uneven_bunny_cloud_samples_like_the_mesh(bunny, uneven_bunny_runs):
    n, cloud_points, mesh_points = uneven_bunny_runs
    assert dense_capacity(cloud_points, bunny).cv < dense_capacity(mesh_points, bunny).cv + 0.03


@pytest.mark.slow
def test_a_denser_uneven_bunny_cloud_samples_like_the_mesh(bunny, uneven_bunny_runs):
    # four times the points: the sparse half's spacing halves, its holes' rims are resolved;
    # the mean over three scans (0.070, 0.065, 0.065 against mesh mode's 0.041)
    from data_gen.scans import make_scan

    n, _, mesh_points = uneven_bunny_runs
    cvs = []
    for seed in (1, 2, 3):
        scan = make_scan(bunny.vertices, bunny.faces, 160000, seed=seed, density_ratio=10.0)
        cloud = make_point_surface(scan.points)
        assert cloud.holes.holes >= 2
        cvs.append(dense_capacity(sample_surface(cloud, n, seed=0).points, bunny).cv)
    assert np.mean(cvs) < dense_capacity(mesh_points, bunny).cv + 0.03, cvs


@pytest.mark.slow
def test_uneven_spot_cloud_samples_like_the_mesh(spot):
    from surfwbn.analysis import hex_spacing

    n = 2000
    scan = _bunny_scan(spot, 40000, density_ratio=10.0)
    cloud = make_point_surface(scan.points)
    result = sample_surface(cloud, n, seed=0)
    mesh_result = sample_surface(spot, n, seed=0)
    assert distance_to_mesh(spot, result.points).mean() < 0.05 * hex_spacing(spot.area, n)
    cloud_cv = dense_capacity(result.points, spot).cv
    mesh_cv = dense_capacity(mesh_result.points, spot).cv
    assert cloud_cv < mesh_cv + 0.03, (cloud_cv, mesh_cv)


@pytest.mark.slow
def test_noisy_bunny_samples_lie_on_the_smooth_surface(bunny):
    diagonal = float(np.linalg.norm(np.ptp(bunny.vertices, axis=0)))
    scan = _bunny_scan(bunny, 40000, noise=0.005)
    noise = distance_to_mesh(bunny, scan.points).mean()
    assert noise == pytest.approx(0.005 * diagonal * np.sqrt(2 / np.pi), rel=0.1)
    cloud = make_point_surface(scan.points)
    result = sample_surface(cloud, 2000, seed=0)
    assert distance_to_mesh(bunny, result.points).mean() <= noise / 3
