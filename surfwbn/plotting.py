"""Pictures of samples, off-screen: pyvista (VTK) for surfaces, matplotlib for the plane and spectra.

Samples on a surface are drawn by :func:`render_samples_png`: the surface shaded light grey,
the samples on it as small spheres coloured by class (:data:`surfwbn.convert.CLASS_COLOURS`,
matplotlib's ``tab10``), framed tightly from one of :data:`VIEWS`, with a legend of the
classes. pyvista renders it where it and an off-screen OpenGL (EGL or OSMesa) are available;
matplotlib draws the same picture otherwise. Sits on top of the library: nothing imports it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .exchange.atomic import atomic_write
from .render.views import VIEWS

__all__ = [
    "VIEWS",
    "Camera",
    "view_camera",
    "legend_entries",
    "sample_radius",
    "surface_geometry",
    "place_camera",
    "sphere_mesh",
    "render_samples_png",
    "render_analysis_png",
    "render_stippling_png",
    "write_stippling_svg",
    "render_abstraction_png",
]

#: Picture size in pixels (width, height) unless asked otherwise.
DEFAULT_SIZE = (1200, 900)
SURFACE_COLOUR = (0.84, 0.84, 0.82)
CLOUD_COLOUR = (0.72, 0.72, 0.72)
#: Sample sphere radius over the median distance of a sample to its nearest neighbour.
SPHERE_SCALE = 0.28
_ISO_DEGREES = (35.0, 25.0)  # azimuth about y, elevation
_PAD = 0.03  # margin around the object, a fraction of the frame


@dataclass(frozen=True)
class Camera:
    """An orthographic camera: unit vectors, all (3,).

    Attributes
    ----------
    direction : (3,) float array
        From the object toward the camera.
    up : (3,) float array
        The picture's up.
    right : (3,) float array
        The picture's right, ``up x direction``.
    """

    direction: np.ndarray
    up: np.ndarray
    right: np.ndarray


def view_camera(view: str, low: np.ndarray, high: np.ndarray) -> Camera:
    """The camera of a named view of an object with this bounding box.

    Parameters
    ----------
    view : str
        One of :data:`VIEWS`.
    low, high : (3,) float arrays
        The object's bounding box; ``auto`` turns toward its larger vertical face.

    Returns
    -------
    Camera

    Raises
    ------
    ValueError
        If ``view`` is not one of :data:`VIEWS`.
    """
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    y, z, x = np.eye(3)[1], np.eye(3)[2], np.eye(3)[0]
    if view == "top":
        return _camera(y, -z)
    if view in ("front", "back", "side"):
        return _camera({"front": z, "back": -z, "side": x}[view], y)
    extent = np.asarray(high, dtype=np.float64) - np.asarray(low, dtype=np.float64)
    # the face seen from the front spans x by y, the one seen from the side z by y
    base = x if view == "auto" and extent[2] > extent[0] else z
    across = np.cross(y, base)
    azimuth, elevation = np.radians(_ISO_DEGREES)
    direction = (
        np.cos(elevation) * (np.cos(azimuth) * base + np.sin(azimuth) * across) + np.sin(elevation) * y
    )
    return _camera(direction, y)


def _camera(direction: np.ndarray, up: np.ndarray) -> Camera:
    direction = direction / np.linalg.norm(direction)
    right = np.cross(up, direction)
    right /= np.linalg.norm(right)
    return Camera(direction=direction, up=np.cross(direction, right), right=right)


@dataclass(frozen=True)
class _Frame:
    # where the camera looks and how much it sees: the tight orthographic framing
    focal: np.ndarray
    half_height: float
    depth: float


def _frame(camera: Camera, points: np.ndarray, aspect: float) -> _Frame:
    u, v, d = points @ camera.right, points @ camera.up, points @ camera.direction
    (u0, u1), (v0, v1) = (u.min(), u.max()), (v.min(), v.max())
    half = max((v1 - v0) / 2, (u1 - u0) / 2 / aspect) * (1 + 2 * _PAD)
    focal = camera.right * (u0 + u1) / 2 + camera.up * (v0 + v1) / 2 + camera.direction * d.mean()
    return _Frame(focal=focal, half_height=float(half) or 1.0, depth=float(np.ptp(d)) + 1.0)


def legend_entries(classes: np.ndarray | None, n: int, noun: str = "samples") -> list[tuple[np.ndarray, str]]:
    """The legend of a picture: ``(rgb in [0, 1], "class i: count")`` per class present.

    Parameters
    ----------
    classes : (n,) int array, optional
        None for one class, whose entry reads ``"n samples"``.
    n : int
        Number of samples.
    noun : str
        What the samples are (``"objects"`` for a placement).
    """
    from .convert import CLASS_COLOURS

    if classes is None:
        return [(CLASS_COLOURS[0] / 255.0, f"{n} {noun}")]
    labels, counts = np.unique(np.asarray(classes), return_counts=True)
    return [
        (CLASS_COLOURS[c % len(CLASS_COLOURS)] / 255.0, f"class {c}: {k}")
        for c, k in zip(labels.tolist(), counts.tolist(), strict=True)
    ]


def sample_radius(points: np.ndarray) -> float:
    """Radius of the spheres that show samples: :data:`SPHERE_SCALE` times their median spacing.

    The spacing is the median distance of a sample to its nearest neighbour (the hexagonal
    spacing, for blue noise), so neighbouring spheres stay apart at any count.
    """
    from scipy.spatial import cKDTree

    points = np.asarray(points, dtype=np.float64)
    if len(points) < 2:
        return _fallback_radius(points)
    distance, _ = cKDTree(points).query(points, k=2)
    spacing = float(np.median(distance[:, 1]))
    return SPHERE_SCALE * (spacing or 1e-3 * float(np.ptp(points, axis=0).max()))


def surface_geometry(surface) -> dict[str, np.ndarray]:
    """What :func:`render_samples_png` draws of a surface: a mesh's faces or a point cloud's points.

    Parameters
    ----------
    surface : surfwbn.surface.Surface or surfwbn.pointcloud.PointSurface

    Returns
    -------
    dict
        Keyword arguments of :func:`render_samples_png`; a cloud of more than 200,000 points
        is thinned evenly (every k-th point) to that many.
    """
    faces = getattr(surface, "faces", None)
    if faces is not None:
        return {"vertices": surface.vertices, "faces": faces}
    points = np.asarray(surface.points)
    return {"cloud": points[:: max(1, -(-len(points) // _MAX_CLOUD))]}


_MAX_CLOUD = 200_000


def _splat_radius(cloud: np.ndarray) -> float:
    """Radius of a cloud point's disc: the median distance to the 4th nearest neighbour.

    Discs this wide overlap everywhere (even where a random scan is sparse), so the cloud
    looks like an opaque surface that hides its far side.
    """
    from scipy.spatial import cKDTree

    cloud = np.asarray(cloud, dtype=np.float64)
    if len(cloud) < 5:
        return _fallback_radius(cloud)
    distance, _ = cKDTree(cloud).query(cloud, k=5)
    return float(np.median(distance[:, 4]))


def _fallback_radius(points: np.ndarray) -> float:
    # too few points to have a spacing: a small share of their extent, or of a unit one
    extent = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    return _FALLBACK_SHARE * (extent or 1.0)


#: The radius of a mark among too few points to have a spacing, relative to their extent.
_FALLBACK_SHARE = 0.01


def _class_colours(classes: np.ndarray) -> np.ndarray:
    from .convert import class_colours

    return class_colours(classes) / 255.0


@dataclass(frozen=True)
class _Scene:
    # what a 3D picture shows, in the data's units
    points: np.ndarray  # (n, 3) samples
    colours: np.ndarray  # (n, 3) rgb in [0, 1]
    radii: np.ndarray  # (n,)
    normals: np.ndarray | None  # (n, 3)
    vertices: np.ndarray | None  # (n_v, 3) the surface, with faces
    faces: np.ndarray | None  # (n_f, 3)
    cloud: np.ndarray | None  # (m, 3) a point cloud's points, drawn grey

    def extent_points(self) -> np.ndarray:
        parts = [self.points] + [a for a in (self.vertices, self.cloud) if a is not None and len(a)]
        return np.vstack(parts)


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
        Colours the samples by class (:data:`surfwbn.convert.CLASS_COLOURS`).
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
    path = _picture_path(path)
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
        return _write_figure(path, draw, entries, title, (width, height), square=True)
    view_camera(view, np.zeros(3), np.ones(3))  # the view checked before any drawing
    scene = _Scene(
        points=points,
        colours=_class_colours(np.zeros(len(points), int) if classes is None else classes),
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
        image = _pyvista_image(scene, camera, (width, height - band), required=renderer == "pyvista")
    if image is not None:
        draw = _image_drawing(image)
    else:
        draw = _painter_drawing(scene, camera, width / (height - band))
    return _write_figure(path, draw, entries, title, (width, height), band=band)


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


def _write_figure(path, draw: Callable, entries, title: str, size, *, band: int = 0, square: bool = False):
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
    return _save_png(figure, path, dpi=dpi, facecolor="white")


def _image_drawing(image: np.ndarray) -> Callable:
    def draw(axes) -> None:
        axes.imshow(image, interpolation="antialiased")
        axes.set_axis_off()

    return draw


def _planar_drawing(points: np.ndarray, classes: np.ndarray | None, radii: np.ndarray | None) -> Callable:
    def draw(axes) -> None:
        n = len(points)
        colour = "black" if classes is None else _class_colours(classes)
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


# the brightness of a face turned edge-on to the light in the matplotlib drawing (faces
# facing it are at 1), so that no part of the surface goes black
_AMBIENT = 0.35


def _painter_drawing(scene: _Scene, camera: Camera, aspect: float) -> Callable:
    """The matplotlib fallback: an orthographic drawing, far to near (the painter's algorithm).

    Triangles are shaded against a light over the camera's shoulder; samples are discs
    sorted with them by depth, so the near side hides the far one.
    """
    from matplotlib.collections import PolyCollection

    frame = _frame(camera, scene.extent_points(), aspect)
    light = camera.direction + 0.5 * camera.up + 0.3 * camera.right
    light /= np.linalg.norm(light)
    polygons, depths, colours = [], [], []
    if scene.faces is not None:
        corners = scene.vertices[scene.faces]  # (n_f, 3, 3)
        normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
        shade = _AMBIENT + (1 - _AMBIENT) * np.abs(normals @ light)
        polygons.append(np.stack([corners @ camera.right, corners @ camera.up], axis=-1))
        depths.append(corners.mean(axis=1) @ camera.direction)
        colours.append(shade[:, None] * np.asarray(SURFACE_COLOUR))
    if scene.cloud is not None and len(scene.cloud):
        r = _splat_radius(scene.cloud)
        polygons.append(_discs(scene.cloud, np.full(len(scene.cloud), r), camera, corners=4))
        depths.append(scene.cloud @ camera.direction)
        colours.append(np.tile(CLOUD_COLOUR, (len(scene.cloud), 1)))
    keep = np.ones(len(scene.points), dtype=bool)
    if scene.normals is not None:
        keep = scene.normals @ camera.direction > -0.1
    if keep.any():
        shown = scene.points[keep]
        polygons.append(_discs(shown, scene.radii[keep], camera, corners=12))
        # a sample lies on the surface: in front of the triangles around it
        depths.append(shown @ camera.direction + scene.radii[keep])
        colours.append(scene.colours[keep])

    def draw(axes) -> None:
        if polygons:
            # one list of polygons with ragged corner counts, drawn far to near
            flat = [poly for group in polygons for poly in group]
            order = np.argsort(np.concatenate(depths), kind="stable")
            faces = np.concatenate(colours)[order]
            collection = PolyCollection(
                [flat[i] for i in order], facecolors=faces, edgecolors=faces, linewidths=0.15
            )
            axes.add_collection(collection)
        u, v = frame.focal @ camera.right, frame.focal @ camera.up
        h = frame.half_height
        axes.set_xlim(u - h * aspect, u + h * aspect)
        axes.set_ylim(v - h, v + h)
        axes.set_aspect("equal")
        axes.set_axis_off()

    return draw


def _discs(centres: np.ndarray, radii: np.ndarray, camera: Camera, *, corners: int) -> np.ndarray:
    # regular polygons facing the camera, (n, corners, 2) in the picture's coordinates
    angle = np.linspace(0, 2 * np.pi, corners, endpoint=False)
    ring = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    middle = np.stack([centres @ camera.right, centres @ camera.up], axis=-1)
    return middle[:, None, :] + radii[:, None, None] * ring[None]


def _pyvista_image(
    scene: _Scene, camera: Camera, size: tuple[int, int], *, required: bool
) -> np.ndarray | None:
    """The scene rendered off screen by pyvista, (height, width, 3) uint8; None where it cannot render."""
    try:
        import pyvista
    except ImportError:
        if required:
            raise ImportError("the pyvista renderer needs pyvista: pip install 'surfwbn[viewer]'") from None
        return None
    try:
        return _pyvista_render(pyvista, scene, camera, size)
    except (RuntimeError, OSError, AttributeError) as error:
        if required:
            raise RuntimeError(f"pyvista could not render off screen: {error}") from None
        return None


def quiet_vtk() -> None:
    """Keep VTK from logging its X-window warning before it falls back to EGL or OSMesa."""
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return
    import vtk

    vtk.vtkLogger.SetStderrVerbosity(vtk.vtkLogger.VERBOSITY_ERROR)


def sphere_mesh(
    points: np.ndarray, radii: np.ndarray, arrays: Mapping[str, np.ndarray], *, subdivisions: int = 1
):
    """One pyvista mesh of a sphere per point, built with numpy (a glyph filter is much slower).

    Parameters
    ----------
    points : (n, 3) float array
    radii : (n,) float array
    arrays : mapping of str to (n, ...) arrays
        Point data: each point's value repeated on its sphere's vertices (e.g. an RGB ``colour``).
    subdivisions : int
        Of the icosphere: 1 gives each sphere 42 vertices, 2 gives it 162.
    """
    import pyvista

    sphere = pyvista.Icosphere(radius=1.0, nsub=subdivisions)
    template, faces = np.asarray(sphere.points, dtype=np.float64), sphere.regular_faces
    points = np.asarray(points, dtype=np.float64)
    n, k = len(points), len(template)
    vertices = (points[:, None, :] + np.asarray(radii)[:, None, None] * template[None]).reshape(-1, 3)
    all_faces = (faces[None] + (k * np.arange(n))[:, None, None]).reshape(-1, 3)
    mesh = pyvista.PolyData.from_regular_faces(vertices, all_faces)
    mesh.point_data["Normals"] = np.tile(template, (n, 1))
    mesh.point_data.active_normals_name = "Normals"
    for name, values in arrays.items():
        mesh.point_data[name] = np.repeat(np.asarray(values), k, axis=0)
    return mesh


def place_camera(
    plotter,
    camera: Camera,
    points: np.ndarray,
    *,
    region: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0),
) -> None:
    """Point a pyvista plotter's camera as ``camera`` says, orthographic and fitted tightly to ``points``.

    Parameters
    ----------
    plotter : pyvista.Plotter
    camera : Camera
    points : (n, 3) float array
        What must be seen (the surface's vertices and the samples).
    region : (x0, y0, x1, y1)
        The part of the window, in fractions of its width and height, the points fill (the
        rest is left to text, legends and widgets).
    """
    width, height = plotter.window_size
    x0, y0, x1, y1 = region
    if not (0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1):
        raise ValueError(
            f"region must be (x0, y0, x1, y1) with 0 <= x0 < x1 <= 1, 0 <= y0 < y1 <= 1, got {region}"
        )
    frame = _frame(camera, np.asarray(points, dtype=np.float64), (x1 - x0) * width / ((y1 - y0) * height))
    half = frame.half_height / (y1 - y0)  # the whole window's half height
    # the object's centre sits at the region's centre
    shift = camera.right * ((x0 + x1) - 1) * half * width / height + camera.up * ((y0 + y1) - 1) * half
    focal = frame.focal - shift
    plotter.enable_parallel_projection()
    plotter.camera.focal_point = tuple(focal)
    plotter.camera.position = tuple(focal + camera.direction * 2 * frame.depth)
    plotter.camera.up = tuple(camera.up)
    plotter.camera.parallel_scale = half
    plotter.reset_camera_clipping_range()


def _pyvista_render(pyvista, scene: _Scene, camera: Camera, size: tuple[int, int]) -> np.ndarray:
    quiet_vtk()
    plotter = pyvista.Plotter(off_screen=True, window_size=list(size))
    try:
        plotter.set_background("white")
        if scene.faces is not None:
            faces = np.column_stack([np.full(len(scene.faces), 3), scene.faces]).ravel()
            surface = pyvista.PolyData(scene.vertices, faces)
            plotter.add_mesh(surface, color=SURFACE_COLOUR, smooth_shading=True, specular=0.1, ambient=0.15)
        if scene.cloud is not None and len(scene.cloud):
            # splats as wide as the cloud's spacing (in pixels), so the cloud hides its far side
            half = _frame(camera, scene.extent_points(), size[0] / size[1]).half_height
            plotter.add_points(
                scene.cloud,
                color=CLOUD_COLOUR,
                point_size=max(2.0, 2 * _splat_radius(scene.cloud) * size[1] / (2 * half)),
                render_points_as_spheres=False,  # flat: the samples' spheres stand out of it
                lighting=False,
            )
        if len(scene.points):
            rgb = np.round(scene.colours * 255).astype(np.uint8)
            detail = 2 if len(scene.points) <= 20000 else 1
            spheres = sphere_mesh(scene.points, scene.radii, {"colour": rgb}, subdivisions=detail)
            plotter.add_mesh(
                spheres, scalars="colour", rgb=True, smooth_shading=True, specular=0.2, ambient=0.3
            )
        place_camera(plotter, camera, scene.extent_points())
        plotter.enable_anti_aliasing("ssaa")
        return np.asarray(plotter.screenshot(return_img=True))[..., :3].copy()
    finally:
        plotter.close()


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

    path = _picture_path(path)
    axes = _dots_figure(np.asarray(points)[:, :2], colours, radius, width, height, size_inches)
    figure = axes.figure
    return _save_png(figure, path, dpi=dpi, facecolor="white")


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
    return _save_png(figure, path, dpi=dpi, bbox_inches="tight")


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
    return _save_png(figure, path, dpi=dpi)


def _save_png(figure, path: Path, **options) -> Path:
    # the PNG of a matplotlib figure, written whole or not at all; the figure is closed
    import matplotlib.pyplot as plt

    try:
        with atomic_write(path) as handle:
            figure.savefig(handle, format="png", **options)
    finally:
        plt.close(figure)
    return path
