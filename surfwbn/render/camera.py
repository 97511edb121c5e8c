"""Orthographic cameras: the named views of an object, framed tightly; the pictures' and the viewer's."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .views import VIEWS

__all__ = [
    "Camera",
    "view_camera",
    "Frame",
    "fit_frame",
    "place_camera",
]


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
class Frame:
    """Where an orthographic camera looks and how much it sees, fitted tightly to an object.

    Attributes
    ----------
    focal : (3,) float array
        The point looked at: the middle of the object's projection, at its mean depth.
    half_height : float
        Half the height of the view, in the object's units.
    depth : float
        The object's extent along the view direction, plus one.
    """

    focal: np.ndarray
    half_height: float
    depth: float


def fit_frame(camera: Camera, points: np.ndarray, aspect: float) -> Frame:
    """The :class:`Frame` of ``camera`` that shows all of ``points`` (n, 3) with a small margin,
    in a picture ``aspect`` times as wide as it is high."""
    u, v, d = points @ camera.right, points @ camera.up, points @ camera.direction
    (u0, u1), (v0, v1) = (u.min(), u.max()), (v.min(), v.max())
    half = max((v1 - v0) / 2, (u1 - u0) / 2 / aspect) * (1 + 2 * _PAD)
    focal = camera.right * (u0 + u1) / 2 + camera.up * (v0 + v1) / 2 + camera.direction * d.mean()
    return Frame(focal=focal, half_height=float(half) or 1.0, depth=float(np.ptp(d)) + 1.0)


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
    frame = fit_frame(camera, np.asarray(points, dtype=np.float64), (x1 - x0) * width / ((y1 - y0) * height))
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
