"""Pictures of samples on their surface, as PNG files: the 3D view or the plane, a title and a legend.

Samples on a surface are drawn by :func:`render_samples_png`: the surface shaded light grey,
the samples on it as small spheres coloured by class (:data:`surfwbn.render.palette.CLASS_COLOURS`,
matplotlib's ``tab10``), framed tightly from one of :data:`~surfwbn.render.views.VIEWS`, with a legend of the
classes. PyVista renders it where it and an off-screen OpenGL (EGL or OSMesa) are available;
matplotlib draws the same picture otherwise. Every picture is written atomically.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..exchange.atomic import atomic_write
from .camera import view_camera
from .painter import painter_drawing
from .palette import class_rgb, legend_entries
from .pyvista_renderer import pyvista_image
from .scene import Scene, sample_radius

__all__ = [
    "DEFAULT_SIZE",
    "render_samples_png",
    "write_figure",
    "picture_path",
    "save_png",
]


#: Picture size in pixels (width, height) unless asked otherwise.
DEFAULT_SIZE = (1200, 900)


def render_samples_png(
    path: str | os.PathLike,
    points: np.ndarray,
    normals: np.ndarray | None = None,
    *,
    classes: np.ndarray | None = None,
    radii: np.ndarray | None = None,
    title: str = "",
    planar: bool = False,
    vertices: np.ndarray | None = None,
    faces: np.ndarray | None = None,
    cloud: np.ndarray | None = None,
    view: str = "auto",
    size: tuple[int, int] = DEFAULT_SIZE,
    noun: str = "samples",
    renderer: str = "auto",
) -> Path:
    """Write a PNG picture of samples on their surface, atomically.

    The surface is shaded light grey, the samples are spheres coloured by class, the object
    fills the frame (an orthographic camera fitted to it), a legend counts each class.

    Parameters
    ----------
    path : str or path-like
        Target ``.png`` file; its folder must exist.
    points : (n, 3) float array
        Samples (or, with ``points`` only, an empty ``(0, 3)`` array and a mesh).
    normals : (n, 3) float array, optional
        Hides samples on the far side in the matplotlib drawing.
    classes : (n,) int array, optional
        Colours the samples by class (:data:`surfwbn.render.palette.CLASS_COLOURS`).
    radii : (n,) float array, optional
        Sphere radius of each sample, in the points' units (placed objects); by default
        :func:`sample_radius`.
    title : str
        Caption at the top left.
    planar : bool
        Draw the unit square in 2D (matplotlib) instead of a 3D view.
    vertices : (n_v, 3) float array, optional
        The surface's vertices, drawn shaded with ``faces``.
    faces : (n_f, 3) int array, optional
    cloud : (m, 3) float array, optional
        A point cloud's points, drawn small and grey as the surface (no faces).
    view : str
        One of :data:`VIEWS`.
    size : (width, height)
        Picture size in pixels, each in 64..8192.
    noun : str
        What a sample is, for the legend of one class (``"objects"``).
    renderer : str
        ``"auto"`` (pyvista off screen where it can render, matplotlib otherwise),
        ``"pyvista"`` or ``"matplotlib"``.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ValueError
        If the path does not end in ``.png``, the view or renderer is unknown or the size is
        out of range.
    """
    path = picture_path(path)
    width, height = (int(s) for s in size)
    if not (64 <= width <= 8192 and 64 <= height <= 8192):
        raise ValueError(f"picture size must lie within 64..8192 pixels, got {width}x{height}")
    if renderer not in ("auto", "pyvista", "matplotlib"):
        raise ValueError(f"renderer must be auto, pyvista or matplotlib, got {renderer!r}")
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    entries = legend_entries(classes, len(points), noun) if len(points) else []
    if planar:
        if classes is None and entries:
            entries = [(np.zeros(3), entries[0][1])]  # black dots on white, a stippling's look
        draw = _planar_drawing(points, classes, radii)
        return write_figure(path, draw, entries, title, (width, height), square=True)
    view_camera(view, np.zeros(3), np.ones(3))  # the view checked before any drawing
    scene = Scene(
        points=points,
        colours=class_rgb(np.zeros(len(points), int) if classes is None else classes),
        radii=np.broadcast_to(
            np.asarray(sample_radius(points) if radii is None else radii, dtype=np.float64), (len(points),)
        ),
        normals=None if normals is None else np.asarray(normals, dtype=np.float64),
        vertices=None if vertices is None or faces is None else np.asarray(vertices, dtype=np.float64),
        faces=None if vertices is None or faces is None else np.asarray(faces, dtype=np.int64),
        cloud=None if cloud is None else np.asarray(cloud, dtype=np.float64),
    )
    extent = scene.extent_points()
    camera = view_camera(view, extent.min(axis=0), extent.max(axis=0))
    band = _band_pixels(len(entries), title, width, height)
    image = None
    if renderer != "matplotlib":
        image = pyvista_image(scene, camera, (width, height - band), required=renderer == "pyvista")
    if image is not None:
        draw = _image_drawing(image)
    else:
        draw = painter_drawing(scene, camera, width / (height - band))
    return write_figure(path, draw, entries, title, (width, height), band=band)


def _band_pixels(n_entries: int, title: str, width: int, height: int) -> int:
    # the strip above the picture for the title and the legend: one line per five classes
    rows = max(1, -(-n_entries // _LEGEND_COLUMNS)) if n_entries else (1 if title else 0)
    if not rows:
        return 0
    return int(round(min(_BAND_MAX * height, rows * _BAND_ROW * height + _BAND_MARGIN * height)))


_LEGEND_COLUMNS = 5


# the title and legend strip, as shares of the picture's height: a line of text, the margin
# below the lines, and the most of the picture the strip may take
_BAND_ROW = 0.045


_BAND_MARGIN = 0.02


_BAND_MAX = 0.3


def write_figure(path, draw: Callable, entries, title: str, size, *, band: int = 0, square: bool = False):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    width, height = size
    dpi = 100.0
    figure = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor="white")
    if square:
        band = _band_pixels(len(entries), title, width, height)
        side = min(width, height - band) * 0.96
        axes = figure.add_axes(
            ((1 - side / width) / 2, (height - band - side) / 2 / height, side / width, side / height)
        )
    else:
        axes = figure.add_axes((0, 0, 1, 1 - band / height))
    draw(axes)
    font = max(6.0, 0.018 * height)
    if band:
        top = 1 - 0.5 * band / height
        if title:
            figure.text(0.015, top, title, ha="left", va="center", fontsize=font)
        if entries:
            handles = [
                Line2D([], [], marker="o", ls="", markersize=font * 0.8, color=rgb, label=label)
                for rgb, label in entries
            ]
            figure.legend(
                handles=handles,
                loc="center right",
                bbox_to_anchor=(0.995, top),
                ncol=min(len(handles), _LEGEND_COLUMNS),
                frameon=False,
                fontsize=font,
                handletextpad=0.2,
                columnspacing=1.2,
            )
    return save_png(figure, path, dpi=dpi, facecolor="white")


def _image_drawing(image: np.ndarray) -> Callable:
    def draw(axes) -> None:
        axes.imshow(image, interpolation="antialiased")
        axes.set_axis_off()

    return draw


def _planar_drawing(points: np.ndarray, classes: np.ndarray | None, radii: np.ndarray | None) -> Callable:
    def draw(axes) -> None:
        n = len(points)
        colour = "black" if classes is None else class_rgb(classes)
        if radii is None:
            # a dot's diameter a third of the hexagonal spacing, in points
            spacing = axes.bbox.height * 72.0 / axes.figure.dpi / np.sqrt(max(n, 1))
            dot = max((spacing / 3.0) ** 2, 0.1)
        else:
            dot = (2.0 * np.asarray(radii) * axes.bbox.height * 72.0 / axes.figure.dpi) ** 2
        axes.scatter(points[:, 0], points[:, 1], s=dot, c=colour, linewidths=0)
        axes.set_aspect("equal")
        axes.set_xlim(0, 1)
        axes.set_ylim(0, 1)
        axes.set_xticks([])
        axes.set_yticks([])

    return draw


def picture_path(path: str | os.PathLike) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"picture path must end in .png, got {path}")
    if not path.parent.is_dir() and str(path.parent):
        raise FileNotFoundError(f"picture folder does not exist: {path.parent}")
    return path


def save_png(figure, path: Path, **options) -> Path:
    # the PNG of a matplotlib figure, written whole or not at all; the figure is closed
    import matplotlib.pyplot as plt

    try:
        with atomic_write(path) as handle:
            figure.savefig(handle, format="png", **options)
    finally:
        plt.close(figure)
    return path
