"""Surfaces from other libraries' objects and arrays; samples out to those libraries and files."""

from __future__ import annotations

import importlib.metadata
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import surfwbn
from surfwbn.convert import as_surface
from surfwbn.exchange import load_samples, load_surface
from surfwbn.mesh.surface import Surface
from surfwbn.pointcloud import PointSurface
from surfwbn.render import CLASS_COLOURS

SAMPLE = dict(seed=3, max_iter=3)


@pytest.fixture(scope="module")
def mesh_path(tmp_path_factory) -> Path:
    """A closed mesh (an icosphere, 320 faces) written as OBJ."""
    import trimesh

    path = tmp_path_factory.mktemp("mesh") / "ball.obj"
    trimesh.creation.icosphere(subdivisions=2).export(path)
    return path


@pytest.fixture(scope="module")
def mesh_arrays(mesh_path):
    """The mesh's vertices and faces as read from the file."""
    surface = load_surface(mesh_path)
    return surface.vertices, surface.faces


@pytest.fixture(scope="module")
def path_samples(mesh_path):
    return surfwbn.sample(mesh_path, 60, **SAMPLE)


@pytest.fixture(scope="module")
def two_classes():
    return surfwbn.sample(surfwbn.unit_square(), [30, 20], seed=0, max_iter=2)


def _sphere_points(n: int = 400) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    points = rng.normal(size=(n, 3))
    points /= np.linalg.norm(points, axis=1)[:, None]
    return points, points.copy()


def _trimesh(V, F):
    trimesh = pytest.importorskip("trimesh")
    return trimesh.Trimesh(V, F, process=False)


def _open3d_legacy(V, F):
    o3d = pytest.importorskip("open3d")
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(V), o3d.utility.Vector3iVector(F))


def _open3d_tensor(V, F):
    o3d = pytest.importorskip("open3d")
    return o3d.t.geometry.TriangleMesh(o3d.core.Tensor(V), o3d.core.Tensor(F))


def _pyvista(V, F):
    pyvista = pytest.importorskip("pyvista")
    return pyvista.PolyData(V, np.column_stack([np.full(len(F), 3), F]).ravel())


@pytest.mark.parametrize(
    "build",
    [
        _trimesh,
        _open3d_legacy,
        _open3d_tensor,
        _pyvista,
        lambda V, F: (V, F),
        lambda V, F: [V.tolist(), F.tolist()],
    ],
    ids=["trimesh", "open3d", "open3d-tensor", "pyvista", "VF-tuple", "VF-lists"],
)
def test_mesh_objects_sample_as_the_path(build, mesh_arrays, path_samples):
    V, F = mesh_arrays
    obj = build(V, F)
    surface = as_surface(obj)
    assert isinstance(surface, Surface)
    np.testing.assert_array_equal(surface.vertices, V)
    np.testing.assert_array_equal(surface.faces, F)
    result = surfwbn.sample(obj, 60, **SAMPLE)
    np.testing.assert_array_equal(result.points, path_samples.points)
    np.testing.assert_array_equal(result.face_index, path_samples.face_index)
    assert result.source is None


def test_a_loaded_trimesh_samples_as_the_path(mesh_path, path_samples):
    trimesh = pytest.importorskip("trimesh")
    result = surfwbn.sample(trimesh.load(mesh_path), 60, **SAMPLE)  # process=True: vertices merged
    np.testing.assert_allclose(result.points, path_samples.points, atol=1e-12)


def test_a_scene_merges_its_meshes(mesh_arrays):
    trimesh = pytest.importorskip("trimesh")
    V, F = mesh_arrays
    scene = trimesh.Scene([trimesh.Trimesh(V, F, process=False), trimesh.Trimesh(V + 5, F, process=False)])
    assert as_surface(scene).area == pytest.approx(2 * as_surface((V, F)).area, rel=1e-12)


