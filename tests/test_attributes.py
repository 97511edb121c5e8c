"""Attributes on the samples: barycentric coordinates, vertex values interpolated, the mesh's colours."""

from __future__ import annotations

import numpy as np
import pytest

import surfwbn
from data_gen import coloured
from surfwbn.exchange import load_samples
from surfwbn.mesh.attributes import SurfaceColours, barycentric_coordinates, texture_colours

trimesh = pytest.importorskip("trimesh")

# 8-bit levels: a sample's texture colour against the colour the texture has at its position
# (measured at most 1.7, at the texture's border where the edge texels hold, over seeds 0-3),
# and the mean colour of 1000 samples against the texture at 100,000 random surface points
# (measured at most 0.64 over seeds 0-3)
PER_SAMPLE_LEVELS = 3.0
MEAN_LEVELS = 2.0
FACTOR = (1.0, 0.75, 1.0)


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    """The coloured spheres of data_gen.coloured: a GLB with a PBR texture, an OBJ with MTL, PLYs."""
    folder = tmp_path_factory.mktemp("coloured")
    return {
        "glb": coloured.write_textured(folder / "sphere.glb", factor=FACTOR),
        "obj": coloured.write_textured(folder / "sphere.obj"),
        "vertex": coloured.write_coloured_ply(folder / "vertex.ply"),
        "face": coloured.write_coloured_ply(folder / "face.ply", per_face=True),
    }


@pytest.fixture(scope="module")
def glb_samples(assets):
    return surfwbn.sample(assets["glb"], 1000, seed=0)


@pytest.fixture(scope="module")
def sphere_samples():
    ball = trimesh.creation.icosphere(subdivisions=2)
    return surfwbn.sample((np.asarray(ball.vertices), np.asarray(ball.faces)), 300, seed=1, max_iter=4)


# -- barycentric coordinates and interpolation -----------------------------------------------------


def test_barycentric_coordinates_rebuild_the_samples(sphere_samples):
    result = sphere_samples
    weights = result.barycentric
    assert weights.shape == (result.n, 3) and weights.min() >= 0
    np.testing.assert_allclose(weights.sum(axis=1), 1, atol=1e-12)
    corners = result.surface.vertices[result.surface.faces[result.face_index]]
    np.testing.assert_allclose(np.einsum("nk,nkj->nj", weights, corners), result.points, atol=1e-12)


def test_barycentric_of_a_point_off_its_face_is_clipped_into_it():
    corners = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]] * 3)
    points = np.array([[0.2, 0.3, 0.5], [-0.5, 0.5, 0.0], [2.0, 2.0, 0.0]])  # above, beside, beyond
    weights = barycentric_coordinates(corners, points)
    np.testing.assert_allclose(weights[0], [0.5, 0.2, 0.3])
    np.testing.assert_allclose(weights[1], [2 / 3, 0.0, 1 / 3])
    np.testing.assert_allclose(weights[2], [0.0, 0.5, 0.5])


def test_interpolate_reproduces_linear_fields_of_any_shape(sphere_samples):
    result = sphere_samples
    vertices = result.surface.vertices
    np.testing.assert_allclose(result.interpolate(vertices), result.points, atol=1e-12)
    # a (n_v, 2, 3) field linear in the position, and integer values
    field = np.stack([2 * vertices + 1, -vertices], axis=1)
    np.testing.assert_allclose(
        result.interpolate(field), np.stack([2 * result.points + 1, -result.points], 1)
    )
    ones = result.interpolate(np.ones(len(vertices), dtype=np.int32))
    assert ones.dtype == np.float64 and np.allclose(ones, 1)


def test_interpolate_follows_the_input_faces_past_dropped_ones():
    # a degenerate first face is dropped: face_index still counts it, interpolate must too
    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0]])
    F = np.array([[0, 1, 4], [0, 1, 2], [0, 2, 3]])  # face 0 is collinear
    result = surfwbn.sample((V, F), 40, seed=0, max_iter=2)
    assert result.dropped_faces == 1 and set(result.face_index) <= {1, 2}
    np.testing.assert_allclose(result.interpolate(V[:, :2]), result.points[:, :2], atol=1e-12)


def test_interpolate_errors_are_one_line(sphere_samples):
    n_v = len(sphere_samples.surface.vertices)
    with pytest.raises(ValueError, match=rf"one row per vertex of the mesh \({n_v}\), got shape \(5,\)"):
        sphere_samples.interpolate(np.zeros(5))
    with pytest.raises(ValueError, match=r"got shape \(\)"):
        sphere_samples.interpolate(1.0)
    with pytest.raises(TypeError, match=r"values must be real numbers"):
        sphere_samples.interpolate(np.array(["a"] * n_v))


def test_a_point_cloud_has_no_barycentric_coordinates():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(600, 3))
    points /= np.linalg.norm(points, axis=1)[:, None]
    result = surfwbn.sample((points, points.copy()), 60, seed=0, max_iter=2)
    assert result.barycentric is None and result.colors is None
    with pytest.raises(ValueError, match=r"interpolate needs samples of a mesh: .*point cloud"):
        result.interpolate(np.zeros(600))


