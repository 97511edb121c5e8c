import numpy as np
import pytest
import trimesh

from data_gen import meshes
from surfwbn.exchange import load_surface, load_vertex_attribute


@pytest.mark.parametrize(
    ("shape", "options", "suffix"),
    [
        ("sphere", ["--subdivisions", "2"], ".obj"),
        ("torus", ["--resolution", "24"], ".ply"),
        ("bumpy-plane", ["--resolution", "16", "--seed", "3"], ".obj"),
        ("folded-sheet", ["--resolution", "16"], ".ply"),
        ("thin-shell", ["--resolution", "4"], ".obj"),
        ("ramp-square", ["--resolution", "8"], ".ply"),
    ],
)
def test_same_arguments_give_byte_identical_files(tmp_path, shape, options, suffix, capsys):
    first, second = tmp_path / f"a{suffix}", tmp_path / f"b{suffix}"
    assert meshes.main([shape, "-o", str(first), *options]) == 0
    assert meshes.main([shape, "-o", str(second), *options]) == 0
    assert first.read_bytes() == second.read_bytes()
    assert f"-> {first}" in capsys.readouterr().out
    surface = load_surface(first)
    assert surface.area > 0 and len(surface.faces) > 0


def test_bumpy_plane_depends_on_the_seed_only():
    v0, f0 = meshes.bumpy_plane(resolution=16, seed=0)
    v1, _ = meshes.bumpy_plane(resolution=16, seed=1)
    again, _ = meshes.bumpy_plane(resolution=16, seed=0)
    np.testing.assert_array_equal(v0, again)
    assert not np.allclose(v0[:, 2], v1[:, 2])
    np.testing.assert_array_equal(v0[:, :2], v1[:, :2])  # same grid, other bumps
    assert np.ptp(v0[:, 2]) > 0.01


def test_shapes_have_their_analytic_areas_and_orientation():
    # folded sheet: two unit squares and a half cylinder of radius gap / 2
    gap = 0.05
    mesh = trimesh.Trimesh(*meshes.folded_sheet(gap=gap, resolution=32))
    assert mesh.is_winding_consistent and mesh.body_count == 1
    assert mesh.area == pytest.approx(2 + np.pi * gap / 2, rel=2e-3)
    centres, normals = mesh.triangles_center, mesh.face_normals
    np.testing.assert_allclose(normals[centres[:, 2] < 1e-12] - [0, 0, -1], 0, atol=1e-12)
    np.testing.assert_allclose(normals[centres[:, 2] > gap - 1e-12] - [0, 0, 1], 0, atol=1e-12)
    # thin shell: closed slab of volume size^2 * thickness, outward
    shell = trimesh.Trimesh(*meshes.thin_shell(thickness=0.02, resolution=4))
    assert shell.is_watertight and shell.volume == pytest.approx(0.02)
    # torus: area 4 pi^2 R r and positive volume 2 pi^2 R r^2 (faces outward)
    torus = trimesh.Trimesh(*meshes.torus(1.0, 0.3, resolution=96))
    assert torus.is_watertight
    assert torus.area == pytest.approx(4 * np.pi**2 * 0.3, rel=5e-3)
    assert torus.volume == pytest.approx(2 * np.pi**2 * 0.09, rel=1e-2)
    vertices, _ = meshes.sphere(2.0, 2)
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), 2.0)


def test_ramp_square_density_is_a_ply_vertex_property(tmp_path):
    path = tmp_path / "ramp.ply"
    assert (
        meshes.main(["ramp-square", "-o", str(path), "--resolution", "4", "--low", "0.2", "--high", "1"]) == 0
    )
    surface = load_surface(path)
    density = load_vertex_attribute(path, "density")
    np.testing.assert_allclose(density, 0.2 + 0.8 * surface.vertices[:, 0])
    assert surface.area == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["ramp-square", "-o", "{tmp}/ramp.obj"], "needs a .ply output"),
        (["sphere", "-o", "{tmp}/ball.stl"], "unknown mesh extension"),
        (["folded-sheet", "-o", "{tmp}/sheet.obj", "--gap", "0"], "gap must be positive"),
        (["torus", "-o", "{tmp}/t.obj", "--minor", "2"], "need 0 < minor < major"),
        (["sphere", "-o", "{tmp}/missing/ball.obj"], "output folder does not exist"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    args = [a.format(tmp=tmp_path) for a in args]
    assert meshes.main(args) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_the_package_runs_under_its_installed_name(tmp_path):
    # installed, data_gen/ is the package surfwbn_data_gen: the same files under that name, in
    # a fresh interpreter without the checkout on its path, write the same bytes, and their
    # errors give the name they run under
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    root = Path(meshes.__file__).resolve().parents[1]
    shutil.copytree(
        root / "data_gen",
        tmp_path / "site" / "surfwbn_data_gen",
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    env = {"PYTHONPATH": str(tmp_path / "site"), "PATH": "/usr/bin:/bin"}
    code = "import surfwbn_data_gen.shared as s; print(s.__file__, s.shared_data_dir())"
    argv = [
        sys.executable,
        "-m",
        "surfwbn_data_gen.meshes",
        "sphere",
        "--subdivisions",
        "1",
        "-o",
        "ball.obj",
    ]
    run = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    assert meshes.main(["sphere", "--subdivisions", "1", "-o", str(tmp_path / "same.obj")]) == 0
    assert (tmp_path / "ball.obj").read_bytes() == (tmp_path / "same.obj").read_bytes()
    bad = subprocess.run([*argv[:-1], "ball.stl"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert bad.returncode == 1 and bad.stderr.startswith("surfwbn_data_gen.meshes sphere: error: ")
    imported = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    location, shared = imported.stdout.split()
    assert location.startswith(str(tmp_path)) and shared == "None"  # outside a checkout: not looked for
