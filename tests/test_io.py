import json

import numpy as np
import pytest

from surfwbn.exchange import check_output_path, load_samples, load_surface, save_samples


@pytest.fixture()
def samples():
    rng = np.random.default_rng(0)
    normals = rng.normal(size=(20, 3))
    return rng.random((20, 3)), normals / np.linalg.norm(normals, axis=1, keepdims=True), np.arange(20) * 3


@pytest.mark.parametrize("suffix", [".npz", ".ply", ".xyz", ".csv"])
def test_round_trip(tmp_path, samples, suffix):
    points, normals, faces = samples
    classes = np.arange(20) % 3
    path = save_samples(
        tmp_path / f"out{suffix}", points, normals, faces, classes=classes, settings={"eps": 0.25}
    )
    loaded = load_samples(path)
    np.testing.assert_array_equal(loaded.points, points)
    np.testing.assert_allclose(loaded.normals, normals, atol=1e-7 if suffix == ".ply" else 0)
    if suffix != ".xyz":
        np.testing.assert_array_equal(loaded.face_index, faces)
        np.testing.assert_array_equal(loaded.classes, classes)
    if suffix in (".npz", ".ply"):
        assert loaded.settings == {"eps": 0.25}
    assert list(tmp_path.iterdir()) == [path]


def test_ply_is_readable_by_trimesh(tmp_path, samples):
    import trimesh

    points, normals, faces = samples
    path = save_samples(tmp_path / "out.ply", points, normals, faces)
    cloud = trimesh.load(path)
    np.testing.assert_array_equal(np.asarray(cloud.vertices), points)


def test_npz_keys(tmp_path, samples):
    points, normals, faces = samples
    path = save_samples(tmp_path / "out.npz", points, normals, faces, settings={"n": 20})
    with np.load(path) as data:
        assert set(data.files) == {"points", "normals", "face_index", "settings"}
        assert json.loads(str(data["settings"])) == {"n": 20}


def test_failed_write_leaves_no_file(tmp_path, samples):
    points, normals, faces = samples
    with pytest.raises(ValueError):
        save_samples(tmp_path / "out.csv", points, normals[:5], faces)  # shapes do not stack
    assert list(tmp_path.iterdir()) == []


def test_existing_file_survives_a_failed_write(tmp_path, samples):
    points, normals, faces = samples
    path = save_samples(tmp_path / "out.csv", points, normals, faces)
    before = path.read_bytes()
    with pytest.raises(ValueError):
        save_samples(path, points, normals[:5], faces)
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]


def test_written_files_get_the_umask_permissions(tmp_path, samples):
    import os

    points, normals, faces = samples
    previous = os.umask(0o027)
    try:
        path = save_samples(tmp_path / "out.ply", points, normals, faces)
    finally:
        os.umask(previous)
    # what open() would give (0666 less the umask), not a temporary file's private 0600
    assert path.stat().st_mode & 0o777 == 0o640


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("out.txt", "unknown output extension"),
        ("out", "unknown output extension"),
        ("missing/out.npz", "does not exist"),
    ],
)
def test_bad_output_paths(tmp_path, name, message):
    with pytest.raises((ValueError, OSError), match=message):
        check_output_path(tmp_path / name)


def test_output_folder_must_be_writable(tmp_path):
    import os

    if os.geteuid() == 0:
        pytest.skip("root can write anywhere")
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    with pytest.raises(PermissionError, match="not writable"):
        check_output_path(folder / "out.npz")


def _write(path, text):
    path.write_text(text)
    return path


