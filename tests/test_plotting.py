"""Pictures of samples on a surface: size, framing, class colours, views, the matplotlib fallback."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from surfwbn.cli import main
from surfwbn.render import CLASS_COLOURS, VIEWS, render_samples_png, view_camera

from .conftest import pixels_near

SIZE = (360, 270)
#: How far (per channel, 0-255) a pixel may be from a class colour and count as it: the
#: shading of the spheres and the renderers' antialiasing
TOLERANCE = 40


def _read(path):
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"))


def _scene_part(image: np.ndarray) -> np.ndarray:
    # below the strip with the title and the legend (at most a fifth of the height here)
    return image[image.shape[0] // 5 :]


def _foreground(image: np.ndarray) -> np.ndarray:
    return image.min(axis=-1) < 235


@pytest.fixture(scope="module")
def samples(spot):
    """600 points on spot (even, seeded), their normals and two alternating classes."""
    import trimesh

    mesh = trimesh.Trimesh(spot.vertices, spot.faces, process=False)
    points, face = trimesh.sample.sample_surface_even(mesh, 600, seed=3)
    classes = np.arange(len(points)) % 2
    return points, mesh.face_normals[face], classes


@pytest.fixture(scope="module")
def pyvista_renders(tmp_path_factory):
    """Skip unless pyvista renders off screen here (VTK with EGL, OSMesa or a display)."""
    pytest.importorskip("pyvista")
    from surfwbn.render.pyvista_renderer import pyvista_image
    from surfwbn.render.scene import Scene

    scene = Scene(
        points=np.eye(3),
        colours=np.ones((3, 3)) * 0.5,
        radii=np.full(3, 0.1),
        normals=None,
        vertices=None,
        faces=None,
        cloud=None,
    )
    image = pyvista_image(scene, view_camera("front", np.zeros(3), np.ones(3)), (64, 64), required=False)
    if image is None:
        pytest.skip("pyvista cannot render off screen here")


def _render(path, spot, samples, **options):
    points, normals, classes = samples
    return render_samples_png(
        path,
        points,
        normals,
        classes=classes,
        vertices=spot.vertices,
        faces=spot.faces,
        **{"size": SIZE, **options},
    )


@pytest.mark.parametrize("renderer", ["pyvista", "matplotlib"])
def test_picture_size_framing_and_class_colours(tmp_path, spot, samples, renderer, request):
    if renderer == "pyvista":
        request.getfixturevalue("pyvista_renders")
    image = _read(_render(tmp_path / "a.png", spot, samples, renderer=renderer))
    assert image.shape == (SIZE[1], SIZE[0], 3)
    scene = _scene_part(image)
    covered = _foreground(scene)
    assert covered.mean() > 0.3  # the surface, not a few dots on white
    # tight: the object spans (almost) the whole frame in one direction
    rows, columns = np.flatnonzero(covered.any(axis=1)), np.flatnonzero(covered.any(axis=0))
    assert max(np.ptp(rows) / len(covered), np.ptp(columns) / covered.shape[1]) > 0.85
    for c in (0, 1):
        assert pixels_near(scene, CLASS_COLOURS[c], TOLERANCE) > 30, f"class {c}'s colour is missing"
    # the surface is light grey, not a colour map
    grey = (np.ptp(scene.astype(int), axis=-1) < 12) & (scene.min(axis=-1) > 120) & covered
    assert grey.sum() > 0.1 * covered.sum()


def test_one_class_has_no_second_colour(tmp_path, spot, samples):
    points, normals, _ = samples
    path = render_samples_png(
        tmp_path / "one.png", points, normals, vertices=spot.vertices, faces=spot.faces, size=SIZE
    )
    image = _read(path)
    assert (
        pixels_near(image, CLASS_COLOURS[0], TOLERANCE) > 30
        and pixels_near(image, CLASS_COLOURS[1], TOLERANCE) == 0
    )


@pytest.mark.parametrize("renderer", ["pyvista", "matplotlib"])
def test_each_view_gives_a_different_picture(tmp_path, spot, samples, renderer, request):
    if renderer == "pyvista":
        request.getfixturevalue("pyvista_renders")
    images = {
        view: _read(_render(tmp_path / f"{view}.png", spot, samples, view=view, renderer=renderer)).astype(
            int
        )
        for view in VIEWS
        if view != "auto"
    }
    names = list(images)
    for i, first in enumerate(names):
        for second in names[i + 1 :]:
            # pixels that changed clearly (front and back share a mirrored outline, not the content)
            differ = (np.abs(images[first] - images[second]).max(axis=-1) > 40).mean()
            assert differ > 0.05, f"{first} and {second} look the same"


def test_auto_view_turns_toward_the_larger_face():
    wide, deep = (
        view_camera("auto", np.zeros(3), np.array([2.0, 1.0, 1.0])),
        view_camera("auto", np.zeros(3), np.array([1.0, 1.0, 2.0])),
    )
    assert wide.direction[2] > abs(wide.direction[0])  # from the front (+z)
    assert deep.direction[0] > abs(deep.direction[2])  # from the side (+x)
    for camera in (wide, deep, view_camera("top", np.zeros(3), np.ones(3))):
        np.testing.assert_allclose(np.linalg.norm(camera.direction), 1.0)
        np.testing.assert_allclose(camera.up @ camera.direction, 0.0, atol=1e-12)
        np.testing.assert_allclose(np.cross(camera.up, camera.direction), camera.right, atol=1e-12)


def test_fallback_without_pyvista(tmp_path, spot, samples, monkeypatch):
    monkeypatch.setitem(sys.modules, "pyvista", None)  # `import pyvista` raises ImportError
    image = _read(_render(tmp_path / "fallback.png", spot, samples))
    assert image.shape == (SIZE[1], SIZE[0], 3)
    scene = _scene_part(image)
    assert _foreground(scene).mean() > 0.3
    assert (
        pixels_near(scene, CLASS_COLOURS[0], TOLERANCE) > 30
        and pixels_near(scene, CLASS_COLOURS[1], TOLERANCE) > 30
    )
    with pytest.raises(ImportError, match="needs pyvista"):
        _render(tmp_path / "strict.png", spot, samples, renderer="pyvista")
    assert not (tmp_path / "strict.png").exists()


def test_point_cloud_is_drawn_grey(tmp_path, spot, samples):
    points, normals, classes = samples
    path = render_samples_png(
        tmp_path / "cloud.png", points[:100], normals[:100], cloud=points, size=SIZE, renderer="matplotlib"
    )
    scene = _scene_part(_read(path))
    grey = (np.ptp(scene.astype(int), axis=-1) < 12) & (scene.min(axis=-1) < 235)
    assert grey.sum() > 200


def test_planar_picture(tmp_path):
    points = np.column_stack([np.random.default_rng(0).random((300, 2)), np.zeros(300)])
    image = _read(render_samples_png(tmp_path / "square.png", points, planar=True, size=(300, 320)))
    assert image.shape == (320, 300, 3)
    assert (image.max(axis=-1) < 60).sum() > 300  # black dots


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"view": "diagonal"}, "view must be one of auto, front, back, side, top, iso, got 'diagonal'"),
        ({"size": (10, 300)}, "picture size must lie within 64..8192"),
        ({"renderer": "povray"}, "renderer must be"),
    ],
)
def test_bad_options(tmp_path, spot, samples, options, message):
    with pytest.raises(ValueError, match=message):
        _render(tmp_path / "bad.png", spot, samples, **options)
    assert not list(tmp_path.iterdir())


def test_cli_bad_view_is_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(
            [
                "sample",
                "-n",
                "10",
                "-o",
                str(tmp_path / "s.npz"),
                "--png",
                str(tmp_path / "s.png"),
                "--view",
                "up",
            ]
        )
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "argument --view: invalid choice: 'up'" in err
    assert [line for line in err.splitlines() if "error" in line] == [err.strip().splitlines()[-1]]
    assert not list(tmp_path.iterdir())


def test_cli_sample_picture(tmp_path):
    out = tmp_path / "s.png"
    status = main(
        ["sample", "-n", "200,200", "--max-iter", "2", "-o", str(tmp_path / "s.npz"), "--png", str(out), "-q"]
    )
    assert status == 0
    scene = _scene_part(_read(out))
    assert _foreground(scene).mean() > 0.2
    assert (
        pixels_near(scene, CLASS_COLOURS[0], TOLERANCE) > 30
        and pixels_near(scene, CLASS_COLOURS[1], TOLERANCE) > 30
    )


def test_cli_reconstruct_png_needs_png(tmp_path, capsys):
    status = main(["reconstruct", "missing.ply", "-n", "100", "-o", str(tmp_path / "m.ply"), "--png-samples"])
    assert status != 0
    assert "--png-samples draws on the --png picture" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
