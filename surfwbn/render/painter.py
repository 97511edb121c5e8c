"""The matplotlib fallback of the 3D picture: an orthographic drawing, far to near."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .camera import Camera, fit_frame
from .palette import CLOUD_COLOUR, SURFACE_COLOUR
from .scene import Scene, splat_radius

__all__ = [
    "painter_drawing",
]


# the brightness of a face turned edge-on to the light in the matplotlib drawing (faces
# facing it are at 1), so that no part of the surface goes black
_AMBIENT = 0.35


def painter_drawing(scene: Scene, camera: Camera, aspect: float) -> Callable:
    """The matplotlib fallback: an orthographic drawing, far to near (the painter's algorithm).

    Triangles are shaded against a light over the camera's shoulder; samples are discs
    sorted with them by depth, so the near side hides the far one.
    """
    from matplotlib.collections import PolyCollection

    frame = fit_frame(camera, scene.extent_points(), aspect)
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
        r = splat_radius(scene.cloud)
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
