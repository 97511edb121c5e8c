"""Pictures of samples (matplotlib, off-screen). Sits on top of the library: nothing imports it."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ._atomic import atomic_write

__all__ = [
    "render_samples_png",
    "render_analysis_png",
    "render_stippling_png",
    "write_stippling_svg",
    "render_abstraction_png",
]


def _class_colours(classes: np.ndarray) -> np.ndarray:
    import matplotlib

    palette = matplotlib.colormaps["tab10"].colors
    return np.asarray([palette[c % len(palette)] for c in np.asarray(classes)])


def render_samples_png(
    path: str | os.PathLike,
    points: np.ndarray,
    normals: np.ndarray | None = None,
    *,
    classes: np.ndarray | None = None,
    radii: np.ndarray | None = None,
    title: str = "",
    planar: bool = False,
    size_inches: float = 6.0,
    dpi: int = 150,
) -> Path:
    """Write a PNG picture of samples, atomically.

    Parameters
    ----------
    path : str or path-like
        Target ``.png`` file.
    points : (n, 3) float array
    normals : (n, 3) float array, optional
        Used for shading (Lambert against a fixed light) on 3D views, and to hide the far
        side.
    classes : (n,) int array, optional
        Colours the samples by class.
    radii : (n,) float array, optional
        Draw each sample as a disc of this radius (in the points' units, e.g. placed
        objects) instead of a dot of one size.
    title : str
        Caption above the picture.
    planar : bool
        Draw the x-y plane only (the unit square) instead of a 3D view.

    Returns
    -------
    pathlib.Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = _picture_path(path)
    points = np.asarray(points)
    n = len(points)
    dot = float(np.clip(4000.0 / max(n, 1), 0.3, 12.0))
    if radii is not None:
        # marker area in points^2 of a disc of that radius, the view spanning the bounding box
        span = float(np.ptp(points, axis=0).max()) or 1.0
        dot = (2.0 * np.asarray(radii) / span * 72.0 * size_inches * 0.5) ** 2
    figure = plt.figure(figsize=(size_inches, size_inches))
    if planar:
        axes = figure.add_subplot(111)
        colour = "black" if classes is None else _class_colours(classes)
        axes.scatter(points[:, 0], points[:, 1], s=dot, c=colour, linewidths=0)
        axes.set_aspect("equal")
        axes.set_xlim(0, 1)
        axes.set_ylim(0, 1)
        axes.set_xticks([])
        axes.set_yticks([])
    else:
        # two views, front and back, y up (the usual convention of OBJ files); samples
        # whose normal faces away from the camera are hidden so the far side does not
        # show through
        figure.set_size_inches(2 * size_inches, size_inches)
        low, high = points.min(axis=0), points.max(axis=0)
        centre, half = (low + high) / 2, (high - low).max() / 2
        light = np.array([0.3, 0.8, 0.5]) / np.linalg.norm([0.3, 0.8, 0.5])
        for panel, azimuth in enumerate((-60.0, 120.0)):
            axes = figure.add_subplot(1, 2, panel + 1, projection="3d")
            axes.view_init(elev=20, azim=azimuth, vertical_axis="y")
            visible = np.ones(n, dtype=bool)
            shade = np.full(n, 0.7)
            if normals is not None:
                elevation, azim = np.radians(20.0), np.radians(azimuth)
                # camera direction for vertical_axis="y": matplotlib rotates (x, y, z) -> (z, x, y)
                toward = np.array(
                    [np.cos(elevation) * np.sin(azim), np.sin(elevation), np.cos(elevation) * np.cos(azim)]
                )
                visible = np.asarray(normals) @ toward > -0.05
                shade = 0.3 + 0.7 * np.abs(np.asarray(normals) @ light)
            if classes is None:
                colour = {"c": shade[visible], "cmap": "viridis", "vmin": 0, "vmax": 1}
            else:
                colour = {"c": _class_colours(classes[visible]) * shade[visible, None]}
            axes.scatter(
                points[visible, 0],
                points[visible, 1],
                points[visible, 2],
                s=dot if np.ndim(dot) == 0 else dot[visible],
                linewidths=0,
                depthshade=False,
                **colour,
            )
            for setter, c in zip((axes.set_xlim, axes.set_ylim, axes.set_zlim), centre, strict=True):
                setter(c - half, c + half)
            axes.set_box_aspect((1, 1, 1))
            axes.set_axis_off()
    if title:
        figure.suptitle(title, fontsize=10)
    try:
        with atomic_write(path) as handle:
            figure.savefig(handle, format="png", dpi=dpi, bbox_inches="tight")
    finally:
        plt.close(figure)
    return path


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
    import matplotlib.pyplot as plt

    path = _picture_path(path)
    axes = _dots_figure(np.asarray(points)[:, :2], colours, radius, width, height, size_inches)
    figure = axes.figure
    try:
        with atomic_write(path) as handle:
            figure.savefig(handle, format="png", dpi=dpi, facecolor="white")
    finally:
        plt.close(figure)
    return path