def test_pyvista_quads_and_polygons_are_split():
    pyvista = pytest.importorskip("pyvista")
    plane = pyvista.Plane(i_size=2, j_size=3, i_resolution=4, j_resolution=5)  # 20 quads
    surface = as_surface(plane)
    assert len(surface.faces) == 40
    assert surface.area == pytest.approx(6.0, rel=1e-12)
    angles = np.linspace(0, 2 * np.pi, 7)[:-1]
    hexagon = pyvista.PolyData(np.column_stack([np.cos(angles), np.sin(angles), np.zeros(6)]), [6, *range(6)])
    assert as_surface(hexagon).area == pytest.approx(1.5 * np.sqrt(3), rel=1e-12)


def test_mesh_as_points_matches_the_file(mesh_path, mesh_arrays):
    from_file = load_surface(mesh_path, points=True)
    for obj in (mesh_arrays, load_surface(mesh_path), _trimesh(*mesh_arrays)):
        cloud = as_surface(obj, points=True)
        assert isinstance(cloud, PointSurface)
        np.testing.assert_array_equal(cloud.points, from_file.points)
        np.testing.assert_allclose(cloud.normals, from_file.normals, atol=1e-12)


def test_surfaces_pass_through(mesh_arrays):
    surface = as_surface(mesh_arrays)
    assert as_surface(surface) is surface


def test_array_point_clouds_keep_their_normals():
    points, normals = _sphere_points()
    for obj in (np.hstack([points, normals]), (points, normals), [points, normals]):
        cloud = as_surface(obj)
        assert isinstance(cloud, PointSurface) and not cloud.normals_estimated
        assert cloud.size == len(points)
        # the unit sphere's outward normal is the point itself
        assert np.all(np.einsum("ij,ij->i", cloud.normals, cloud.points) > 0.999)


def test_a_bare_array_gets_its_normals_estimated():
    pytest.importorskip("open3d")
    points, _ = _sphere_points()
    cloud = as_surface(points)
    assert cloud.normals_estimated and cloud.size == len(points)


def test_library_point_clouds_keep_their_normals():
    o3d = pytest.importorskip("open3d")
    pyvista = pytest.importorskip("pyvista")
    points, normals = _sphere_points()
    legacy = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    legacy.normals = o3d.utility.Vector3dVector(normals)
    tensor = o3d.t.geometry.PointCloud.from_legacy(legacy, dtype=o3d.core.float64)
    polydata = pyvista.PolyData(points)
    polydata.point_data["Normals"] = normals
    for obj in (legacy, tensor, polydata):
        cloud = as_surface(obj)
        assert isinstance(cloud, PointSurface) and not cloud.normals_estimated, type(obj)
        np.testing.assert_allclose(cloud.points, points)
        np.testing.assert_allclose(cloud.normals, normals, atol=1e-12)


def test_a_trimesh_point_cloud_is_a_point_surface():
    trimesh = pytest.importorskip("trimesh")
    points, normals = _sphere_points()
    cloud = as_surface(trimesh.PointCloud(points, metadata={"normals": normals}))
    assert isinstance(cloud, PointSurface) and not cloud.normals_estimated
    np.testing.assert_allclose(cloud.points, points)


def test_other_types_are_refused_with_the_list():
    with pytest.raises(
        TypeError,
        match=r"cannot make a surface of a builtins\.dict: expected a path.*"
        r"trimesh.*open3d.*pyvista.*\(V, F\).*surfwbn\.make_surface",
    ):
        as_surface({"vertices": []})
    with pytest.raises(TypeError, match="cannot make a surface of a builtins.object"):
        surfwbn.sample(object(), 10)
    with pytest.raises(TypeError, match="integer faces"):
        as_surface((np.zeros((3, 3)), np.array([["a", "b", "c"]])))
    with pytest.raises(ValueError, match="got 4 points and 2 normals .* integer array"):
        as_surface((np.zeros((4, 3)), np.array([[0.0, 1, 2], [1, 2, 3]])))
    with pytest.raises(ValueError, match=r"shape \(n, 3\), or \(n, 6\) with normals, got \(5, 4\)"):
        as_surface(np.zeros((5, 4)))


def test_bad_meshes_get_the_builders_errors():
    with pytest.raises(ValueError, match="face indices must lie in"):
        as_surface((np.eye(3), np.array([[0, 1, 3]])))
    with pytest.raises(ValueError, match="zero area"):
        as_surface((np.zeros((3, 3)), np.array([[0, 1, 2]])))


