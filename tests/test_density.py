import numpy as np
import pytest

import surfwbn
from surfwbn.api import image_density
from surfwbn.cli import main
from surfwbn.mesh.projection import build_projector
from surfwbn.mesh.surface import refine
from surfwbn.transport.density import density_masses
from surfwbn.transport.quadrature import surface_quadrature


def test_ramp_density_quarters_match_figure_ten():
    result = surfwbn.sample(surfwbn.unit_square(), [1000, 1000], seed=0, density=lambda p: p[:, 0])
    expected = np.array([6.25, 18.75, 31.25, 43.75])
    for points in (result.points[result.classes == 0], result.points[result.classes == 1], result.points):
        share = np.histogram(points[:, 0], bins=[0, 0.25, 0.5, 0.75, 1])[0] / len(points) * 100
        assert np.abs(share - expected).max() < 2.0


@pytest.fixture(scope="module")
def spot_setup(spot):
    quadrature = surface_quadrature(spot, 8000)
    return spot, quadrature, build_projector(spot, refine(spot, quadrature.spacing))


def test_vertex_values_interpolate_linearly(spot_setup):
    surface, quadrature, projector = spot_setup
    shift = 1.0 - surface.vertices[:, 0].min()
    per_vertex = density_masses(surface.vertices[:, 0] + shift, surface, quadrature, projector)
    exact = density_masses(lambda p: p[:, 0] + shift, surface, quadrature, projector)
    np.testing.assert_allclose(per_vertex, exact, rtol=5e-3)
    assert per_vertex.sum() == pytest.approx(1.0)


def test_density_follows_on_a_mesh(spot):
    # four times denser where y > 0
    result = surfwbn.sample(spot, 2000, seed=0, density=lambda p: np.where(p[:, 1] > 0, 4.0, 1.0))
    quadrature = surface_quadrature(spot, 50000)
    upper_area = quadrature.masses[quadrature.points[:, 1] > 0].sum()
    expected = 4 * upper_area / (4 * upper_area + (1 - upper_area))
    assert np.mean(result.points[:, 1] > 0) == pytest.approx(expected, abs=0.02)


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("short", "one value per vertex"),
        ("negative", "non-negative"),
        ("nan", "finite"),
        ("zero", "zero everywhere"),
        ("callable-shape", "one value per point"),
        ("callable-negative", "non-negative"),
    ],
)
def test_bad_densities(spot_setup, kind, message):
    surface, quadrature, projector = spot_setup
    n_v = len(surface.vertices)
    density = {
        "short": np.ones(5),
        "negative": -np.ones(n_v),
        "nan": np.full(n_v, np.nan),
        "zero": np.zeros(n_v),
        "callable-shape": lambda p: np.ones(3),
        "callable-negative": lambda p: -np.ones(len(p)),
    }[kind]
    with pytest.raises(ValueError, match=message):
        density_masses(density, surface, quadrature, projector)


def test_image_density_dark_is_dense(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    image = np.tile(np.linspace(0, 1, 64), (32, 1))  # black at x = 0, white at x = 1
    path = tmp_path / "ramp.png"
    plt.imsave(path, image, cmap="gray")
    density = image_density(path)
    values = density(np.array([[0.0, 0.5, 0], [0.5, 0.5, 0], [1.0, 0.5, 0]]))
    np.testing.assert_allclose(values, [1.0, 0.5, 0.0], atol=0.03)
    broken = tmp_path / "bad.png"
    broken.write_text("no image")
    with pytest.raises(ValueError, match="could not read an image"):
        image_density(broken)
    with pytest.raises(FileNotFoundError, match="not found"):
        image_density(tmp_path / "missing.png")


def test_cli_density_errors(tmp_path, capsys):
    out = tmp_path / "o.npz"
    short = tmp_path / "short.npy"
    np.save(short, np.ones(7))
    cases = [
        (["-n", "100", "--density", str(short)], "one value per vertex"),
        (["-n", "100", "--density", str(tmp_path / "none.npy")], "density file not found"),
        (["-n", "100", "--density-image", str(tmp_path / "none.png")], "applies to --square only"),
        (["--square", "-n", "100", "--density-image", str(tmp_path / "none.png")], "density image not found"),
    ]
    for args, message in cases:
        assert main(["sample", *args, "-o", str(out), "-q"]) == 1
        err = capsys.readouterr().err.strip()
        assert message in err and err.count("\n") == 0
        assert not out.exists()


def test_density_from_a_ply_vertex_property(tmp_path, capsys):
    import trimesh
    from trimesh.exchange.ply import export_ply

    from surfwbn.exchange import load_samples, load_vertex_attribute

    mesh = trimesh.creation.icosphere(subdivisions=3)
    mesh.vertex_attributes["weight"] = np.where(mesh.vertices[:, 2] > 0, 3.0, 1.0)
    path = tmp_path / "sphere.ply"
    path.write_bytes(export_ply(mesh, vertex_normal=False, include_attributes=True))
    np.testing.assert_array_equal(load_vertex_attribute(path, "weight"), mesh.vertex_attributes["weight"])
    out = tmp_path / "o.npz"
    assert main(["sample", str(path), "-n", "400", "--density", "weight", "-o", str(out), "-q"]) == 0
    upper = np.mean(load_samples(out).points[:, 2] > 0)
    assert upper == pytest.approx(0.75, abs=0.03)
    assert main(["sample", str(path), "-n", "400", "--density", "nothing", "-o", str(out), "-q"]) == 1
    assert "no vertex property 'nothing' (it has: weight)" in capsys.readouterr().err


def test_per_point_density_of_a_cloud_follows_the_input_order_through_duplicates():
    # a sphere cloud whose first points are repeated: the density, given per input point,
    # is 1 on the upper half and 0 below; dropping the copies must not shift it
    from surfwbn.pointcloud import make_point_surface

    rng = np.random.default_rng(0)
    points = rng.normal(size=(6000, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    cloud_input = np.vstack([points[:500], points])  # 500 exact duplicates in front
    density = (cloud_input[:, 2] > 0).astype(float)
    cloud = make_point_surface(cloud_input, cloud_input)
    assert cloud.duplicates_removed == 500 and cloud.source_size == 6500
    result = surfwbn.sample(cloud, 300, seed=0, density=density, max_iter=10)
    assert result.points[:, 2].min() > -0.1  # every sample on the dense half
    with pytest.raises(ValueError, match=r"one value per input point \(6500\)"):
        surfwbn.sample(cloud, 300, seed=0, density=density[:-1], max_iter=1)
