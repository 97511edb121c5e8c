import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from surfwbn.apps.reconstruction import poisson_reconstruct
from surfwbn.cli import main

from .conftest import distance_to_mesh


def _sphere(n, seed=0):
    points = np.random.default_rng(seed).normal(size=(n, 3))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


def test_poisson_of_a_sphere_is_one_closed_piece_on_it():
    points = _sphere(3000)
    mesh = poisson_reconstruct(points, points, depth=6, density_cut=0.0)
    radius = np.linalg.norm(mesh.vertices, axis=1)
    assert np.abs(radius - 1).max() < 0.05
    assert mesh.components == 1 and mesh.watertight


def test_far_pieces_and_small_components_are_trimmed():
    points = _sphere(3000)
    mesh = poisson_reconstruct(points, points, depth=6)
    # every face near the data; no piece below 1 % of the area
    spacing = cKDTree(points).query(points, k=2)[0][:, 1].mean()
    centroids = mesh.vertices[mesh.faces].mean(axis=1)
    assert cKDTree(points).query(centroids)[0].max() <= 4 * spacing
    assert mesh.components == 1


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"depth": 0}, "depth must be"),
        ({"density_cut": -1.0}, "density_cut must be a finite number >= 0"),
        ({"density_cut": float("nan")}, "density_cut"),
        ({"min_component": -1}, "min"),
    ],
)
def test_bad_settings(options, message):
    points = _sphere(100)
    with pytest.raises(ValueError, match=message):
        poisson_reconstruct(points, points, **options)


@pytest.fixture(scope="module")
def noisy_cloud(tmp_path_factory):
    from data_gen.scans import make_scan, write_scan
    from surfwbn.exchange import bundled_mesh_path, load_surface

    spot = load_surface(bundled_mesh_path())
    path = tmp_path_factory.mktemp("scan") / "noisy.ply"
    return write_scan(path, make_scan(spot.vertices, spot.faces, 3000, noise=0.005, seed=0)), spot


def test_reconstruct_command_end_to_end(tmp_path, noisy_cloud, capsys):
    from surfwbn.exchange import load_samples, load_surface

    scan, spot = noisy_cloud
    out, kept = tmp_path / "mesh.ply", tmp_path / "samples.ply"
    args = [
        "reconstruct",
        str(scan),
        "-n",
        "300",
        "-o",
        str(out),
        "--depth",
        "6",
        "--keep-samples",
        str(kept),
    ]
    assert main(args) == 0
    mesh = load_surface(out)
    assert len(mesh.faces) > 100 and load_samples(kept).points.shape == (300, 3)
    # the mesh lies near the true surface (within a few noise levels of 0.5 % of the diagonal)
    diagonal = np.linalg.norm(np.ptp(spot.vertices, axis=0))
    assert np.median(distance_to_mesh(spot, mesh.vertices)) < 0.01 * diagonal
    captured = capsys.readouterr()
    assert "faces in" in captured.out and "sampling" in captured.out and "poisson" in captured.out
    # a closed scan: the density trimming leaves Poisson's closed surface closed (a stray
    # bubble may go as a small piece), and the summary says what went
    assert "low density" not in captured.out and ", watertight ->" in captured.out
    assert "nothing trimmed" in captured.out or "in small pieces)" in captured.out
    assert trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).is_watertight


@pytest.mark.slow
def test_reconstruct_samples_a_mesh_first(tmp_path, capsys):
    from surfwbn.exchange import bundled_mesh_path

    out = tmp_path / "mesh.ply"
    assert main(["reconstruct", str(bundled_mesh_path()), "-n", "300", "-o", str(out), "--depth", "5"]) == 0
    assert "sampled into a point cloud of 20000 points first" in capsys.readouterr().err
    assert out.is_file()


def test_reconstruct_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "mesh.ply"
    np.savetxt(tmp_path / "cloud.xyz", _sphere(2000))
    capsys.readouterr()
    for args, message in [
        (["-n", "300", "-o", str(tmp_path / "mesh.txt")], "unknown mesh extension"),
        (["-n", "300", "-o", str(tmp_path / "missing" / "mesh.ply")], "folder does not exist"),
        (["-n", "600", "-o", str(out)], "fewer than 4 N"),
        (["-n", "300", "-o", str(out), "--depth", "0"], "depth must lie"),
        (["-n", "300", "-o", str(out), "--trim", "-1"], "--trim must be a finite number >= 0"),
    ]:
        assert main(["reconstruct", str(tmp_path / "cloud.xyz"), *args, "-q"]) == 1
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.xyz"]


def _scan(vertices, faces, **options):
    from data_gen.scans import make_scan

    # 12,000 points with noise 0.5 % of the diagonal: small enough for depth 6 in a second
    return make_scan(vertices, faces, 12000, noise=0.005, seed=0, **options)


def _border(mesh) -> tuple[int, np.ndarray]:
    """The number of boundary loops of a reconstruction and its boundary vertices."""
    loops = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).outline().entities
    border = np.unique(np.concatenate([loop.points for loop in loops])) if len(loops) else np.zeros(0, int)
    return len(loops), mesh.vertices[border]


def test_a_noisy_closed_scan_reconstructs_watertight_by_default(spot):
    scan = _scan(spot.vertices, spot.faces)
    mesh = poisson_reconstruct(scan.points, scan.normals, depth=6)
    assert trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).is_watertight and mesh.watertight
    assert mesh.trimmed_faces == 0 and mesh.trim_summary() == "nothing trimmed"
    assert len(mesh.faces) == mesh.raw_faces and mesh.components == 1