def test_a_path_imports_no_heavy_library(mesh_path):
    code = (
        "import sys; import surfwbn; "
        f"surfwbn.as_surface({str(mesh_path)!r}); "
        "print(sorted(m for m in ('open3d', 'pyvista', 'vtk') if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_make_domain_takes_objects(mesh_arrays):
    from surfwbn.analysis import make_domain

    domain = make_domain(_trimesh(*mesh_arrays), 50)
    assert domain.surface.area == pytest.approx(as_surface(mesh_arrays).area)
    with pytest.raises(TypeError, match="needs a triangle mesh"):
        make_domain(np.hstack(_sphere_points()), 50)


def test_source_is_an_absolute_path(mesh_path, monkeypatch, path_samples):
    monkeypatch.chdir(mesh_path.parent)
    result = surfwbn.sample(mesh_path.name, 60, **SAMPLE)
    settings = result.settings()
    assert Path(settings["source"]).is_absolute() and Path(settings["source"]) == mesh_path.resolve()
    assert settings["version"] == importlib.metadata.version("surfwbn")
    assert settings["converged"] is result.converged
    assert "source" not in surfwbn.sample(surfwbn.unit_square(), 20, seed=0, max_iter=1).settings()


def test_repr_is_short(two_classes):
    text = repr(two_classes)
    assert text.startswith("SampleResult(n=50, classes=[30, 20], stopped at the 2-iteration budget, ")
    assert len(text) < 150 and "array" not in text


def test_the_stop_reason_says_how_the_run_ended(two_classes):
    from surfwbn.sampler import SamplerConfig, initial_state, prepare, result_from_state, step

    assert two_classes.stop_reason == "stopped at the 2-iteration budget"
    settled = surfwbn.sample(surfwbn.unit_square(), 40, seed=0, tol=1.0)  # any change is small
    assert settled.converged and settled.stop_reason == f"converged in {settled.iterations} iterations"
    problem = prepare(surfwbn.unit_square(), 40, SamplerConfig(max_iter=5))
    state = step(problem, initial_state(problem, seed=0))
    assert result_from_state(problem, state).stop_reason == "stopped after 1 iteration"


# -- samples out ---------------------------------------------------------------------------------


def test_to_trimesh(two_classes):
    pytest.importorskip("trimesh")
    cloud = two_classes.to_trimesh()
    np.testing.assert_array_equal(cloud.vertices, two_classes.points)
    np.testing.assert_array_equal(cloud.metadata["normals"], two_classes.normals)
    np.testing.assert_array_equal(cloud.metadata["classes"], two_classes.classes)
    np.testing.assert_array_equal(cloud.colors[:, :3], CLASS_COLOURS[two_classes.classes])
    # and back in
    assert not as_surface(cloud).normals_estimated


def test_to_open3d(two_classes):
    pytest.importorskip("open3d")
    legacy = two_classes.to_open3d()
    np.testing.assert_array_equal(np.asarray(legacy.points), two_classes.points)
    np.testing.assert_array_equal(np.asarray(legacy.normals), two_classes.normals)
    np.testing.assert_allclose(np.asarray(legacy.colors) * 255, CLASS_COLOURS[two_classes.classes])
    tensor = two_classes.to_open3d(tensor=True)
    np.testing.assert_array_equal(tensor.point["class"].numpy().ravel(), two_classes.classes)
    np.testing.assert_array_equal(tensor.point.positions.numpy(), two_classes.points)


def test_to_pyvista(two_classes):
    pytest.importorskip("pyvista")
    cloud = two_classes.to_pyvista()
    assert cloud.n_points == cloud.n_verts == two_classes.n
    np.testing.assert_array_equal(cloud.point_data.active_normals, two_classes.normals)
    np.testing.assert_array_equal(cloud.point_data["class"], two_classes.classes)
    assert json.loads(cloud.field_data["settings"][0])["counts"] == [30, 20]


@pytest.mark.parametrize("suffix", [".npz", ".ply", ".xyz", ".csv", ".pcd", ".vtp"])
def test_save_round_trips(two_classes, tmp_path, suffix):
    if suffix == ".pcd":
        pytest.importorskip("open3d")
    if suffix == ".vtp":
        pytest.importorskip("pyvista")
    path = two_classes.save(tmp_path / f"samples{suffix}")
    back = load_samples(path)
    atol = 1e-6 if suffix == ".pcd" else 0  # PCD holds float32 positions
    np.testing.assert_allclose(back.points, two_classes.points, atol=atol)
    np.testing.assert_allclose(back.normals, two_classes.normals, atol=1e-6)
    if suffix != ".xyz":
        np.testing.assert_array_equal(back.classes, two_classes.classes)
    if suffix not in (".xyz", ".csv"):
        assert back.settings["converged"] is False and back.settings["counts"] == [30, 20]
        assert back.settings["version"] == importlib.metadata.version("surfwbn")
    assert [p.name for p in tmp_path.iterdir()] == [f"samples{suffix}"]


def test_save_refuses_an_unknown_format(two_classes, tmp_path):
    with pytest.raises(ValueError, match=r"unknown output extension '\.vtk'.*\.pcd, \.vtp"):
        two_classes.save(tmp_path / "samples.vtk")
    assert not list(tmp_path.iterdir())


def _class_of_colour(rgb: np.ndarray) -> np.ndarray:
    # the class whose palette colour each 8-bit colour is (-1 for none)
    match = (np.asarray(rgb)[:, None, :3] == CLASS_COLOURS[None]).all(axis=2)
    return np.where(match.any(axis=1), match.argmax(axis=1), -1)


def test_files_read_by_open3d(two_classes, tmp_path):
    o3d = pytest.importorskip("open3d")
    for suffix in (".ply", ".pcd"):
        path = two_classes.save(tmp_path / f"s{suffix}")
        legacy = o3d.io.read_point_cloud(str(path))
        np.testing.assert_allclose(np.asarray(legacy.points), two_classes.points, atol=1e-6)
        np.testing.assert_allclose(np.asarray(legacy.normals), two_classes.normals, atol=1e-6)
        # the legacy reader knows no class property: the classes are its colours
        colours = np.round(np.asarray(legacy.colors) * 255).astype(np.uint8)
        np.testing.assert_array_equal(_class_of_colour(colours), two_classes.classes)
        tensor = o3d.t.io.read_point_cloud(str(path))
        np.testing.assert_array_equal(tensor.point["class"].numpy().ravel(), two_classes.classes)


def test_files_read_by_trimesh(two_classes, tmp_path):
    trimesh = pytest.importorskip("trimesh")
    cloud = trimesh.load(two_classes.save(tmp_path / "s.ply"))
    np.testing.assert_array_equal(cloud.vertices, two_classes.points)
    np.testing.assert_array_equal(_class_of_colour(cloud.colors), two_classes.classes)
    vertex = cloud.metadata["_ply_raw"]["vertex"]["data"]
    np.testing.assert_array_equal(vertex["class"], two_classes.classes)


def test_files_read_by_pyvista(two_classes, tmp_path):
    pyvista = pytest.importorskip("pyvista")
    cloud = pyvista.read(two_classes.save(tmp_path / "s.vtp"))
    np.testing.assert_array_equal(cloud.points, two_classes.points)
    np.testing.assert_allclose(cloud.point_data["Normals"], two_classes.normals, atol=1e-6)
    np.testing.assert_array_equal(cloud.point_data["class"], two_classes.classes)
    assert cloud.point_data.active_scalars_name == "class"  # what a plot colours by
    np.testing.assert_array_equal(_class_of_colour(cloud.point_data["RGB"]), two_classes.classes)
    assert cloud.n_verts == two_classes.n
    # VTK's PLY reader keeps x y z, normals and colours only: the classes are the colours
    ply = pyvista.read(two_classes.save(tmp_path / "s.ply"))
    np.testing.assert_allclose(ply.points, two_classes.points, atol=1e-6)
    np.testing.assert_array_equal(_class_of_colour(ply.point_data["RGB"]), two_classes.classes)


def test_one_class_writes_no_colours(path_samples, tmp_path):
    for suffix in (".ply", ".vtp", ".npz"):
        assert load_samples(path_samples.save(tmp_path / f"one{suffix}")).colors is None


def test_mesh_colours_win_and_the_class_keeps_its_property(tmp_path):
    # two classes on a vertex-coloured mesh: the files' colours are the mesh's, the class
    # is in its own property for every reader that keeps one
    trimesh = pytest.importorskip("trimesh")
    ball = trimesh.creation.icosphere(subdivisions=2)
    ball.visual.vertex_colors = np.column_stack(
        [np.round(255 * (1 + ball.vertices) / 2), np.full(len(ball.vertices), 255)]
    ).astype(np.uint8)
    result = surfwbn.sample(ball, [40, 30], seed=0, max_iter=2)
    rgb8 = np.round(255 * result.colors).astype(np.uint8)
    assert (_class_of_colour(rgb8) == -1).mean() > 0.9  # not the palette's
    o3d = pytest.importorskip("open3d")
    pyvista = pytest.importorskip("pyvista")
    for suffix in (".ply", ".pcd"):
        path = str(result.save(tmp_path / f"s{suffix}"))
        np.testing.assert_allclose(np.asarray(o3d.io.read_point_cloud(path).colors), rgb8 / 255)
        np.testing.assert_array_equal(
            o3d.t.io.read_point_cloud(path).point["class"].numpy().ravel(), result.classes
        )
    np.testing.assert_array_equal(trimesh.load(tmp_path / "s.ply").colors[:, :3], rgb8)
    np.testing.assert_array_equal(pyvista.read(tmp_path / "s.ply").point_data["RGB"], rgb8)
    vtp = pyvista.read(result.save(tmp_path / "s.vtp"))
    np.testing.assert_array_equal(vtp.point_data["RGB"], rgb8)
    np.testing.assert_array_equal(vtp.point_data["class"], result.classes)


def test_settings_with_dashes_survive_the_vtp_comment(tmp_path):
    pytest.importorskip("pyvista")
    from surfwbn.exchange import save_samples

    points = np.random.default_rng(0).random((4, 3))
    path = save_samples(tmp_path / "s.vtp", points, points, settings={"note": "a--b-->c"})
    assert load_samples(path).settings == {"note": "a--b-->c"}


# -- command line --------------------------------------------------------------------------------


def test_version(capsys):
    from surfwbn.cli import main

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"surfwbn {importlib.metadata.version('surfwbn')}"


@pytest.mark.parametrize(
    "argv, hint",
    [
        (["sampel"], "unknown command 'sampel'; did you mean 'sample'?"),
        (["analyse"], "did you mean 'analyze'?"),
        (["sample", "-n", "5", "-o", "x.npz", "--seeed", "3"], "unrecognized arguments: --seeed"),
        (["sample", "-n", "5", "-o", "x.npz", "--metric", "geodesc"], "did you mean 'geodesic'?"),
    ],
)
def test_misspellings_get_a_suggestion(argv, hint, capsys):
    from surfwbn.cli import main

    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    error = capsys.readouterr().err
    assert hint in error and len(error.strip().splitlines()) == 1
    if "--seeed" in argv:
        assert "did you mean '--seed'?" in error


def test_an_unknown_command_far_from_any_lists_them(capsys):
    from surfwbn.cli import main

    with pytest.raises(SystemExit):
        main(["zzzz"])
    assert "unknown command 'zzzz' (choose from sample, analyze" in capsys.readouterr().err


def test_cli_files_store_an_absolute_source(mesh_path, tmp_path, monkeypatch):
    from surfwbn.cli import main

    monkeypatch.chdir(mesh_path.parent)
    out = tmp_path / "s.npz"
    assert main(["sample", mesh_path.name, "-n", "30", "--max-iter", "2", "-q", "-o", str(out)]) == 0
    settings = load_samples(out).settings
    assert settings["source"] == str(mesh_path.resolve())
    assert settings["version"] == importlib.metadata.version("surfwbn")
    assert isinstance(settings["converged"], bool)
