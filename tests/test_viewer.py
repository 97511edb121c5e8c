"""The viewer: its controls as functions on a state, the off-screen window, ``surfwbn view``."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest
import surfwbn_viewer as viewer
import tomllib
from surfwbn_viewer import state as controls
from surfwbn_viewer.window import CLASS_COLOURS, KEYS, display_available

import surfwbn
from surfwbn.cli import main
from surfwbn.exchange import load_samples
from surfwbn.sampler import SamplerConfig, initial_state, prepare, step

from .conftest import distance_to_mesh, pixels_near

#: How far (per channel, 0-255) a pixel may be from a class colour and count as it
TOLERANCE = 30

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def start(spot):
    return viewer.new_state(spot, 300, max_iter=6, seed=0, source="spot")


@pytest.fixture(scope="module")
def two_classes(spot):
    return viewer.run_to_end(viewer.new_state(spot, [200, 200], max_iter=8, seed=1, source="spot"))


def test_steps_are_the_samplers_steps(spot, start):
    # the viewer drives the step API: its iterations are exactly those of prepare/initial_state/step
    problem = prepare(spot, [300], SamplerConfig(max_iter=6))
    reference = initial_state(problem, seed=0)
    state = start
    for iteration in range(1, 4):
        state = viewer.press_step(state)
        reference = step(problem, reference)
        assert state.iteration == iteration
        np.testing.assert_array_equal(state.sampler.points, reference.points)
    assert start.iteration == 0  # controls return new states
    assert state.last_step_seconds > 0
    assert distance_to_mesh(spot, state.sampler.points).max() < 1e-9


def test_run_to_end_matches_the_library(spot, start):
    done = viewer.run_to_end(start)
    result = surfwbn.sample(spot, 300, seed=0, max_iter=6)
    assert done.iteration == result.iterations and not done.running
    np.testing.assert_array_equal(done.sampler.points, result.points)
    assert "iteration cap" in done.message or "converged" in done.message


def test_set_count_eps_seed_and_iterations(spot, start):
    fewer = viewer.set_count(start, 120)
    assert fewer.n == 120 and fewer.sampler.points.shape == (120, 3) and fewer.iteration == 0
    classes = viewer.set_count(start, [100, 50])
    assert np.bincount(classes.problem.classes).tolist() == [100, 50]
    assert viewer.set_count(classes, 80).controls.counts == (80, 80)  # an int sets every class
    stepped = viewer.press_step(viewer.press_step(start))
    capped = viewer.set_iterations(stepped, 3)
    assert capped.iteration == 2 and controls.iteration_cap(capped) == 3  # samples kept
    assert viewer.run_to_end(capped).iteration == 3
    other = viewer.set_seed(stepped, 5)
    assert other.iteration == 0 and not np.array_equal(other.sampler.points, start.sampler.points)
    np.testing.assert_array_equal(viewer.set_seed(other, 0).sampler.points, start.sampler.points)
    smoother = viewer.set_eps(stepped, 0.6)
    assert smoother.iteration == 0 and smoother.problem.measures[0].eps > start.problem.measures[0].eps
    with pytest.raises(ValueError, match="n must be a positive integer"):
        viewer.set_count(start, 0)
    with pytest.raises(ValueError, match="eps must be a positive"):
        viewer.set_eps(start, -1.0)


def test_run_animates_until_the_cap_and_restarts(start):
    running = viewer.press_run(start)
    assert running.running
    assert not viewer.press_run(running).running  # pause
    frames = 0
    state = running
    while state.running:
        state = viewer.tick(state)
        frames += 1
    assert state.iteration == 6 == frames and state.message.startswith("done")
    assert viewer.tick(state).iteration == 6  # paused: no step
    again = viewer.press_run(state)
    assert again.running and again.iteration == 0  # a finished run starts over
    assert viewer.press_restart(viewer.press_step(start)).iteration == 0


def test_toggles(start):
    state = viewer.toggle_quadrature(start)
    assert state.display.quadrature and not viewer.toggle_quadrature(state).display.quadrature
    assert viewer.toggle_wireframe(start).display.wireframe
    coloured = viewer.toggle_capacity(start)
    assert coloured.display.capacity and coloured.reference is not None
    assert viewer.toggle_capacity(coloured).reference is None


def test_saved_samples_are_the_current_ones_in_the_cli_formats(tmp_path, two_classes):
    for suffix in (".npz", ".ply", ".csv"):
        saved = viewer.save_current(two_classes, tmp_path / f"s{suffix}")
        assert re.search(rf"saved 400 samples to .*s{suffix}", saved.message)
        back = load_samples(tmp_path / f"s{suffix}")
        np.testing.assert_allclose(back.points, two_classes.sampler.points, rtol=0, atol=1e-12)
        assert np.bincount(back.classes).tolist() == [200, 200]
    settings = load_samples(tmp_path / "s.npz").settings
    assert settings["counts"] == [200, 200] and settings["seed"] == 1 and settings["iterations"] == 8
    # the same settings keys as `surfwbn sample` writes
    assert main(["sample", "-n", "50", "-o", str(tmp_path / "cli.npz"), "-q", "--max-iter", "1"]) == 0
    assert set(load_samples(tmp_path / "cli.npz").settings) == set(settings)
    with pytest.raises(ValueError, match="unknown output extension"):
        viewer.save_current(two_classes, tmp_path / "s.txt")
    assert not (tmp_path / "s.txt").exists()


def test_side_by_side_open3d_at_the_same_n(spot):
    pytest.importorskip("open3d")
    state = viewer.run_to_end(viewer.new_state(spot, 400, max_iter=25, seed=0))
    state = viewer.toggle_side_by_side(state)
    assert state.peer.shape == (400, 3)
    assert distance_to_mesh(spot, state.peer).max() < 1e-6 * np.sqrt(spot.area)
    ours = controls.pane_stats(state.sampler.points, spot.area, controls.sample_capacity(state))
    theirs = controls.pane_stats(state.peer, spot.area, controls.peer_capacity(state))
    assert ours.n == theirs.n == 400
    # the README's finding: our samples capture areas far more evenly than Poisson disk's
    assert ours.capacity_cv < 0.08 < 0.12 < theirs.capacity_cv
    assert ours.delta_avg > theirs.delta_avg
    # captured areas add up to the surface (a partition of it)
    assert np.isclose(controls.sample_capacity(state).mean(), 1.0)
    hidden = viewer.toggle_side_by_side(state)
    assert hidden.peer is None
    with pytest.raises(ValueError, match="side-by-side view is off"):
        controls.peer_capacity(hidden)


def test_display_detection():
    assert not display_available({}, "linux")
    assert display_available({"DISPLAY": ":0"}, "linux")
    assert display_available({"WAYLAND_DISPLAY": "wayland-0"}, "linux")
    assert display_available({}, "darwin") and display_available({}, "win32")


def test_pyproject_installs_the_viewer_the_data_generators_and_every_subpackage():
    table = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert table["package-dir"]["surfwbn_viewer"] == "viewers"
    assert table["package-dir"]["surfwbn_data_gen"] == "data_gen"
    packages = set(table["packages"])
    found = {
        ".".join(path.parent.relative_to(ROOT).parts) for path in (ROOT / "surfwbn").rglob("__init__.py")
    }
    assert found | {"surfwbn_viewer", "surfwbn_data_gen"} <= packages
    # data_gen has no subpackage that the list would have to name
    assert [path.parent for path in (ROOT / "data_gen").rglob("__init__.py")] == [ROOT / "data_gen"]
    assert Path(viewer.__file__).resolve().parent == (ROOT / "viewers").resolve()


def test_spheres_are_sized_by_class_radius(spot, two_classes):
    from surfwbn_viewer.window import SPHERE_SCALE, sphere_radii

    equal = sphere_radii(two_classes)
    d_hex = np.sqrt(2 * spot.area / (np.sqrt(3) * 400))
    np.testing.assert_allclose(equal, SPHERE_SCALE * d_hex / 2)  # equal classes: the union's size
    uneven = viewer.new_state(spot, [100, 400], max_iter=1)
    radii = sphere_radii(uneven)
    small, large = radii[uneven.problem.classes == 1], radii[uneven.problem.classes == 0]
    np.testing.assert_allclose(large / small[0], 2.0)  # radius ~ 1 / sqrt(n_c)


# --- rendering (pyvista off screen) -------------------------------------------------------


def test_picture_shows_the_class_colours(two_classes, spot):
    pytest.importorskip("pyvista")
    from surfwbn_viewer.window import render_picture

    image = render_picture(two_classes, window_size=(480, 360))
    assert image.shape == (360, 480, 3) and image.dtype == np.uint8
    assert (image.min(axis=-1) < 200).mean() > 0.1  # not blank: the shape covers the middle
    blue, orange = (
        pixels_near(image, CLASS_COLOURS[0], TOLERANCE),
        pixels_near(image, CLASS_COLOURS[1], TOLERANCE),
    )
    assert blue > 150 and orange > 150
    one = viewer.run_to_end(viewer.new_state(spot, 300, max_iter=2))
    single = render_picture(one, window_size=(480, 360))
    assert (
        pixels_near(single, CLASS_COLOURS[0], TOLERANCE) > 150
        and pixels_near(single, CLASS_COLOURS[1], TOLERANCE) < 20
    )
    coloured = render_picture(viewer.toggle_capacity(two_classes), window_size=(480, 360))
    assert (
        pixels_near(coloured, CLASS_COLOURS[0], TOLERANCE)
        + pixels_near(coloured, CLASS_COLOURS[1], TOLERANCE)
        < 40
    )  # no class colours
    dots = render_picture(viewer.toggle_quadrature(two_classes), window_size=(480, 360))
    assert (
        pixels_near(dots, np.array([25, 25, 25]), 20) > pixels_near(image, np.array([25, 25, 25]), 20) + 200
    )


def test_window_controls_off_screen(tmp_path, start):
    pytest.importorskip("pyvista")
    from surfwbn_viewer.window import ViewerWindow

    window = ViewerWindow(
        start,
        off_screen=True,
        window_size=(640, 480),
        save_path=tmp_path / "keys.npz",
        picture_path=tmp_path / "keys.png",
    )
    try:
        assert set(window.keys) == set(KEYS)
        interactor = window.plotter.iren.interactor
        interactor.SetKeySym("n")  # a real key press through VTK's event
        interactor.InvokeEvent("KeyPressEvent")
        assert window.state.iteration == 1
        window.press("g")
        assert window.state.display.quadrature and "quadrature" in window.plotter.actors
        window.press("g")
        assert "quadrature" not in window.plotter.actors
        window.on_count(0, 150.4)
        assert window.state.n == 150 and window.state.iteration == 0
        window.on_iterations(2)
        window.press("space")
        for _ in range(5):
            window.on_timer()
        assert window.state.iteration == 2 and not window.state.running
        window.press("x")
        assert load_samples(tmp_path / "keys.npz").points.shape == (150, 3)
        window.press("k")
        assert (tmp_path / "keys.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        window.on_eps(-1)  # a bad value is reported, the state kept
        assert window.state.message.startswith("error: eps must be a positive")
        assert window.state.n == 150
    finally:
        window.plotter.close()


# --- surfwbn view -----------------------------------------------------------------------------


def test_cli_screenshot_off_screen(tmp_path, capsys):
    pytest.importorskip("pyvista")
    out = tmp_path / "view.png"
    status = main(
        ["view", "-n", "150,150", "--max-iter", "2", "--screenshot", str(out), "--window-size", "320x240"]
    )
    assert status == 0
    from PIL import Image

    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape == (240, 320, 3)
    assert (
        pixels_near(image, CLASS_COLOURS[0], TOLERANCE) > 100
        and pixels_near(image, CLASS_COLOURS[1], TOLERANCE) > 100
    )
    assert "300 samples on" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["{tmp}/missing.obj", "--screenshot", "{tmp}/o.png"], "mesh file not found"),
        (["{garbage}", "--screenshot", "{tmp}/o.png"], "no faces|neither faces nor points|could not read"),
        (["-n", "0", "--screenshot", "{tmp}/o.png"], "n must be a positive integer"),
        (["--screenshot", "{tmp}/o.jpg"], "must end in .png"),
        (["--screenshot", "{tmp}/no/o.png"], "picture folder does not exist"),
        ([], "no display available.*use --screenshot out.png for off-screen mode"),
        (["{garbage}"], "no display available.*--screenshot"),
    ],
)
def test_cli_bad_input(tmp_path, capsys, monkeypatch, args, message):
    if "display" in message and not sys.platform.startswith("linux"):
        pytest.skip("a display is always assumed on Windows and macOS")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    garbage = tmp_path / "garbage.obj"
    garbage.write_text("nothing here\n")
    status = main(["view"] + [a.format(tmp=tmp_path, garbage=garbage) for a in args])
    err = capsys.readouterr().err
    assert status == 1
    assert err.startswith("surfwbn view: error: ") and err.count("\n") == 1
    assert re.search(message, err)
    assert not list(tmp_path.glob("o.*"))


def test_screenshot_views_and_legend(two_classes):
    pytest.importorskip("pyvista")
    import dataclasses

    from surfwbn_viewer.window import render_picture

    pictures = {}
    for view in ("front", "side", "top"):
        state = dataclasses.replace(two_classes, display=dataclasses.replace(two_classes.display, view=view))
        pictures[view] = render_picture(state, window_size=(400, 300)).astype(int)
    for first, second in (("front", "side"), ("front", "top"), ("side", "top")):
        assert (np.abs(pictures[first] - pictures[second]).max(axis=-1) > 40).mean() > 0.05
    front = pictures["front"]
    covered = front.min(axis=-1) < 235
    rows, columns = np.flatnonzero(covered[40:-30].any(axis=1)), np.flatnonzero(covered.any(axis=0))
    # tight framing: the object spans most of the picture's height or width
    assert max(np.ptp(rows) / 230, np.ptp(columns) / 400) > 0.7
    # the legend, top right, in the class colours
    corner = front[:40, 250:]
    assert pixels_near(corner, CLASS_COLOURS[0], 60) > 5 and pixels_near(corner, CLASS_COLOURS[1], 60) > 5
    with pytest.raises(ValueError, match="view must be one of auto, front"):
        viewer.Display(view="diagonal")


# --- the window's layout, its buttons and its colours (off screen) ---------------------------


@pytest.fixture(scope="module")
def settled(spot):
    return viewer.run_to_end(viewer.new_state(spot, 400, max_iter=12, seed=0))


def _window(state, size):
    from surfwbn_viewer.window import ViewerWindow

    return ViewerWindow(state, off_screen=True, window_size=size)


def _overlaps(boxes: dict) -> list[str]:
    names = sorted(boxes)
    return [
        f"{a} {boxes[a]} and {b} {boxes[b]}"
        for i, a in enumerate(names)
        for b in names[i + 1 :]
        if min(boxes[a][2], boxes[b][2]) > max(boxes[a][0], boxes[b][0])
        and min(boxes[a][3], boxes[b][3]) > max(boxes[a][1], boxes[b][1])
    ]


@pytest.mark.parametrize("size", [(1200, 800), (800, 600)])
def test_window_texts_bar_and_buttons_do_not_overlap(settled, size):
    pytest.importorskip("pyvista")
    window = _window(viewer.new_state(settled.surface, [150, 150], max_iter=1), size)
    try:
        seen = []
        for key in ("", "o", "c", "o"):  # legend; + Open3D; + colour bar; colour bar alone
            if key:
                window.press(key)
            boxes = window.overlay_boxes()
            seen.append(set(boxes))
            width, height = size
            for name, (x0, y0, x1, y1) in boxes.items():
                assert 0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height, f"{name} leaves the window"
            assert not _overlaps(boxes), f"after {key!r}: " + "; ".join(_overlaps(boxes))
        assert {"help", "legend0", "legend1"} <= seen[0] and "legend2" in seen[1]  # Open3D's line
        assert {"wbn_stats", "peer_stats", "colour bar area / mean"} <= seen[2]
    finally:
        window.plotter.close()


def _display_points(plotter, points: np.ndarray) -> np.ndarray:
    # world points in window pixels (from the lower left), through the camera's projection
    width, height = plotter.window_size
    camera = plotter.renderer.GetActiveCamera()
    matrix = camera.GetCompositeProjectionTransformMatrix(width / height, -1, 1)
    project = np.array([[matrix.GetElement(i, j) for j in range(4)] for i in range(4)])
    clip = np.column_stack([points, np.ones(len(points))]) @ project.T
    ndc = clip[:, :2] / clip[:, 3:]
    return (ndc + 1) / 2 * np.array([width, height])


def test_open3d_key_fits_both_panes_in_the_window(settled):
    pytest.importorskip("pyvista")
    pytest.importorskip("open3d")
    from surfwbn_viewer.window import WINDOW_REGION

    width, height = 1000, 600
    window = _window(settled, (width, height))
    try:
        vertices = settled.surface.vertices
        alone = _display_points(window.plotter, vertices)
        window.press("o")
        import pyvista

        peer = pyvista.wrap(window.plotter.actors["peer_surface"].GetMapper().GetInput())
        offset = np.asarray(peer.points) - vertices
        both = _display_points(window.plotter, np.vstack([vertices, vertices + offset]))
        low = np.array(WINDOW_REGION[:2]) * (width, height)
        high = np.array(WINDOW_REGION[2:]) * (width, height)
        slack = 2.0  # pixels
        assert (both >= low - slack).all() and (both <= high + slack).all()
        # side by side, the panes span most of the region's width (its height bounds them here)
        assert np.ptp(both[:, 0]) > 0.6 * (high[0] - low[0])
        assert both[len(vertices) :, 0].min() > both[: len(vertices), 0].max()
        window.press("o")  # the one pane back to its own framing
        np.testing.assert_allclose(_display_points(window.plotter, vertices), alone, atol=1.0)
    finally:
        window.plotter.close()


def _button_pixel(window, image: np.ndarray, label: str) -> np.ndarray:
    x0, y0, x1, y1 = window.overlay_boxes()[f"button_{label}"]
    return image[image.shape[0] - int((y0 + y1) / 2), int((x0 + x1) / 2)].astype(int)


def test_buttons_show_what_the_keys_turned_on(start):
    pytest.importorskip("pyvista")
    from surfwbn_viewer.window import screenshot_array

    steelblue, white = np.array([70, 130, 180]), np.array([255, 255, 255])
    window = _window(viewer.toggle_capacity(start), (640, 480))  # as `surfwbn view --capacity`
    try:
        ticked = _button_pixel(window, screenshot_array(window.plotter), "capacity")
        assert np.abs(ticked - steelblue).max() < 30
        for key, label in (("c", "capacity"), ("g", "quadrature"), ("m", "wireframe"), ("g", "quadrature")):
            window.press(key)
            on = {
                "capacity": window.state.display.capacity,
                "quadrature": window.state.display.quadrature,
                "wireframe": window.state.display.wireframe,
            }[label]
            pixel = _button_pixel(window, screenshot_array(window.plotter), label)
            assert np.abs(pixel - (steelblue if on else white)).max() < 30, (key, label, on, pixel)
    finally:
        window.plotter.close()


def test_capacity_colours_keep_the_samples_visible(settled):
    pytest.importorskip("pyvista")
    import matplotlib
    from surfwbn_viewer.window import CAPACITY_CMAP, MESH_COLOUR, render_picture

    # no colour of the map is near the surface's grey, the mean's least of all
    colours = matplotlib.colormaps[CAPACITY_CMAP](np.linspace(0, 1, 101))[:, :3]
    assert np.abs(colours - np.array(MESH_COLOUR)).max(axis=1).min() > 0.3
    # the settled samples capture near the mean; coloured by it, they still stand out
    # from the surface as much as in their class colour
    assert np.abs(controls.sample_capacity(settled) - 1).mean() < 0.1

    def coloured_pixels(image: np.ndarray) -> int:
        image = image.astype(int)
        return int((image.max(axis=-1) - image.min(axis=-1) > 60).sum())

    by_class = coloured_pixels(render_picture(settled, window_size=(480, 360)))
    by_capacity = coloured_pixels(render_picture(viewer.toggle_capacity(settled), window_size=(480, 360)))
    assert by_capacity > 0.7 * by_class > 1000
