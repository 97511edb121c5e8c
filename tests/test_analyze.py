"""``surfwbn analyze``: statistics, per-class sets, JSON and plots; bad input."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from surfwbn.analysis import dart_throwing, hex_spacing, random_on_surface
from surfwbn.cli import main
from surfwbn.exchange import save_samples


def _flat(points_2d):
    points = np.column_stack([points_2d, np.zeros(len(points_2d))])
    return points, np.tile([0.0, 0.0, 1.0], (len(points), 1))


@pytest.fixture(scope="module")
def square_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("analyze") / "darts.npz"
    points, normals = _flat(dart_throwing(300, 0.75 * hex_spacing(1.0, 300), seed=0))
    save_samples(path, points, normals, settings={"source": "unit square"})
    return path


@pytest.fixture(scope="module")
def sphere_mesh(tmp_path_factory):
    import trimesh

    path = tmp_path_factory.mktemp("mesh") / "sphere.obj"
    trimesh.creation.icosphere(subdivisions=3).export(path)
    return path


def _write_ply_points(path, points):
    header = f"ply\nformat ascii 1.0\nelement vertex {len(points)}\nproperty float x\nproperty float y\n"
    header += "property float z\nend_header\n"
    path.write_text(header + "\n".join(" ".join(f"{v:.9g}" for v in p) for p in points) + "\n")


def test_square_statistics_json_and_plot(square_file, tmp_path, capsys):
    out_json, out_png = tmp_path / "a.json", tmp_path / "a.png"
    assert main(["analyze", str(square_file), "--json", str(out_json), "--plot", str(out_png)]) == 0
    table = capsys.readouterr().out
    assert "darts.npz" in table and "ν_eff" in table
    document = json.loads(out_json.read_text())
    (entry,) = document["files"]
    assert entry["surface"] == "unit square"  # read from the file's settings
    (stats,) = entry["sets"]
    assert stats["n"] == 300
    assert stats["delta_min"] >= 0.75  # dart throwing with radius 0.75 d_hex
    assert stats["relative_radius"] >= 0.75
    assert 0.4 < stats["nu_eff"] < 0.8 and stats["omega"] > 0.5
    assert len(stats["curves"]["radial_power"]) == len(stats["curves"]["radial_frequency"])
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_classes_give_one_set_each_and_the_union(tmp_path):
    a = dart_throwing(150, 0.7 * hex_spacing(1.0, 150), seed=1)
    b = dart_throwing(150, 0.7 * hex_spacing(1.0, 150), seed=2)
    points, normals = _flat(np.vstack([a, b]))
    path = tmp_path / "two.csv"
    save_samples(path, points, normals, classes=np.repeat([0, 1], 150))
    out = tmp_path / "two.json"
    assert main(["analyze", str(path), "--square", "--json", str(out)]) == 0
    sets = json.loads(out.read_text())["files"][0]["sets"]
    assert [s["name"] for s in sets] == ["class 0", "class 1", "union"]
    assert [s["n"] for s in sets] == [150, 150, 300]
    assert sets[0]["delta_min"] >= 0.7 and sets[1]["delta_min"] >= 0.7
    assert sets[2]["delta_min"] < sets[0]["delta_min"]  # the classes were thrown independently


def test_third_party_ply_on_a_mesh_and_side_by_side_plot(sphere_mesh, square_file, tmp_path, capsys):
    from surfwbn.exchange import load_surface

    surface = load_surface(sphere_mesh)
    points, _ = random_on_surface(surface, 400, seed=0)
    ply = tmp_path / "scan.ply"
    _write_ply_points(ply, points)
    out = tmp_path / "s.json"
    png = tmp_path / "side.png"
    assert main(["analyze", str(ply), "--mesh", str(sphere_mesh), "--json", str(out)]) == 0
    (stats,) = json.loads(out.read_text())["files"][0]["sets"]
    assert stats["delta_min"] < 0.2  # random points
    assert abs(stats["dda_low_frequency_power"] - 1) < 0.35
    assert stats["distance_to_surface_max"] < 1e-5  # float32 coordinates
    # two files of different domains side by side
    assert main(["analyze", str(square_file), "--plot", str(png)]) == 0
    capsys.readouterr()


def test_two_column_xyz_on_the_square(tmp_path):
    path = tmp_path / "points.xyz"
    np.savetxt(path, dart_throwing(200, 0.7 * hex_spacing(1.0, 200), seed=3))
    out = tmp_path / "p.json"
    assert main(["analyze", str(path), "--square", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["files"][0]["sets"][0]["n"] == 200


def _fails(capsys, argv, match):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("surfwbn analyze: error: ") and err.count("\n") == 1
    assert match in err, err
    return err


def test_bad_input_one_line_errors_and_nothing_written(tmp_path, capsys, sphere_mesh):
    out = tmp_path / "never.json"
    _fails(capsys, ["analyze", str(tmp_path / "missing.npz"), "--square", "--json", str(out)], "not found")
    few = tmp_path / "few.xyz"
    np.savetxt(few, [[0.1, 0.2], [0.5, 0.5]])
    _fails(capsys, ["analyze", str(few), "--square", "--json", str(out)], "at least 3 points")
    nan = tmp_path / "nan.xyz"
    np.savetxt(nan, [[0.1, 0.2, 0], [np.nan, 0.5, 0], [0.3, 0.3, 0], [0.7, 0.1, 0]])
    _fails(capsys, ["analyze", str(nan), "--square", "--json", str(out)], "NaN")
    fractional = tmp_path / "classes.csv"
    fractional.write_text("x,y,z,class\n0.1,0.2,0,0\n0.5,0.5,0,1.5\n0.3,0.8,0,1\n0.9,0.9,0,0\n")
    _fails(capsys, ["analyze", str(fractional), "--square", "--json", str(out)], "not integer")
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(b"not a ply file at all")
    _fails(capsys, ["analyze", str(garbage), "--square"], "could not read")
    far = tmp_path / "far.xyz"
    np.savetxt(far, np.random.default_rng(0).random((50, 3)) * 4)
    err = _fails(capsys, ["analyze", str(far), "--mesh", str(sphere_mesh), "--json", str(out)], "off the")
    assert "d_hex" in err
    plain = tmp_path / "plain.xyz"
    np.savetxt(plain, np.random.default_rng(1).random((20, 3)))
    _fails(capsys, ["analyze", str(plain)], "give --mesh MESH or --square")
    _fails(capsys, ["analyze", str(plain), "--square", "--plot", str(tmp_path / "x.jpg")], "must end in .png")
    assert not out.exists()


def test_samples_slightly_off_the_mesh_warn_with_the_distance(sphere_mesh, tmp_path, capsys):
    from surfwbn.exchange import load_surface

    surface = load_surface(sphere_mesh)
    points, face = random_on_surface(surface, 300, seed=2)
    points = points + 1e-3 * surface.face_normals[face]  # 1e-3 of the radius, ~1 % of d_hex
    path = tmp_path / "lifted.xyz"
    np.savetxt(path, points)
    assert main(["analyze", str(path), "--mesh", str(sphere_mesh)]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "d_hex off the" in err
    distance = float(err.split("up to ")[1].split(" d_hex")[0])
    assert distance == pytest.approx(1e-3 / hex_spacing(surface.area, 300), rel=0.05)


def test_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["analyze"])
    assert stop.value.code == 2
    with pytest.raises(SystemExit) as stop:
        main(["analyze", "a.npz", "--square", "--mesh", "m.obj"])
    assert stop.value.code == 2
    capsys.readouterr()


def test_text_readers_take_headers_positions_and_two_columns(tmp_path):
    from surfwbn.exchange import load_samples

    named = tmp_path / "named.csv"
    named.write_text("class,y,x\n1,0.2,0.1\n0,0.4,0.3\n1,0.6,0.5\n")
    samples = load_samples(named)
    assert np.allclose(samples.points, [[0.1, 0.2, 0], [0.3, 0.4, 0], [0.5, 0.6, 0]])
    assert samples.classes.tolist() == [1, 0, 1] and samples.normals is None
    bare = tmp_path / "bare.csv"
    bare.write_text("0.1,0.2,0.3\n0.4,0.5,0.6\n")
    assert np.allclose(load_samples(bare).points, [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    short = tmp_path / "short.csv"
    short.write_text("x,z\n0.1,0.2\n")
    with pytest.raises(ValueError, match="no y column"):
        load_samples(short)


def test_adaptive_dda_from_the_command_line(tmp_path):
    rng = np.random.default_rng(0)
    candidates = rng.random((6000, 2))
    keep = rng.random(6000) < (0.2 + candidates[:, 0]) / 1.2
    points, normals = _flat(candidates[keep][:800])
    path = tmp_path / "ramp.npz"
    save_samples(path, points, normals)
    import trimesh

    mesh = tmp_path / "square.obj"
    trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]]).export(mesh)
    out = tmp_path / "ramp.json"
    assert (
        main(["analyze", str(path), "--mesh", str(mesh), "--adaptive", "--window", "4", "--json", str(out)])
        == 0
    )
    (stats,) = json.loads(out.read_text())["files"][0]["sets"]
    assert abs(stats["dda_low_frequency_power"] - 1) < 0.35  # random points of the ramp: white once rescaled


def test_png_pictures_one_per_sample_file(sphere_mesh, tmp_path, capsys):
    # the samples drawn on their surface: the picture's pixels change where the classes
    # are (two colours), one file per sample file, named after it
    from surfwbn.exchange import read_image

    rng = np.random.default_rng(0)
    points = rng.normal(size=(400, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    one, two = tmp_path / "one.npz", tmp_path / "two.npz"
    save_samples(one, points, points, settings={"source": str(sphere_mesh)})
    save_samples(two, points, points, classes=np.arange(400) % 2, settings={"source": str(sphere_mesh)})
    png = tmp_path / "pic.png"
    assert main(["analyze", str(one), str(two), "--png", str(png), "--view", "front", "-q"]) == 0
    assert not png.exists()
    single = read_image(tmp_path / "pic_one.png")
    double = read_image(tmp_path / "pic_two.png")
    assert single.shape == double.shape and single.ndim == 3
    # the second class's colour (shaded) appears only where there are two classes
    from surfwbn.render import CLASS_COLOURS

    def hue_share(image, colour):
        rgb = image[..., :3].reshape(-1, 3)
        unit = colour / np.linalg.norm(colour)
        norm = np.linalg.norm(rgb, axis=1)
        return float(np.mean((norm > 0.1) & (rgb @ unit > 0.995 * norm)))

    second = CLASS_COLOURS[1] / 255.0
    assert hue_share(double, second) > 0.01
    assert hue_share(single, second) < 0.1 * hue_share(double, second)
    # one sample file: the picture is the path given
    assert main(["analyze", str(one), "--png", str(png), "-q"]) == 0 and png.is_file()
    capsys.readouterr()  # the warning that the points lie a little off the faceted sphere
    _fails(capsys, ["analyze", str(one), "--png", str(tmp_path / "x.jpg")], "must end in .png")
    twin = tmp_path / "sub"
    twin.mkdir()
    save_samples(twin / "one.npz", points, points, settings={"source": str(sphere_mesh)})
    _fails(capsys, ["analyze", str(one), str(twin / "one.npz"), "--png", str(png)], "share a name")


def test_off_surface_measures_in_spacings_and_names_the_file():
    from surfwbn.analysis import make_domain, off_surface, random_square
    from surfwbn.mesh.surface import unit_square

    domain = make_domain(unit_square(), 200, square=True)
    flat = np.column_stack([random_square(200, seed=3), np.zeros(200)])
    d_hex = hex_spacing(1.0, 200)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert off_surface(domain, flat, "a.npz", "unit square") <= 1e-12
    lifted = flat + [0.0, 0.0, 0.01 * d_hex]
    with pytest.warns(UserWarning, match=r"^a.npz: samples lie up to 0.01 d_hex off the unit square$"):
        assert off_surface(domain, lifted, "a.npz", "unit square") == pytest.approx(0.01)
    lifted[:7, 2] = 0.5 * d_hex
    with pytest.raises(
        ValueError, match=r"^a.npz: 7 samples lie off the unit square \(largest distance 0.5 d_hex"
    ):
        off_surface(domain, lifted, "a.npz", "unit square")