def test_mesh_loading_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        load_surface(tmp_path / "nothing.obj")
    with pytest.raises(ValueError, match="not a file"):
        load_surface(tmp_path)
    with pytest.raises(ValueError, match="unsupported mesh format"):
        load_surface(_write(tmp_path / "mesh.txt", "hello"))
    with pytest.raises(ValueError, match="neither faces nor points|could not read"):
        load_surface(_write(tmp_path / "garbage.obj", "this is not a mesh\n\x00\x01"))
    with pytest.raises(ValueError, match="3 distinct points, fewer than the 16"):
        load_surface(_write(tmp_path / "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"))
    with pytest.raises(ValueError, match="zero area"):
        load_surface(_write(tmp_path / "flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n"))
    with pytest.raises(ValueError, match="NaN or infinite"):
        load_surface(_write(tmp_path / "nan.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"))
    with pytest.raises(ValueError, match="could not read|neither faces nor points"):
        load_surface(_write(tmp_path / "broken.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"))


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off"])
def test_mesh_formats_load_the_same_surface(tmp_path, suffix):
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=2)
    path = tmp_path / f"sphere{suffix}"
    mesh.export(path)
    surface = load_surface(path)
    assert surface.area == pytest.approx(mesh.area, rel=1e-6)


def _sphere(n, seed=0):
    points = np.random.default_rng(seed).normal(size=(n, 3))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


def test_point_clouds_load_in_every_format(tmp_path):
    import open3d as o3d

    from surfwbn.exchange import save_samples
    from surfwbn.pointcloud import PointSurface

    points = _sphere(800)
    ply = save_samples(tmp_path / "cloud.ply", points, points)  # a PLY with normals, no faces
    xyz = tmp_path / "cloud.xyz"
    np.savetxt(xyz, points)  # positions only: normals are estimated
    pcd = tmp_path / "cloud.pcd"
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    o3d.io.write_point_cloud(str(pcd), cloud)
    obj = _write(tmp_path / "cloud.obj", "".join(f"v {x} {y} {z}\n" for x, y, z in points))
    for path, estimated in [(ply, False), (xyz, True), (pcd, True), (obj, True)]:
        surface = load_surface(path)
        assert isinstance(surface, PointSurface) and surface.size == 800
        assert surface.normals_estimated == estimated
        # estimated or read, the normals point outwards
        assert np.einsum("ij,ij->i", surface.normals, surface.points).min() > 0.9
        np.testing.assert_allclose(np.sort(surface.points, axis=0), np.sort(points, axis=0))


def test_points_flag_reads_a_mesh_as_its_vertices(spot):
    from surfwbn.exchange import bundled_mesh_path

    surface = load_surface(bundled_mesh_path(), points=True)
    # one point per distinct vertex position (copies along seams merged)
    assert surface.size == len(np.unique(spot.vertices[spot.faces.ravel()], axis=0))
    assert not surface.normals_estimated and surface.duplicates_removed == 0
    assert surface.area == pytest.approx(spot.area, rel=0.02)


def test_point_cloud_loading_errors(tmp_path):
    empty = _write(
        tmp_path / "empty.ply",
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\n"
        "property float y\nproperty float z\nend_header\n",
    )
    with pytest.raises(ValueError, match="neither faces nor points"):
        load_surface(empty)
    with pytest.raises(ValueError, match="neither faces nor points"):
        load_surface(_write(tmp_path / "empty.xyz", ""))
    with pytest.raises(ValueError, match="3 .x y z. or 6"):
        load_surface(_write(tmp_path / "bad.xyz", "1 2 3 4\n5 6 7 8\n"))
    lines = "".join(f"{x} {y} {z}\n" for x, y, z in _sphere(100)) + "nan 0 0\n"
    with pytest.raises(ValueError, match="nan.xyz: points contains 1 rows with NaN"):
        load_surface(_write(tmp_path / "nan.xyz", lines))
    with pytest.raises(ValueError, match="collinear"):
        load_surface(_write(tmp_path / "line.xyz", "".join(f"{t} {2 * t} 0\n" for t in range(40))))


