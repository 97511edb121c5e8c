"""The pyvista layer of the viewer: draw a :class:`~surfwbn_viewer.state.ViewerState`, wire the controls.

Each slider, button and key calls one control function of :mod:`surfwbn_viewer.state` and
redraws; :func:`render_picture` draws one state off-screen (no window, no display needed).
"""

from __future__ import annotations

import dataclasses
import os
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from surfwbn.analysis import hex_spacing
from surfwbn.exchange import atomic_write
from surfwbn.render import CLASS_COLOURS, legend_entries, place_camera, quiet_vtk, sphere_mesh, view_camera

from . import state as controls
from .state import ViewerState

__all__ = [
    "CLASS_COLOURS",
    "KEYS",
    "ViewerWindow",
    "display_available",
    "draw",
    "make_plotter",
    "render_picture",
    "screenshot_array",
    "write_png",
]

MESH_COLOUR = (0.86, 0.86, 0.84)
QUADRATURE_COLOUR = (0.1, 0.1, 0.1)
#: Sphere radius over the class radius (half the hexagonal spacing of the class): spheres
#: of neighbouring samples stay apart.
SPHERE_SCALE = 0.6
#: Captured area over the mean shown from the colour map's first colour to its last.
CAPACITY_RANGE = (0.5, 1.5)
#: The captured-area colours: a map none of whose colours is near the surface's grey (a
#: diverging map's pale middle hid the samples at the mean, the even ones).
CAPACITY_CMAP = "viridis"

#: Keys of the interactive window: key symbol -> what it does.
KEYS: Mapping[str, str] = {
    "space": "run / pause",
    "n": "one step",
    "z": "restart",
    "g": "quadrature points",
    "m": "mesh edges",
    "c": "captured-area colours",
    "o": "Open3D side by side",
    "x": "save samples",
    "k": "screenshot",
}