# -- colours ------------------------------------------------------------------------------------


def _texture_at_position(points: np.ndarray, factor=(1.0, 1.0, 1.0)) -> np.ndarray:
    # what data_gen.coloured's texture holds at a point: red (1 + x) / 2, green (1 + z) / 2
    return np.column_stack([(1 + points[:, 0]) / 2 * factor[0], (1 + points[:, 2]) / 2 * factor[1]])


def _texture_mean_at_random_points(path, factor, seed: int) -> np.ndarray:
    # the base-colour texture read at area-uniform random points, with trimesh's own texel
    # lookup (nearest), times the factor: an estimate independent of surfwbn's reading
    mesh = trimesh.load(path, force="mesh", process=False)
    points, faces = trimesh.sample.sample_surface(mesh, 100_000, seed=seed)
    weights = trimesh.triangles.points_to_barycentric(mesh.triangles[faces], points)
    uv = np.einsum("nk,nkj->nj", weights, mesh.visual.uv[mesh.faces[faces]])
    material = mesh.visual.material
    image = getattr(material, "baseColorTexture", None) or material.image
    return (trimesh.visual.color.uv_to_color(uv, image)[:, :3] * np.asarray(factor)).mean(axis=0)


@pytest.mark.parametrize("kind", ["glb", "obj"])
def test_texture_colours_match_the_texture(assets, glb_samples, kind):
    result = glb_samples if kind == "glb" else surfwbn.sample(assets[kind], 1000, seed=0)
    factor = FACTOR if kind == "glb" else (1.0, 1.0, 1.0)
    assert result.surface.colours.kind == "texture" and result.colors.shape == (result.n, 3)
    assert len(result.surface.colours.images) == 1
    # every sample: red and green as the position says (a flipped or shifted texture fails)
    stored = np.round(255 * np.asarray(factor)) / 255  # the GLB keeps an 8-bit factor
    error = 255 * np.abs(result.colors[:, :2] - _texture_at_position(result.points, stored))
    assert error.max() < PER_SAMPLE_LEVELS
    # the mean colour, blue's pattern and the factor included
    reference = _texture_mean_at_random_points(assets[kind], stored, seed=7)
    assert np.abs(255 * result.colors.mean(axis=0) - reference).max() < MEAN_LEVELS
    assert result.settings()["colors"] == "mesh texture colours"


def test_vertex_and_face_colours(assets):
    vertex = surfwbn.sample(assets["vertex"], 400, seed=0, max_iter=4)
    assert vertex.surface.colours.kind == "vertex"
    assert 255 * np.abs(vertex.colors - (1 + vertex.points) / 2).max() <= 0.5 + 1e-9  # 8-bit vertices
    face = surfwbn.sample(assets["face"], 400, seed=0, max_iter=4)
    assert face.surface.colours.kind == "face"
    faces = face.surface.faces[np.searchsorted(face.surface.source_face, face.face_index)]
    centroids = face.surface.vertices[faces].mean(axis=1)
    np.testing.assert_array_equal(np.round(255 * face.colors), np.round(255 * (1 + centroids) / 2))


def test_library_meshes_carry_their_colours(assets):
    path_result = surfwbn.sample(assets["vertex"], 200, seed=2, max_iter=3)
    loaded = trimesh.load(assets["vertex"], process=False)
    np.testing.assert_allclose(surfwbn.sample(loaded, 200, seed=2, max_iter=3).colors, path_result.colors)
    scene = trimesh.load(assets["glb"], process=False)  # a Scene: merged, texture kept
    assert isinstance(scene, trimesh.Scene)
    assert surfwbn.as_surface(scene).colours.kind == "texture"
    o3d = pytest.importorskip("open3d")
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(loaded.vertices), o3d.utility.Vector3iVector(loaded.faces)
    )
    mesh.vertex_colors = o3d.utility.Vector3dVector(loaded.visual.vertex_colors[:, :3] / 255.0)
    np.testing.assert_allclose(surfwbn.sample(mesh, 200, seed=2, max_iter=3).colors, path_result.colors)
    pyvista = pytest.importorskip("pyvista")
    poly = pyvista.PolyData(
        np.asarray(loaded.vertices), np.column_stack([np.full(len(loaded.faces), 3), loaded.faces])
    )
    poly.point_data["RGB"] = np.asarray(loaded.visual.vertex_colors[:, :3])
    np.testing.assert_allclose(surfwbn.sample(poly, 200, seed=2, max_iter=3).colors, path_result.colors)


def test_meshes_without_colours_have_none(spot):
    assert spot.colours is None
    result = surfwbn.sample(surfwbn.unit_square(), 30, seed=0, max_iter=1)
    assert result.colors is None and "colors" not in result.settings()