def _picture_path(path: str | os.PathLike) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"picture path must end in .png, got {path}")
    if not path.parent.is_dir() and str(path.parent):
        raise FileNotFoundError(f"picture folder does not exist: {path.parent}")
    return path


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

    path = _picture_path(path)
    points, representatives = np.asarray(points), np.asarray(representatives)
    figure, panels = plt.subplots(1, 2, figsize=(2 * size_inches, size_inches), sharex=True, sharey=True)
    # the original in a random order, so no class is drawn over all the others
    order = np.random.default_rng(0).permutation(len(points))
    panels[0].scatter(*points[order].T, s=2.0, c=_class_colours(labels[order]), linewidths=0)
    panels[0].set_title(f"{len(points)} points", fontsize=10)
    panels[1].scatter(*representatives.T, s=9.0, c=_class_colours(representative_labels), linewidths=0)
    panels[1].set_title(f"{len(representatives)} representatives", fontsize=10)
    for c, name in enumerate(names):
        panels[1].scatter([], [], s=12.0, color=_class_colours(np.array([c]))[0], label=name)
    panels[1].legend(loc="upper right", fontsize=8, frameon=False)
    for panel in panels:
        panel.set_aspect("equal")
        panel.set_xticks([])
        panel.set_yticks([])
    try:
        with atomic_write(path) as handle:
            figure.savefig(handle, format="png", dpi=dpi, bbox_inches="tight")
    finally:
        plt.close(figure)
    return path


def render_analysis_png(
    path: str | os.PathLike, panels, *, column_inches: float = 3.2, dpi: int = 130
) -> Path:
    """Spectra of several point sets side by side, as in the paper's figures; atomically.

    One column per set: the spectrum image (the periodogram on the square, the DDA
    spectrum on a surface), the radial mean (with, on the square, the RDF-based radial
    power of PSA and its nu_eff) and the anisotropy in dB.

    Parameters
    ----------
    path : str or path-like
        Target ``.png`` file.
    panels : sequence of (str, surfwbn.analysis.SetAnalysis)
        A title and the analysis of each set.

    Returns
    -------
    pathlib.Path
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ValueError(f"picture path must end in .png, got {path}")
    if not path.parent.is_dir() and str(path.parent):
        raise FileNotFoundError(f"picture folder does not exist: {path.parent}")
    columns = max(len(panels), 1)
    figure, axes = plt.subplots(
        3, columns, figsize=(column_inches * columns, column_inches * 2.6), squeeze=False
    )
    for column, (title, result) in enumerate(panels):
        top, middle, bottom = axes[:, column]
        if result.plane is not None:
            gram = result.plane.periodogram
            extent = gram.wavenumbers[[0, -1]] / np.sqrt(result.n)
            image = gram.power.copy()
            image[len(image) // 2, len(image) // 2] = np.nan  # the DC term
            top.imshow(
                np.clip(image, 0, 4), cmap="gray", origin="lower", extent=[*extent, *extent], vmin=0, vmax=4
            )
            middle.plot(
                result.plane.periodogram_frequency,
                result.plane.periodogram_mean,
                color="0.7",
                lw=0.8,
                label="periodogram",
            )
            middle.plot(
                result.plane.radial.frequency, result.plane.radial.power, color="k", lw=1.0, label="from g(r)"
            )
            middle.axvline(
                result.plane.effective_nyquist,
                color="tab:red",
                lw=0.8,
                ls=":",
                label=f"ν_eff {result.plane.effective_nyquist:.2f}",
            )
            middle.set_xlim(0, extent[1])
            middle.legend(fontsize=6, loc="lower right")
            bottom.plot(result.plane.periodogram_frequency, result.plane.anisotropy_db, color="k", lw=0.8)
            bottom.set_xlim(0, extent[1])
            stats = f"Ω {result.plane.oscillation:.2f}"
        elif result.dda is not None:
            dda = result.dda
            extent = [dda.image_frequency[0], dda.image_frequency[-1]] * 2
            top.imshow(np.clip(dda.image, 0, 4), cmap="gray", origin="lower", extent=extent, vmin=0, vmax=4)
            middle.plot(dda.frequency, dda.radial_power, color="k", lw=1.0, label="DDA")
            middle.set_xlim(0, dda.frequency[-1])
            # the ring variance over a near-zero mean says nothing inside the hole
            shown = np.where(dda.image_mean > 0.2, dda.anisotropy_db, np.nan)
            bottom.plot(dda.ring_frequency, shown, color="k", lw=0.8)
            bottom.set_xlim(0, dda.frequency[-1])
            bottom.set_ylim(-30, 10)
            stats = f"{dda.anchors} anchors"
        else:
            top.text(
                0.5,
                0.5,
                "no spectrum\n(no sample away from the boundary)",
                ha="center",
                va="center",
                transform=top.transAxes,
                fontsize=7,
            )
            stats = ""
        top.set_title(
            f"{title}\nδ_min {result.spacing.delta_min:.2f}  δ_avg {result.spacing.delta_avg:.2f}  "
            f"Q6 {result.orientational_order:.2f}  {stats}",
            fontsize=7,
        )
        top.set_xlabel("frequency / √(N/A)", fontsize=7)
        middle.axhline(1.0, color="0.5", lw=0.5, ls="--")
        middle.set_ylim(0, 4)
        middle.set_ylabel("radial mean power", fontsize=7)
        bottom.axhline(0.0, color="0.5", lw=0.5, ls="--")
        if result.dda is None:
            bottom.set_ylim(-15, 10)
        bottom.set_ylabel("anisotropy (dB)", fontsize=7)
        bottom.set_xlabel("frequency / √(N/A)", fontsize=7)
        for axis in (top, middle, bottom):
            axis.tick_params(labelsize=6)
    figure.tight_layout()
    try:
        with atomic_write(path) as handle:
            figure.savefig(handle, format="png", dpi=dpi)
    finally:
        plt.close(figure)
    return path
