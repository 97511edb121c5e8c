"""Pictures of the plane applications: stippling (PNG and SVG) and a scatterplot's abstraction."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..exchange.atomic import atomic_write
from .figures import picture_path, save_png
from .palette import class_rgb

__all__ = [
    "render_stippling_png",
    "write_stippling_svg",
    "render_abstraction_png",
]


def _dots_figure(points, colours, radius, width, height, size_inches, axes=None):
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection

    if axes is None:
        figure = plt.figure(figsize=(size_inches, size_inches * height / width))
        axes = figure.add_axes((0, 0, 1, 1))
    diameter = np.full(len(points), 2.0 * radius)
    axes.add_collection(
        EllipseCollection(
            diameter,
            diameter,
            np.zeros(len(points)),
            units="xy",
            offsets=points,
            offset_transform=axes.transData,
            facecolors=colours,
            linewidths=0,
        )
    )
    axes.set_xlim(0, width)
    axes.set_ylim(0, height)
    axes.set_aspect("equal")
    axes.set_axis_off()
    return axes


def render_stippling_png(
    path: str | os.PathLike,
    points: np.ndarray,
    colours: np.ndarray,
    radius: float,
    width: float,
    height: float,
    *,
    size_inches: float = 8.0,
    dpi: int = 150,
) -> Path:
    """Write a PNG of coloured dots on white, atomically (a stippling).

    Parameters
    ----------
    path : str or path-like
        Target ``.png`` file.
    points : (n, 2) float array
        Dot centres in [0, width] x [0, height], y up.
    colours : (n, 3) float array
        RGB of each dot.
    radius : float
        Dot radius, in the points' units.
    width, height : float
        The picture's extent.

    Returns
    -------
    pathlib.Path
    """
    import matplotlib

    matplotlib.use("Agg")

    path = picture_path(path)
    axes = _dots_figure(np.asarray(points)[:, :2], colours, radius, width, height, size_inches)
    figure = axes.figure
    return save_png(figure, path, dpi=dpi, facecolor="white")


def write_stippling_svg(
    path: str | os.PathLike,
    points: np.ndarray,
    colours: np.ndarray,
    radius: float,
    width: float,
    height: float,
    *,
    pixels_per_unit: float = 1000.0,
) -> Path:
    """Write coloured dots on white as an SVG file, atomically.

    Parameters
    ----------
    path : str or path-like
        Target ``.svg`` file.
    points : (n, 2) float array
        Dot centres in [0, width] x [0, height], y up (the SVG's y runs down).
    colours : (n, 3) float array
        RGB in [0, 1] of each dot.
    radius : float
        Dot radius, in the points' units.
    width, height : float
        The picture's extent.
    pixels_per_unit : float
        SVG user units per length unit (e.g. the image's longer side in pixels).

    Returns
    -------
    pathlib.Path
    """
    path = Path(path)
    if path.suffix.lower() != ".svg":
        raise ValueError(f"SVG path must end in .svg, got {path}")
    s = float(pixels_per_unit)
    rgb = np.clip(np.round(np.asarray(colours) * 255), 0, 255).astype(int)
    hexes = np.array([f"#{r:02x}{g:02x}{b:02x}" for r, g, b in rgb])
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width * s:.6g}" height="{height * s:.6g}" '
        f'viewBox="0 0 {width * s:.6g} {height * s:.6g}">',
        f'<rect width="{width * s:.6g}" height="{height * s:.6g}" fill="#ffffff"/>',
    ]
    # one group per colour keeps the file small
    for colour in dict.fromkeys(hexes.tolist()):
        members = np.asarray(points)[hexes == colour]
        lines.append(f'<g fill="{colour}">')
        lines += [
            f'<circle cx="{x * s:.2f}" cy="{(height - y) * s:.2f}" r="{radius * s:.3f}"/>' for x, y in members
        ]
        lines.append("</g>")
    lines.append("</svg>")
    with atomic_write(path) as handle:
        handle.write(("\n".join(lines) + "\n").encode("utf-8"))
    return path


def render_abstraction_png(
    path: str | os.PathLike,
    points: np.ndarray,
    labels: np.ndarray,
    representatives: np.ndarray,
    representative_labels: np.ndarray,
    names: tuple[str, ...],
    *,
    size_inches: float = 5.0,
    dpi: int = 150,
) -> Path:
    """Write a before/after PNG of a scatterplot abstraction, atomically.

    Parameters
    ----------
    path : str or path-like
        Target ``.png`` file.
    points : (m, 2) float array
        The original scatter, drawn left.
    labels : (m,) int array
    representatives : (n, 2) float array
        The representatives, drawn right on the same axes' limits.
    representative_labels : (n,) int array
    names : tuple of str
        Class names for the legend.

    Returns
    -------
    pathlib.Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = picture_path(path)
    points, representatives = np.asarray(points), np.asarray(representatives)
    figure, panels = plt.subplots(1, 2, figsize=(2 * size_inches, size_inches), sharex=True, sharey=True)
    # the original in a random order, so no class is drawn over all the others
    order = np.random.default_rng(0).permutation(len(points))
    panels[0].scatter(*points[order].T, s=2.0, c=class_rgb(labels[order]), linewidths=0)
    panels[0].set_title(f"{len(points)} points", fontsize=10)
    panels[1].scatter(*representatives.T, s=9.0, c=class_rgb(representative_labels), linewidths=0)
    panels[1].set_title(f"{len(representatives)} representatives", fontsize=10)
    for c, name in enumerate(names):
        panels[1].scatter([], [], s=12.0, color=class_rgb(np.array([c]))[0], label=name)
    panels[1].legend(loc="upper right", fontsize=8, frameon=False)
    for panel in panels:
        panel.set_aspect("equal")
        panel.set_xticks([])
        panel.set_yticks([])
    return save_png(figure, path, dpi=dpi, bbox_inches="tight")
