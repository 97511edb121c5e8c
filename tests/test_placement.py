import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from surfwbn.apps.placement import (
    PAPER_RELATIVE_RADIUS,
    instance_geometry,
    overlap_ratios,
    place_objects,
    random_tangent_frames,
    separate_objects,
)
from surfwbn.cli import main
from surfwbn.exchange import bundled_mesh_path, load_surface
from surfwbn.mesh.surface import unit_square
from surfwbn.sampler import SamplerConfig
from tests.conftest import distance_to_mesh


def test_random_tangent_frames_are_orthonormal_and_right_handed():
    rng = np.random.default_rng(0)
    normals = rng.normal(size=(500, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    normals[:3] = np.eye(3)  # axis-aligned normals too
    tangents, bitangents = random_tangent_frames(normals, seed=1)
    frames = np.stack([tangents, bitangents, normals], axis=1)
    np.testing.assert_allclose(
        frames @ frames.transpose(0, 2, 1), np.tile(np.eye(3), (500, 1, 1)), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(frames), 1.0)
    again, _ = random_tangent_frames(normals, seed=1)
    np.testing.assert_array_equal(tangents, again)


def test_overlap_ratios_of_a_known_layout():
    points = np.array([[0.0, 0, 0], [1.0, 0, 0], [3.0, 0, 0]])
    ratios = overlap_ratios(points, np.array([0, 1, 1]), np.array([1.0, 0.5]))
    np.testing.assert_allclose(ratios, [[np.inf, 1 / 1.5], [1 / 1.5, 2.0]])


@pytest.fixture(scope="module")
def spot_placement(spot):
    return spot, place_objects(spot, [20, 100, 100], seed=0)


def test_placement_on_a_mesh(spot_placement):
    surface, placed = spot_placement
    assert np.bincount(placed.classes).tolist() == [20, 100, 100]
    scale = np.sqrt(surface.area)
    assert distance_to_mesh(surface, placed.points).max() < 1e-9 * scale
    # fewer objects, larger objects: r_c proportional to 1 / sqrt(n_c)
    np.testing.assert_allclose(placed.class_radii[0] / placed.class_radii[1], np.sqrt(5))
    np.testing.assert_allclose(placed.radii, 0.5 * placed.class_radii[placed.classes])
    # objects of relative radius 0.5 overlap none of any class, after a separation that
    # moved few of them; the normals and faces follow the moved objects
    ratios = overlap_ratios(placed.points, placed.classes, placed.class_radii)
    assert ratios.min() >= PAPER_RELATIVE_RADIUS
    assert placed.separation.overlapping_after == 0
    assert placed.separation.moved <= 0.1 * len(placed.points)
    unmoved = np.all(placed.points == placed.result.points, axis=1)
    assert unmoved.sum() == len(placed.points) - placed.separation.moved
    np.testing.assert_allclose(placed.normals, surface.face_normals[placed.face_index], atol=1e-12)


def test_separation_moves_only_overlapping_objects():
    rng = np.random.default_rng(0)
    points = np.column_stack([0.1 + 0.8 * rng.random((150, 2)), np.zeros(150)])
    normals = np.tile([0.0, 0.0, 1.0], (150, 1))
    radii = np.full(150, 0.02)
    points[1] = points[0] + [0.001, 0, 0]  # a nearly coincident pair
    points[3] = points[2]  # and an exactly coincident one
    separated = separate_objects(unit_square(), points, normals, radii)
    distance, _ = cKDTree(separated.points).query(separated.points, k=2)
    assert separated.overlapping_after == 0 and distance[:, 1].min() >= 0.04
    before, _ = cKDTree(points).query(points, k=2)
    untouched = before[:, 1] >= 0.04 + 0.02 * 2  # clear of every other, with room to spare
    np.testing.assert_array_equal(separated.points[untouched], points[untouched])
    assert np.all(separated.points[:, 2] == 0)
    assert separated.overlapping_before >= 4 and separated.moved >= 4


def test_placement_on_the_square_keeps_the_paper_relative_radius():
    # the Fig. 1 setting, smaller: objects of relative radius 0.5 of different classes do not overlap
    placed = place_objects(unit_square(), [16, 64, 256], seed=0)
    ratios = overlap_ratios(placed.points, placed.classes, placed.class_radii)
    assert ratios[~np.eye(3, dtype=bool)].min() >= PAPER_RELATIVE_RADIUS


@pytest.mark.slow
def test_figure_one_sizes_on_the_square():
    placed = place_objects(unit_square(), [62, 250, 1000], seed=0)
    ratios = overlap_ratios(placed.points, placed.classes, placed.class_radii)
    assert ratios[~np.eye(3, dtype=bool)].min() >= PAPER_RELATIVE_RADIUS


@pytest.mark.slow
def test_figure_fifteen_counts_on_spot(spot):
    placed = place_objects(spot, [200, 1000, 1000], seed=0)
    assert np.bincount(placed.classes).tolist() == [200, 1000, 1000]
    assert distance_to_mesh(spot, placed.points).max() < 1e-9 * np.sqrt(spot.area)
    ratios = overlap_ratios(placed.points, placed.classes, placed.class_radii)
    assert ratios.min() >= PAPER_RELATIVE_RADIUS


def test_instances_are_scaled_and_stood_on_the_normal(spot_placement):
    _, placed = spot_placement
    # a unit cone standing on z = 0: apex at height 2, base radius 1 (made off-centre and scaled)
    cone = trimesh.creation.cone(radius=3.0, height=6.0, sections=16)
    vertices, faces, owner = instance_geometry(placed, [(cone.vertices + [5, 5, 5], cone.faces)] * 3)
    assert len(vertices) == len(placed.points) * len(cone.vertices)
    assert len(faces) == len(placed.points) * len(cone.faces)
    for index in (0, 25, 150):
        mine = vertices[owner == index]
        along = (mine - placed.points[index]) @ placed.normals[index]
        across = np.linalg.norm(mine - placed.points[index] - along[:, None] * placed.normals[index], axis=1)
        assert along.min() == pytest.approx(0, abs=1e-12)
        assert along.max() == pytest.approx(2 * placed.radii[index])
        assert across.max() == pytest.approx(placed.radii[index])
    with pytest.raises(ValueError, match="one instance mesh per class"):
        instance_geometry(placed, [(cone.vertices, cone.faces)])


@pytest.fixture()
def tetrahedron(tmp_path):
    path = tmp_path / "tet.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 2\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    return path


def test_place_command_writes_arrays_scene_and_picture(tmp_path, tetrahedron):
    import matplotlib.image

    out, scene, png = tmp_path / "placed.npz", tmp_path / "scene.ply", tmp_path / "placed.png"
    instances = ",".join([str(tetrahedron)] * 2)
    args = ["place", str(bundled_mesh_path()), "-n", "10,40", "-o", str(out), "--max-iter", "10", "-q"]
    assert main(args + ["--instances", instances, "--out-scene", str(scene), "--png", str(png)]) == 0
    with np.load(out) as data:
        assert np.bincount(data["classes"]).tolist() == [10, 40]
        for name in ("points", "normals", "tangents", "bitangents"):
            assert data[name].shape == (50, 3)
        np.testing.assert_allclose(np.einsum("ij,ij->i", data["tangents"], data["normals"]), 0, atol=1e-12)
        assert data["radius"][0] > data["radius"][-1] > 0
    mesh = trimesh.load(scene, process=False)
    surface = load_surface(bundled_mesh_path())
    assert len(mesh.vertices) == len(surface.vertices) + 50 * 4
    assert len(mesh.faces) == len(surface.faces) + 50 * 4
    picture = matplotlib.image.imread(png)[..., :3]
    assert 0.01 < (picture.min(axis=2) < 0.9).mean() < 0.9


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--instances", "{tet},{tet},{tet}"], "names 3 meshes for 2 classes"),
        (["--instances", "{tet},{broken}"], "broken.obj: the file has neither faces nor points"),
        (["--instances", "{tet},{missing}"], "mesh file not found"),
        (["--instances", "{tet},{tet}"], "--instances and --out-scene go together"),
    ],
)
def test_place_bad_instances_write_nothing(tmp_path, tetrahedron, capsys, extra, message):
    broken = tmp_path / "broken.obj"
    broken.write_bytes(b"\x00\x01garbage\xff")
    names = {"tet": tetrahedron, "broken": broken, "missing": tmp_path / "missing.obj"}
    extra = [part.format(**names) for part in extra]
    if "go together" not in message:
        extra += ["--out-scene", str(tmp_path / "scene.ply")]
    out = tmp_path / "placed.npz"
    args = ["place", str(bundled_mesh_path()), "--classes", "10,40", "-o", str(out), "-q"] + extra
    assert main(args) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("surfwbn place: error:")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.obj", "tet.obj"]


def test_place_takes_n_like_sample_and_still_reads_classes(tmp_path):
    # -n is the count option of every command; --classes, its older name, gives the same placement
    outputs = []
    for option in ("-n", "--classes"):
        out = tmp_path / f"placed{len(outputs)}.npz"
        argv = ["place", str(bundled_mesh_path()), option, "6,12", "-o", str(out), "--max-iter", "3", "-q"]
        assert main(argv) == 0
        with np.load(out) as data:
            outputs.append({name: data[name] for name in ("classes", "points", "tangents")})
    assert np.bincount(outputs[0]["classes"]).tolist() == [6, 12]
    for name in outputs[0]:
        np.testing.assert_array_equal(outputs[0][name], outputs[1][name])


def test_place_objects_default_seed_repeats_and_a_bad_seed_is_named():
    config = SamplerConfig(max_iter=3)
    first, second = (place_objects(unit_square(), [4, 8], config=config) for _ in range(2))
    np.testing.assert_array_equal(first.points, second.points)
    np.testing.assert_array_equal(first.tangents, second.tangents)
    with pytest.raises(
        ValueError, match=r"^seed must be None, a non-negative integer or a numpy Generator, got -1$"
    ):
        place_objects(unit_square(), [4, 8], config=config, seed=-1)