def display_available(environ: Mapping[str, str] | None = None, platform: str | None = None) -> bool:
    """Whether a window can be opened: always on Windows and macOS, with an X or Wayland display elsewhere."""
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if platform.startswith(("win", "cygwin", "darwin")):
        return True
    return bool(environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY"))


def _pyvista():
    try:
        import pyvista
    except ImportError:
        raise ImportError("the viewer needs pyvista: pip install 'surfwbn[viewer]'") from None
    return pyvista


def _help_text() -> str:
    # two keys a line: narrow enough for the top left corner, clear of the legend on the right
    entries = [f"{key}: {what}" for key, what in KEYS.items()] + ["q: quit"]
    return "\n".join("   ".join(entries[i : i + 2]) for i in range(0, len(entries), 2))


def make_plotter(*, off_screen: bool, window_size: tuple[int, int] = (1200, 800)):
    """A pyvista plotter; off screen it renders without a display (VTK's EGL or OSMesa window).

    Parameters
    ----------
    off_screen : bool
    window_size : (width, height) in pixels

    Returns
    -------
    pyvista.Plotter
    """
    pyvista = _pyvista()
    if off_screen:
        # VTK tries an X window first and logs a warning before falling back to EGL/OSMesa
        quiet_vtk()
    plotter = pyvista.Plotter(off_screen=off_screen, window_size=list(window_size))
    plotter.set_background("white")
    return plotter


def _surface_mesh(surface, offset: np.ndarray):
    pyvista = _pyvista()
    faces = np.column_stack([np.full(len(surface.faces), 3), surface.faces]).ravel()
    return pyvista.PolyData(surface.vertices + offset, faces)


def sphere_radii(state: ViewerState) -> np.ndarray:
    """Radius of each sample's sphere, shape (N,), in length units.

    Proportional to the class radius (half the hexagonal spacing of the class), scaled so
    that the class with the most samples gets ``SPHERE_SCALE`` times the half spacing of
    all samples together: equal classes get equal spheres that stay apart.
    """
    class_radii = 0.5 * hex_spacing(state.surface.area, state.problem.spec.counts)
    union = 0.5 * hex_spacing(state.surface.area, state.n)
    return (SPHERE_SCALE * union * class_radii / class_radii.min())[state.problem.classes]


def _side_offset(state: ViewerState) -> np.ndarray:
    # the second pane to the right of the first as the view sees them, whatever the view
    vertices = state.surface.vertices
    right = view_camera(state.display.view, vertices.min(axis=0), vertices.max(axis=0)).right
    return 1.15 * float(np.ptp(vertices @ right)) * right


def _status(state: ViewerState) -> str:
    # the window's status line: settings, progress, time per step, the last message
    step_time = "" if np.isnan(state.last_step_seconds) else f", {state.last_step_seconds:.3f} s/step"
    where = "running" if state.running else ("done" if controls.finished(state) else "paused")
    line = (
        f"{_per_class(state)} samples, eps {state.controls.eps:g}, seed {state.controls.seed}, "
        f"iteration {state.iteration}/{controls.iteration_cap(state)}{step_time} ({where})"
    )
    return line + (f"\n{state.message}" if state.message else "")


def _caption(state: ViewerState) -> str:
    # a picture's caption: what was sampled and how far, nothing machine-dependent
    name = Path(state.source).name if state.source else "surface"
    why = " (converged)" if state.sampler.converged else ""
    return (
        f"{name}: {_per_class(state)} samples, eps {state.controls.eps:g}, seed {state.controls.seed}, "
        f"{state.iteration} iterations{why}"
    )


def _per_class(state: ViewerState) -> str:
    counts = state.controls.counts
    return "+".join(map(str, counts)) if len(counts) > 1 else str(counts[0])


def _stats_text(title: str, stats: controls.PaneStats) -> str:
    return (
        f"{title}, n = {stats.n}\n"
        f"delta_min {stats.delta_min:.3f}, delta_avg {stats.delta_avg:.3f}\n"
        f"capacity CV {stats.capacity_cv:.3f}"
    )


#: Where the scene sits in an off-screen picture, (x0, y0, x1, y1) of the window: the
#: caption below, the legend (and the side-by-side statistics) above.
PICTURE_REGION = (0.02, 0.07, 0.98, 0.86)
#: Where it sits in the window, clear of the sliders below and the buttons on the left.
WINDOW_REGION = (0.13, 0.2, 0.97, 0.86)


def draw(
    plotter,
    state: ViewerState,
    *,
    reset_camera: bool = False,
    caption: str | None = None,
    region: tuple[float, float, float, float] = WINDOW_REGION,
) -> None:
    """Draw (or redraw) a state: the mesh, the samples, a legend, and what the display asks for.

    Actors are named, so a redraw replaces the previous frame's.

    Parameters
    ----------
    plotter : pyvista.Plotter
    state : ViewerState
    reset_camera : bool
        Frame the scene from ``state.display.view`` (:data:`surfwbn.render.VIEWS`),
        orthographic and tight.
    caption : str, optional
        Text in the lower left corner instead of the status line.
    region : (x0, y0, x1, y1)
        The part of the window the scene fills when the camera is reset, in fractions of
        its width and height.
    """
    display = state.display
    for name in ("quadrature", "peer_surface", "peer_samples", "peer_stats", "wbn_stats"):
        plotter.remove_actor(name, render=False)
    if plotter.scalar_bars:
        plotter.remove_scalar_bar()
    zero = np.zeros(3)
    plotter.add_mesh(
        _surface_mesh(state.surface, zero),
        name="surface",
        color=MESH_COLOUR,
        smooth_shading=not display.wireframe,
        show_edges=display.wireframe,
        edge_color=(0.45, 0.45, 0.45),
        reset_camera=False,
    )
    radii = sphere_radii(state)
    # a horizontal bar in the top right, above the scene's region (clear of both panes)
    bar = {
        "title": "area / mean",
        "n_labels": 3,
        "fmt": "%.1f",
        "vertical": False,
        "position_x": 0.7,
        "position_y": 0.89,
        "width": 0.27,
        "height": 0.07,
        "color": "black",
    }
    capacity = controls.sample_capacity(state) if (display.capacity or display.side_by_side) else None
    if display.capacity:
        samples = sphere_mesh(state.sampler.points, radii, {"capacity": capacity})
        plotter.add_mesh(
            samples,
            name="samples",
            scalars="capacity",
            cmap=CAPACITY_CMAP,
            clim=CAPACITY_RANGE,
            scalar_bar_args=bar,
            reset_camera=False,
        )
    else:
        colours = CLASS_COLOURS[state.problem.classes % len(CLASS_COLOURS)]
        samples = sphere_mesh(state.sampler.points, radii, {"colour": colours})
        plotter.add_mesh(samples, name="samples", scalars="colour", rgb=True, reset_camera=False)
    if display.quadrature:
        plotter.add_points(
            state.problem.quadrature.points,
            name="quadrature",
            color=QUADRATURE_COLOUR,
            point_size=3,
            reset_camera=False,
        )
    if display.side_by_side and state.peer is not None:
        offset = _side_offset(state)
        plotter.add_mesh(
            _surface_mesh(state.surface, offset),
            name="peer_surface",
            color=MESH_COLOUR,
            smooth_shading=not display.wireframe,
            show_edges=display.wireframe,
            edge_color=(0.45, 0.45, 0.45),
            reset_camera=False,
        )
        peer_radii = np.full(
            len(state.peer), SPHERE_SCALE * (0.5 * hex_spacing(state.surface.area, len(state.peer)))
        )
        peer_capacity = controls.peer_capacity(state)
        if display.capacity:
            peer = sphere_mesh(state.peer + offset, peer_radii, {"capacity": peer_capacity})
            plotter.add_mesh(
                peer,
                name="peer_samples",
                scalars="capacity",
                cmap=CAPACITY_CMAP,
                clim=CAPACITY_RANGE,
                show_scalar_bar=False,
                reset_camera=False,
            )
        else:
            peer = sphere_mesh(state.peer + offset, peer_radii, {})
            plotter.add_mesh(peer, name="peer_samples", color=CLASS_COLOURS[0] / 255, reset_camera=False)
    text = _status(state) if caption is None else caption
    plotter.add_text(text, position="lower_left", font_size=9, color="black", name="status")
    legend_depth = _legend(plotter, state)
    # the two panes' statistics hang below the top band (the help, the legend, the colour bar)
    width, height = plotter.window_size
    stats_top = height - max(_TOP_BAND, legend_depth + 8)
    if display.side_by_side and state.peer is not None:
        ours = controls.pane_stats(state.sampler.points, state.surface.area, capacity)
        theirs = controls.pane_stats(state.peer, state.surface.area, peer_capacity)
        for name, text, x in (
            ("wbn_stats", _stats_text("surfwbn", ours), max(0.15 * width, 150)),
            ("peer_stats", _stats_text("Open3D Poisson disk", theirs), 0.58 * width),
        ):
            actor = plotter.add_text(text, position=(x, stats_top), font_size=9, color="black", name=name)
            actor.GetTextProperty().SetVerticalJustificationToTop()
    if reset_camera:
        vertices = state.surface.vertices
        camera = view_camera(display.view, vertices.min(axis=0), vertices.max(axis=0))
        seen = [vertices, state.sampler.points]
        if display.side_by_side and state.peer is not None:
            seen.append(vertices + _side_offset(state))
        seen = np.vstack(seen)
        if display.side_by_side:
            # below the statistics of the two panes
            region = (*region[:3], min(region[3], (stats_top - _STATS_HEIGHT) / height))
        place_camera(plotter, camera, seen, region=region)
    plotter.render()


def _legend(plotter, state: ViewerState) -> float:
    # the classes and their counts, top right, each line in its class's colour; the colour
    # bar takes that place with --capacity. Returns how far down it reaches, in pixels.
    for index in range(_LEGEND_LINES + 1):
        plotter.remove_actor(f"legend{index}", render=False)
    if state.display.capacity:
        return 0.0
    classes = state.problem.classes if state.problem.spec.n_classes > 1 else None
    entries = [(label, rgb) for rgb, label in legend_entries(classes, state.n)][:_LEGEND_LINES]
    if state.display.side_by_side and state.peer is not None:
        entries.append((f"Open3D Poisson disk: {len(state.peer)}", CLASS_COLOURS[0] / 255))
    width, height = plotter.window_size
    line = 1.9 * _LEGEND_FONT
    for index, (label, rgb) in enumerate(entries):
        actor = plotter.add_text(
            label,
            position=(width - 14, height - 14 - line * (index + 1)),
            font_size=_LEGEND_FONT,
            color=tuple(float(c) for c in rgb),
            name=f"legend{index}",
        )
        actor.GetTextProperty().SetJustificationToRight()
    return 14 + line * (len(entries) + 0.3)


_LEGEND_LINES = 10
_LEGEND_FONT = 11
#: Pixels from the top kept for the help (five lines), the legend and the colour bar.
_TOP_BAND = 100
#: Pixels of the panes' statistics (three lines), and a gap below them.
_STATS_HEIGHT = 64


def screenshot_array(plotter) -> np.ndarray:
    """The rendered picture, (height, width, 3) uint8."""
    return np.asarray(plotter.screenshot(return_img=True))[..., :3]


def write_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write an RGB picture as PNG, atomically (never a partial file).

    Parameters
    ----------
    path : str or path-like
        Ends in ``.png``; its folder must exist.
    image : (height, width, 3) uint8 array
    """
    from PIL import Image

    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"picture path must end in .png, got {path}")
    if str(path.parent) and not path.parent.is_dir():
        raise FileNotFoundError(f"picture folder does not exist: {path.parent}")
    with atomic_write(path) as handle:
        Image.fromarray(np.ascontiguousarray(image)).save(handle, format="PNG", optimize=True)
    return path


def render_picture(
    state: ViewerState, path: str | os.PathLike | None = None, *, window_size: tuple[int, int] = (1200, 800)
) -> np.ndarray:
    """Render one state off-screen, without a window; optionally write it as a PNG.

    Parameters
    ----------
    state : ViewerState
    path : str or path-like, optional
        A ``.png`` file to write.
    window_size : (width, height) in pixels

    Returns
    -------
    (height, width, 3) uint8 array
    """
    plotter = make_plotter(off_screen=True, window_size=window_size)
    try:
        draw(plotter, state, reset_camera=True, caption=_caption(state), region=PICTURE_REGION)
        image = screenshot_array(plotter)
    finally:
        plotter.close()
    if path is not None:
        write_png(path, image)
    return image


class ViewerWindow:
    """The interactive viewer: a plotter, the current state, and the controls that change it.

    Parameters
    ----------
    state : ViewerState
    save_path : path-like
        Where the ``x`` key writes the samples (the format follows the extension).
    picture_path : path-like
        Where the ``k`` key writes a screenshot.
    off_screen : bool
        Build the window off screen (for tests: the controls work the same).
    window_size : (width, height) in pixels
    """

    def __init__(
        self,
        state: ViewerState,
        *,
        save_path: str | os.PathLike = "surfwbn_samples.ply",
        picture_path: str | os.PathLike = "surfwbn_view.png",
        off_screen: bool = False,
        window_size: tuple[int, int] = (1200, 800),
    ) -> None:
        self.state = state
        self.save_path = Path(save_path)
        self.picture_path = Path(picture_path)
        self.plotter = make_plotter(off_screen=off_screen, window_size=window_size)
        self._buttons: dict[str, object] = {}
        self._button_boxes: dict[str, tuple[float, float, float, float]] = {}
        self._sliders: dict[str, object] = {}
        self.keys: dict[str, Callable[[], None]] = {
            "space": lambda: self.apply(controls.press_run),
            "n": lambda: self.apply(controls.press_step),
            "z": lambda: self.apply(controls.press_restart),
            "g": lambda: self.apply(controls.toggle_quadrature),
            "m": lambda: self.apply(controls.toggle_wireframe),
            "c": lambda: self.apply(controls.toggle_capacity),
            "o": lambda: self.apply(controls.toggle_side_by_side),
            "x": lambda: self.apply(controls.save_current, self.save_path),
            "k": self.save_picture,
        }
        for key, action in self.keys.items():
            self.plotter.add_key_event(key, action)
        self._add_widgets(window_size)
        # top left, above the buttons; the legend and the colour bar are top right
        help_text = self.plotter.add_text(
            _help_text(),
            position=(0.01, 0.99),
            viewport=True,
            font_size=7,
            color=(0.3, 0.3, 0.3),
            name="help",
        )
        help_text.GetTextProperty().SetVerticalJustificationToTop()
        self.plotter.add_timer_event(max_steps=2**31 - 1, duration=50, callback=lambda _: self.on_timer())
        self._sync_buttons()
        draw(self.plotter, self.state, reset_camera=True)

    def apply(self, control: Callable[..., ViewerState], *args) -> None:
        """Run one control on the state and redraw; a bad value becomes the status message.

        The camera is fitted again when the second pane comes or goes, so that both panes
        (or the one left) fill the window.
        """
        before = self.state.display
        try:
            self.state = control(self.state, *args)
        except (ValueError, OSError) as error:
            self.state = dataclasses.replace(self.state, message=f"error: {error}")
        # the buttons' states first: the redraw's render shows them
        self._sync_buttons()
        draw(self.plotter, self.state, reset_camera=self.state.display.side_by_side != before.side_by_side)

    def press(self, key: str) -> None:
        """What pressing ``key`` does (see :data:`KEYS`)."""
        self.keys[key]()

    def on_timer(self) -> None:
        """One animation frame: a step while running."""
        if self.state.running:
            self.apply(controls.tick)

    def on_count(self, class_index: int, value: float) -> None:
        """The samples-per-class slider of one class."""
        counts = list(self.state.controls.counts)
        if int(round(value)) == counts[class_index]:
            return
        counts[class_index] = int(round(value))
        self.apply(controls.set_count, counts)

    def on_eps(self, value: float) -> None:
        """The ε slider."""
        if round(float(value), 3) != round(self.state.controls.eps, 3):
            self.apply(controls.set_eps, round(float(value), 3))

    def on_iterations(self, value: float) -> None:
        """The iterations slider."""
        if int(round(value)) != controls.iteration_cap(self.state):
            self.apply(controls.set_iterations, int(round(value)))

    def on_seed(self, value: float) -> None:
        """The seed slider."""
        if int(round(value)) != self.state.controls.seed:
            self.apply(controls.set_seed, int(round(value)))

    def save_picture(self) -> None:
        """Write the current view to ``picture_path``."""
        try:
            write_png(self.picture_path, screenshot_array(self.plotter))
            message = f"screenshot written to {self.picture_path}"
        except (ValueError, OSError) as error:
            message = f"error: {error}"
        self.state = dataclasses.replace(self.state, message=message)
        draw(self.plotter, self.state)

    def overlay_boxes(self) -> dict[str, tuple[float, float, float, float]]:
        """Where each text, the colour bar and each button lie, as drawn now.

        Returns
        -------
        dict
            Name -> (x0, y0, x1, y1) in pixels from the lower left corner: the text actors
            (the help, the legend lines, the statistics, the button labels) as VTK lays them
            out, the colour bar with its title and labels, and the buttons.
        """
        import vtk

        renderer = self.plotter.renderer
        boxes = dict(self._button_boxes)
        for name, actor in self.plotter.actors.items():
            if isinstance(actor, vtk.vtkTextActor) and actor.GetVisibility():
                x, y = actor.GetActualPositionCoordinate().GetComputedDisplayValue(renderer)
                box = [0.0] * 4
                actor.GetBoundingBox(renderer, box)
                boxes[name] = (x + box[0], y + box[2], x + box[1], y + box[3])
        for title, bar in self.plotter.scalar_bars.items():
            low = bar.GetPositionCoordinate().GetComputedDisplayValue(renderer)
            high = bar.GetPosition2Coordinate().GetComputedDisplayValue(renderer)
            boxes[f"colour bar {title}"] = (*low, *high)
        return boxes

    def show(self) -> None:
        """Open the window and run until it is closed."""
        self.plotter.show(title="surfwbn viewer")

    def _add_widgets(self, window_size: tuple[int, int]) -> None:
        plotter = self.plotter
        style = {"title_height": 0.02, "slider_width": 0.02, "tube_width": 0.005}
        options = {"interaction_event": "end", "color": "black", "style": "modern"}
        counts = self.state.controls.counts
        top = max(20000, 2 * max(counts))
        for index in range(min(len(counts), 3)):
            y = 0.12 + 0.1 * index
            self._sliders[f"count{index}"] = plotter.add_slider_widget(
                lambda value, index=index: self.on_count(index, value),
                [10, top],
                value=counts[index],
                title=f"samples, class {index}" if len(counts) > 1 else "samples",
                pointa=(0.03, y),
                pointb=(0.25, y),
                fmt="%.0f",
                **style,
                **options,
            )
        for position, (title, rng, value, callback, fmt) in enumerate(
            [
                ("eps", [0.05, 2.0], self.state.controls.eps, self.on_eps, "%.2f"),
                ("iterations", [1, 400], controls.iteration_cap(self.state), self.on_iterations, "%.0f"),
                ("seed", [0, 100], self.state.controls.seed, self.on_seed, "%.0f"),
            ]
        ):
            x = 0.3 + 0.23 * position
            self._sliders[title] = plotter.add_slider_widget(
                callback,
                rng,
                value=value,
                title=title,
                pointa=(x, 0.12),
                pointb=(x + 0.18, 0.12),
                fmt=fmt,
                **style,
                **options,
            )
        height = window_size[1]
        buttons = [
            ("run", lambda _: self.apply(controls.press_run)),
            ("step", lambda _: self.apply(controls.press_step)),
            ("quadrature", lambda _: self.apply(controls.toggle_quadrature)),
            ("wireframe", lambda _: self.apply(controls.toggle_wireframe)),
            ("capacity", lambda _: self.apply(controls.toggle_capacity)),
            ("Open3D", lambda _: self.apply(controls.toggle_side_by_side)),
        ]
        for row, (label, callback) in enumerate(buttons):
            y = height - 130 - 38 * row
            self._buttons[label] = plotter.add_checkbox_button_widget(
                callback, value=False, position=(10, y), size=28, color_on="steelblue", color_off="white"
            )
            self._button_boxes[f"button_{label}"] = (10, y, 38, y + 28)
            plotter.add_text(label, position=(44, y + 4), font_size=9, color="black", name=f"label_{label}")

    def _sync_buttons(self) -> None:
        display = self.state.display
        values = {
            "run": self.state.running,
            "step": False,
            "quadrature": display.quadrature,
            "wireframe": display.wireframe,
            "capacity": display.capacity,
            "Open3D": display.side_by_side,
        }
        for label, widget in self._buttons.items():
            widget.GetRepresentation().SetState(int(values[label]))
        settings = self.state.controls
        positions = {
            "eps": settings.eps,
            "iterations": controls.iteration_cap(self.state),
            "seed": settings.seed,
        }
        positions.update({f"count{i}": count for i, count in enumerate(settings.counts)})
        for name, widget in self._sliders.items():
            if name in positions:
                widget.GetRepresentation().SetValue(positions[name])