def test_an_open_scan_is_trimmed_where_its_data_ends(spot):
    from data_gen.meshes import bumpy_plane

    for (vertices, faces), holes in [((spot.vertices, spot.faces), 2), (bumpy_plane(), 0)]:
        scan = _scan(vertices, faces, holes=holes, hole_radius=0.08)
        tree = cKDTree(scan.points)
        spacing = tree.query(scan.points, k=2)[0][:, 1].mean()
        trimmed = poisson_reconstruct(scan.points, scan.normals, depth=6)
        untrimmed = poisson_reconstruct(scan.points, scan.normals, depth=6, density_cut=0)
        assert trimmed.trimmed["density"] > 0 and not trimmed.watertight
        assert trimmed.trim_summary().startswith(f"trimmed {trimmed.trimmed_faces} faces (")
        # one boundary loop per hole (the plane: its outline), near the data's edge: the
        # distance trimming alone leaves a skin about four spacings wide over the hole
        loops, border = _border(trimmed)
        assert loops == max(holes, 1)
        edge, skin = np.median(tree.query(border)[0]), np.median(tree.query(_border(untrimmed)[1])[0])
        assert skin > 3 * spacing and edge < 0.75 * skin
        assert len(trimmed.faces) < len(untrimmed.faces)
    # the plane's area comes out within a few per cent of the truth (the skin adds ~13 %)
    truth = trimesh.Trimesh(*bumpy_plane(), process=False).area
    assert abs(trimesh.Trimesh(trimmed.vertices, trimmed.faces, process=False).area - truth) < 0.08 * truth


@pytest.mark.parametrize("seed", [0, 1])
def test_normals_of_a_noisy_thin_slab_stay_on_their_side(seed):
    from data_gen.meshes import thin_shell
    from data_gen.scans import make_scan
    from surfwbn.pointcloud import estimate_normals

    # a slab 0.055 thick under 20,000 points with noise 0.4 % of the diagonal: the 60-point
    # plane fits a noisy scan gets reach across it, and an orientation spread over their
    # graph turned one whole side inwards (9332 and 9401 of the points at seeds 0 and 1)
    vertices, faces = thin_shell(1.0, 0.055, 16)
    scan = make_scan(vertices, faces, 20000, noise=0.004, seed=seed)
    normals = estimate_normals(scan.points, neighbours=60)
    slab = trimesh.Trimesh(vertices, faces, process=False)
    _, _, face = trimesh.proximity.closest_point(slab, scan.points)
    inward = np.einsum("ij,ij->i", normals, slab.face_normals[face]) < 0
    assert inward.mean() < 0.01


@pytest.mark.slow
def test_the_noisy_bunny_reconstructs_whole_ears_included(tmp_path, bunny):
    from PIL import Image

    from data_gen.scans import make_scan, write_scan
    from surfwbn.exchange import load_surface

    # noise 0.5 % of the diagonal, 4000 samples, no density trimming: the flipped patch of
    # normals on the back ear once tore it open (a boundary loop there) and cut its tip
    scan = write_scan(
        tmp_path / "scan.ply", make_scan(bunny.vertices, bunny.faces, 40000, noise=0.005, seed=0)
    )
    out, picture = tmp_path / "mesh.ply", tmp_path / "side.png"
    args = ["reconstruct", str(scan), "-n", "4000", "-o", str(out), "--trim", "0", "--png", str(picture)]
    assert main([*args, "--view", "side", "-q"]) == 0
    mesh = load_surface(out)
    rebuilt = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    assert rebuilt.is_watertight and len(rebuilt.outline().entities) == 0
    # every part of the truth is covered, the ears' tips most of all (once 2.9 % of the
    # diagonal away from the reconstruction; now 1.2 %)
    diagonal = np.linalg.norm(np.ptp(bunny.vertices, axis=0))
    truth = trimesh.Trimesh(bunny.vertices, bunny.faces, process=False)
    points, _ = trimesh.sample.sample_surface(truth, 50000, seed=2)
    _, gap, _ = trimesh.proximity.closest_point(rebuilt, points)
    ears = points[:, 1] > np.percentile(points[:, 1], 90)
    assert gap[ears].max() < 0.02 * diagonal and np.percentile(gap, 99) < 0.01 * diagonal
    # the picture shows the whole shape: nothing of it on the picture's edges
    image = np.asarray(Image.open(picture).convert("RGB")).astype(int)
    scene = image[int(0.1 * len(image)) :]  # below the title
    edges = np.concatenate([scene[-1], scene[:, 0], scene[:, -1]])
    assert (edges.min(axis=-1) > 245).all()


def test_reconstruct_samples_with_the_fast_settings_unless_asked():
    from surfwbn.cli import _build_parser
    from surfwbn.cli._common import config_from_args
    from surfwbn.sampler import FAST_CONFIG, SamplerConfig

    parser = _build_parser()
    base = ["reconstruct", "scan.ply", "-n", "4000", "-o", "mesh.ply"]
    assert config_from_args(parser.parse_args(base)) == FAST_CONFIG
    assert config_from_args(parser.parse_args([*base, "--quality", "default"])) == SamplerConfig()
    assert config_from_args(parser.parse_args([*base, "--max-iter", "12"])).max_iter == 12