def test_colours_go_into_other_libraries_and_files(glb_samples, tmp_path):
    rgb8 = np.round(255 * glb_samples.colors).astype(np.uint8)
    np.testing.assert_array_equal(glb_samples.to_trimesh().colors[:, :3], rgb8)
    o3d = pytest.importorskip("open3d")
    np.testing.assert_allclose(np.asarray(glb_samples.to_open3d().colors), rgb8 / 255.0)
    np.testing.assert_allclose(glb_samples.to_open3d(tensor=True).point.colors.numpy(), rgb8 / 255.0)
    pytest.importorskip("pyvista")
    np.testing.assert_array_equal(glb_samples.to_pyvista().point_data["RGB"], rgb8)
    for suffix in (".npz", ".ply", ".csv", ".pcd", ".vtp"):
        back = load_samples(glb_samples.save(tmp_path / f"s{suffix}"))
        np.testing.assert_array_equal(back.colors, rgb8, err_msg=suffix)
    legacy = o3d.io.read_point_cloud(str(tmp_path / "s.ply"))
    np.testing.assert_allclose(np.asarray(legacy.colors), rgb8 / 255.0)


def test_sample_command_writes_the_mesh_colours(assets, glb_samples, tmp_path, capsys):
    from surfwbn.cli import main

    out = tmp_path / "s.ply"
    assert main(["sample", str(assets["glb"]), "-n", "1000", "-o", str(out), "-q"]) == 0
    back = load_samples(out)
    np.testing.assert_allclose(back.points, glb_samples.points)
    np.testing.assert_array_equal(back.colors, np.round(255 * glb_samples.colors).astype(np.uint8))


def test_texture_lookup_is_bilinear_between_texel_centres():
    image = np.zeros((2, 2, 3), dtype=np.uint8)
    image[0, 0] = image[1, 1] = 255  # top left and bottom right white
    centres = np.array([[0.25, 0.75], [0.75, 0.25], [0.75, 0.75], [0.5, 0.5], [0.0, 1.0], [1.25, 0.75]])
    np.testing.assert_allclose(texture_colours(image, centres)[:, 0], [1, 1, 0, 0.5, 1, 1])


def test_the_parts_of_a_scene_keep_their_own_colours(tmp_path):
    # a textured sphere, a sphere with a plain red texture, a vertex-coloured one and one
    # without colours (white), in one GLB: trimesh's own merge packs the textures into one
    # atlas and blurs the small one; each part here keeps its texture
    from PIL import Image

    vertices, faces, uv, image = coloured.textured_sphere(2)
    red = np.zeros((8, 8, 3), dtype=np.uint8)
    red[..., 0] = 200

    def part(shift, visual=None):
        mesh = trimesh.Trimesh(vertices + [3.0 * shift, 0, 0], faces, process=False)
        if visual is not None:
            mesh.visual = visual
        return mesh

    def textured(pixels):
        material = trimesh.visual.material.PBRMaterial(baseColorTexture=Image.fromarray(pixels))
        return trimesh.visual.TextureVisuals(uv=uv, material=material)

    colours = np.column_stack([np.round(255 * (1 + vertices) / 2), np.full(len(vertices), 255)]).astype(
        np.uint8
    )
    scene = trimesh.Scene(
        [
            part(0, textured(image)),
            part(1, textured(red)),
            part(2, trimesh.visual.ColorVisuals(vertex_colors=colours)),
            part(3),
        ]
    )
    path = tmp_path / "parts.glb"
    path.write_bytes(scene.export(file_type="glb"))
    result = surfwbn.sample(path, 1200, seed=0, max_iter=6)
    assert result.surface.colours.kind == "mixed"
    which = np.round(result.points[:, 0] / 3).astype(int)
    assert np.bincount(which).min() > 200
    local = result.points - np.column_stack([3.0 * which, 0 * which, 0 * which])
    first = which == 0
    assert (
        255 * np.abs(result.colors[first, :2] - _texture_at_position(local[first])).max() < PER_SAMPLE_LEVELS
    )
    np.testing.assert_allclose(result.colors[which == 1], [[200 / 255, 0, 0]] * (which == 1).sum())
    assert 255 * np.abs(result.colors[which == 2] - (1 + local[which == 2]) / 2).max() < PER_SAMPLE_LEVELS
    np.testing.assert_array_equal(result.colors[which == 3], 1.0)


def test_bad_colours_are_refused():
    V, F = np.eye(3), np.array([[0, 1, 2]])
    with pytest.raises(ValueError, match=r"vertex colours must have shape \(3, 3\), got \(2, 3\)"):
        surfwbn.make_surface(V, F, colours=SurfaceColours(vertex=np.zeros((2, 3))))
    with pytest.raises(ValueError, match=r"face colours must be RGB in \[0, 1\]"):
        surfwbn.make_surface(V, F, colours=SurfaceColours(face=np.full((1, 3), 2.0)))
    with pytest.raises(ValueError, match=r"an \(h, w, 3\) uint8 image"):
        surfwbn.make_surface(V, F, colours=SurfaceColours(uv=np.zeros((3, 2)), images=(np.zeros((4, 4)),)))
    with pytest.raises(ValueError, match=r"face_image must name one of the 1 textures"):
        texture = np.zeros((2, 2, 3), dtype=np.uint8)
        surfwbn.make_surface(
            V, F, colours=SurfaceColours(uv=np.zeros((3, 2)), images=(texture,), face_image=np.array([1]))
        )
