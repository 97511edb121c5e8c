import numpy as np
import pytest

from data_gen.scans import main, make_scan, noise_level, read_scan, truth_path


def _run(tmp_path, name, *extra):
    from surfwbn.exchange import bundled_mesh_path

    out = tmp_path / name
    args = [str(bundled_mesh_path()), "-n", "20000", "-o", str(out), *extra]
    assert main(args) == 0
    return out


def test_same_seed_same_bytes_and_ground_truth_beside(tmp_path, capsys):
    options = [
        "--noise",
        "0.005",
        "--outliers",
        "0.01",
        "--density-ratio",
        "10",
        "--holes",
        "2",
        "--seed",
        "3",
    ]
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first = _run(tmp_path / "a", "scan.ply", *options)
    second = _run(tmp_path / "b", "scan.ply", *options)
    other = _run(tmp_path, "other.ply", *options[:-1], "4")
    assert first.read_bytes() == second.read_bytes()
    assert truth_path(first).read_bytes() == truth_path(second).read_bytes()
    assert truth_path(first).name == "scan_truth.ply"
    assert first.read_bytes() != other.read_bytes()
    points, outlier = read_scan(first)
    assert points.shape == (20000, 3) and outlier.sum() == 200
    assert "20000 points (200 outliers)" in capsys.readouterr().out


@pytest.mark.parametrize("noise", [0.005, 0.01])
def test_noise_measured_back_from_the_file(tmp_path, noise):
    scan = _run(tmp_path, "scan.ply", "--noise", str(noise), "--outliers", "0.02", "--seed", "1")
    assert noise_level(scan) == pytest.approx(noise, rel=0.05)


def test_density_ratio_and_holes(spot):
    uniform = make_scan(spot.vertices, spot.faces, 30000, seed=0)
    uneven = make_scan(spot.vertices, spot.faces, 30000, density_ratio=10, seed=0)
    holed = make_scan(spot.vertices, spot.faces, 30000, holes=3, hole_radius=0.1, seed=0)
    # the dense half: where the uneven scan puts many more points than the uniform one
    face_area = spot.face_areas
    centroid = spot.vertices[spot.faces].mean(axis=1)
    centre = (face_area / spot.area) @ centroid
    axis = np.linalg.eigh(np.cov((centroid - centre).T, aweights=face_area))[1][:, -1]
    axis *= np.sign(axis[np.argmax(np.abs(axis))])
    dense_area = face_area[(centroid - centre) @ axis > 0].sum() / spot.area
    share = np.mean((uneven.points - centre) @ axis > 0)
    assert share == pytest.approx(10 * dense_area / (10 * dense_area + 1 - dense_area), abs=0.01)
    assert abs(np.mean((uniform.points - centre) @ axis > 0) - dense_area) < 0.01
    # holes: empty discs, so some points of a uniform scan are far from every hole scan point
    from scipy.spatial import cKDTree

    gap, _ = cKDTree(holed.points).query(uniform.points)
    diagonal = np.linalg.norm(np.ptp(spot.vertices, axis=0))
    assert gap.max() > 0.05 * diagonal
    assert len(holed.points) == 30000


def test_bad_arguments_write_nothing(tmp_path, capsys):
    from surfwbn.exchange import bundled_mesh_path

    mesh = str(bundled_mesh_path())
    assert main([mesh, "-n", "100", "-o", str(tmp_path / "scan.xyz")]) == 1
    assert main([mesh, "-n", "100", "--noise", "-1", "-o", str(tmp_path / "scan.ply")]) == 1
    assert main([str(tmp_path / "missing.obj"), "-n", "100", "-o", str(tmp_path / "scan.ply")]) == 1
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 3
    assert "must end in .ply" in errors[0] and "noise must lie in" in errors[1] and "not found" in errors[2]
    assert list(tmp_path.iterdir()) == []


def _along_axis(surface):
    # each point's position along the axis the density varies on, and the dense faces
    from data_gen.scans import dense_faces

    face_area = surface.face_areas
    centroid = surface.vertices[surface.faces].mean(axis=1)
    centre = (face_area / surface.area) @ centroid
    axis = np.linalg.eigh(np.cov((centroid - centre).T, aweights=face_area))[1][:, -1]
    axis *= np.sign(axis[np.argmax(np.abs(axis))])
    dense = dense_faces(surface.vertices, surface.faces)
    np.testing.assert_array_equal(dense, (centroid - centre) @ axis > 0)
    return centre, axis, dense