def test_an_ascii_ply_point_cloud_reads_with_and_without_normals(tmp_path):
    # trimesh keeps an ASCII file's vertex properties as a dict of arrays, a binary one's as
    # a structured array: both must give the points, and the normals where the file has them
    rng = np.random.default_rng(0)
    angle, height = rng.uniform(0, 2 * np.pi, 400), rng.uniform(0, 1, 400)
    points = np.column_stack([np.cos(angle), np.sin(angle), height])
    normals = np.column_stack([np.cos(angle), np.sin(angle), np.zeros(400)])
    for with_normals in (False, True):
        names = ["x", "y", "z", *(["nx", "ny", "nz"] if with_normals else [])]
        rows = np.hstack([points, normals]) if with_normals else points
        header = ["ply", "format ascii 1.0", f"element vertex {len(rows)}"]
        header += [f"property float {name}" for name in names] + ["end_header"]
        path = tmp_path / f"cloud_{with_normals}.ply"
        path.write_text("\n".join(header + [" ".join(f"{v:.7f}" for v in row) for row in rows]) + "\n")
        cloud = load_surface(path)
        assert cloud.size == 400
        np.testing.assert_allclose(np.sort(cloud.points[:, 2]), np.sort(points[:, 2]), atol=1e-6)
        assert cloud.normals_estimated is not with_normals


def _sphere_polydata():
    pyvista = pytest.importorskip("pyvista")
    return pyvista.Sphere(radius=1.0, theta_resolution=16, phi_resolution=10)


@pytest.mark.parametrize("suffix", [".vtk", ".vtp"])
def test_vtk_meshes_are_read_through_pyvista(tmp_path, suffix):
    sphere = _sphere_polydata()
    path = tmp_path / f"sphere{suffix}"
    sphere.save(path)
    surface = load_surface(path)
    assert surface.faces.shape == (sphere.n_cells, 3)
    np.testing.assert_allclose(surface.area, sphere.area, rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(surface.vertices, axis=1), 1.0, atol=1e-6)
    cloud = load_surface(path, points=True)  # the vertices, as a point cloud
    assert cloud.size == sphere.n_points and not cloud.normals_estimated


def test_vtk_unstructured_grid_gives_its_outer_faces(tmp_path):
    sphere = _sphere_polydata()
    path = tmp_path / "grid.vtk"
    sphere.cast_to_unstructured_grid().save(path)
    np.testing.assert_allclose(load_surface(path).area, sphere.area, rtol=1e-9)


def test_bad_vtk_files_are_one_line(tmp_path, capfd):
    sphere = _sphere_polydata()
    garbage = tmp_path / "garbage.vtk"
    garbage.write_bytes(b"\x00\x01 no mesh here\n" * 5)
    with pytest.raises(ValueError, match=r"^\S*garbage\.vtk: not a VTK file"):
        load_surface(garbage)
    whole = tmp_path / "whole.vtp"
    sphere.save(whole)
    torn = tmp_path / "torn.vtp"
    torn.write_bytes(whole.read_bytes()[:300])
    with pytest.raises(ValueError, match=r"^\S*torn\.vtp: "):
        load_surface(torn)
    assert capfd.readouterr().err == ""  # VTK's own messages are silenced


def test_vtk_without_pyvista_names_the_extra(tmp_path, monkeypatch):
    path = tmp_path / "mesh.vtp"
    path.write_text('<?xml version="1.0"?>\n<VTKFile type="PolyData"></VTKFile>\n')
    monkeypatch.setitem(__import__("sys").modules, "pyvista", None)  # as if not installed
    with pytest.raises(ValueError, match=r"mesh\.vtp: reading \.vtp files needs pyvista .*surfwbn\[viewer\]"):
        load_surface(path)


def test_pcd_samples_read_back_as_a_point_cloud_with_their_normals(tmp_path, samples):
    pytest.importorskip("open3d")
    points, normals, faces = samples
    path = save_samples(tmp_path / "cloud.pcd", points, normals, faces)
    cloud = load_surface(path)
    assert cloud.size == len(points) and not cloud.normals_estimated
    np.testing.assert_allclose(np.sort(cloud.points, axis=0), np.sort(points, axis=0), atol=1e-6)