def test_a_subsampled_step_has_the_step_s_law_and_the_default_is_unchanged(spot):
    _, _, dense = _along_axis(spot)
    step = make_scan(spot.vertices, spot.faces, 20000, density_ratio=10, seed=0)
    same = make_scan(spot.vertices, spot.faces, 20000, density_ratio=10, density="step", seed=0)
    np.testing.assert_array_equal(step.points, same.points)
    sub = make_scan(spot.vertices, spot.faces, 20000, density_ratio=10, density="subsample", seed=0)
    again = make_scan(spot.vertices, spot.faces, 20000, density_ratio=10, density="subsample", seed=0)
    np.testing.assert_array_equal(sub.points, again.points)
    assert len(sub.points) == 20000 and sub.settings["density"] == "subsample"
    dense_area = spot.face_areas[dense].sum() / spot.area
    expected = 10 * dense_area / (10 * dense_area + 1 - dense_area)
    assert np.mean(dense[sub.face_index]) == pytest.approx(expected, abs=0.01)
    # within the sparse half, uniform by area: each face's count follows its area
    sparse_faces = np.flatnonzero(~dense)
    counts = np.bincount(sub.face_index[~dense[sub.face_index]], minlength=len(spot.faces))[sparse_faces]
    big = spot.face_areas[sparse_faces] > np.median(spot.face_areas[sparse_faces])
    per_area = counts / spot.face_areas[sparse_faces]
    assert per_area[big].mean() == pytest.approx(per_area[~big].mean(), rel=0.15)


def test_a_gradient_scan_grows_smoothly_denser_along_the_axis(spot):
    centre, axis, _ = _along_axis(spot)
    scan = make_scan(spot.vertices, spot.faces, 20000, density_ratio=10, density="gradient", seed=0)
    # points per unit area in five slabs along the axis: increasing, about 10x end to end
    face_along = (spot.vertices[spot.faces].mean(axis=1) - centre) @ axis
    edges = np.linspace(face_along.min(), face_along.max(), 6)
    slab = np.clip(np.digitize(face_along, edges) - 1, 0, 4)
    area = np.bincount(slab, weights=spot.face_areas, minlength=5)
    density = np.bincount(slab[scan.face_index], minlength=5) / area
    assert np.all(np.diff(density) > 0)
    # the slabs' middles are 0.1 .. 0.9 of the way: a factor 10^0.8 between the end slabs
    assert density[-1] / density[0] == pytest.approx(10**0.8, rel=0.25)


def test_range_scans_lie_on_the_mesh_in_grids_seen_head_on(spot):
    from data_gen.range_scans import _view_directions, make_range_scan

    from .conftest import distance_to_mesh

    scan = make_range_scan(spot.vertices, spot.faces, views=1, pitch=0.01, max_angle=60, seed=0)
    assert distance_to_mesh(spot, scan.points).max() < 1e-9 * scan.diagonal
    # one view: along the view's frame the points lie on a square grid of the pitch,
    # shifted by a random phase
    direction = _view_directions(1)[0]
    e1 = np.cross(direction, np.eye(3)[np.argmin(np.abs(direction))])
    e1 /= np.linalg.norm(e1)
    grid = scan.points @ np.column_stack([e1, np.cross(direction, e1)]) / (0.01 * scan.diagonal)
    phase = grid - np.round(grid)
    assert np.ptp(phase - phase[0] - np.round(phase - phase[0]), axis=0).max() < 1e-6
    assert len(np.unique(np.round(grid - phase[0]), axis=0)) == len(scan.points)  # one per ray
    # no return more oblique than 60 degrees
    cosine = np.abs(scan.normals @ direction)
    assert cosine.min() >= np.cos(np.radians(60)) - 1e-9
    again = make_range_scan(spot.vertices, spot.faces, views=1, pitch=0.01, max_angle=60, seed=0)
    np.testing.assert_array_equal(again.points, scan.points)


def test_registered_views_overlap_and_carry_their_errors(spot):
    from data_gen.range_scans import make_range_scan

    from .conftest import distance_to_mesh

    exact = make_range_scan(spot.vertices, spot.faces, views=8, pitch=0.015, seed=1)
    moved = make_range_scan(spot.vertices, spot.faces, views=8, pitch=0.015, misregistration=0.002, seed=1)
    # the views overlap: more points than one view covers, twice on parts of the surface
    assert len(exact.points) > 1.5 * spot.area / (0.015 * exact.diagonal) ** 2
    assert distance_to_mesh(spot, exact.points).max() < 1e-9 * exact.diagonal
    # a rotation by 0.002 rad about the centre and a shift of 0.002 diagonals per view
    away = distance_to_mesh(spot, moved.points)
    assert 1e-4 * moved.diagonal < np.median(away) < 0.004 * moved.diagonal
    assert exact.settings["views"] == 8 and moved.settings["misregistration"] == 0.002


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"views": 0}, "views must be a positive integer"),
        ({"pitch": 0.0}, r"pitch must lie in \(0, 1\)"),
        ({"pitch": 2.0}, r"pitch must lie in \(0, 1\), got 2.0"),
        ({"max_angle": 95}, r"max_angle must lie in \(0, 90\]"),
        ({"misregistration": -0.1}, "misregistration must lie in"),
    ],
)
def test_bad_range_scan_arguments_raise_one_line(spot, options, message):
    from data_gen.range_scans import make_range_scan

    with pytest.raises(ValueError, match=message):
        make_range_scan(spot.vertices, spot.faces, **options)


def test_an_unknown_density_pattern_raises(spot):
    with pytest.raises(ValueError, match="density must be one of step, subsample, gradient"):
        make_scan(spot.vertices, spot.faces, 100, density="ramp")
