"""Range scans of a mesh: grids of rays from several views, registered with a small error and merged.

A range scanner sees a surface from a few places: each view is a regular grid of rays, each
ray keeping the first surface it meets (none at grazing angles); the views overlap and are
registered with a small rigid error. The result is a :class:`~data_gen.scans.Scan`, written
and read as the other scans are (:mod:`data_gen.scans`).
"""

from __future__ import annotations

import numpy as np

from .scans import Scan, checked_fraction, face_geometry

__all__ = ["make_range_scan"]


def _view_directions(views: int) -> np.ndarray:
    # ``views`` directions spread evenly over the sphere (a Fibonacci spiral); (views, 3)
    k = np.arange(views) + 0.5
    z = 1.0 - 2.0 * k / views
    theta = np.pi * (1.0 + np.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z**2)
    return np.column_stack([r * np.cos(theta), r * np.sin(theta), z])


def _range_image(
    corners: np.ndarray, direction: np.ndarray, pitch: float, phase: np.ndarray, max_angle: float
) -> tuple[np.ndarray, np.ndarray]:
    # one orthographic range image looking along ``direction``: the first face each ray of a
    # grid of pitch ``pitch`` (shifted by ``phase`` pitches) meets, unless it meets it more
    # obliquely than ``max_angle``; the hit points and their faces
    helper = np.eye(3)[np.argmin(np.abs(direction))]
    e1 = np.cross(direction, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(direction, e1)
    uv = np.stack([corners @ e1, corners @ e2], axis=-1) / pitch - phase  # (f, 3, 2) in pitches
    depth = corners @ direction
    low = np.ceil(uv.min(axis=1) - 0.5).astype(np.int64)
    high = np.floor(uv.max(axis=1) - 0.5).astype(np.int64)
    size = np.maximum(high - low + 1, 0)
    count = size[:, 0] * size[:, 1]
    face = np.repeat(np.arange(len(corners)), count)
    local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    pixel = low[face] + np.column_stack([local % size[face, 0], local // size[face, 0]])
    # barycentric coordinates of the pixel centres in the projected faces
    a, b, c = uv[face, 0], uv[face, 1], uv[face, 2]
    x = pixel + 0.5 - a
    e, g = b - a, c - a
    det = e[:, 0] * g[:, 1] - e[:, 1] * g[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (x[:, 0] * g[:, 1] - x[:, 1] * g[:, 0]) / det
        t = (e[:, 0] * x[:, 1] - e[:, 1] * x[:, 0]) / det
    inside = (det != 0) & (s >= 0) & (t >= 0) & (s + t <= 1)
    face, pixel, s, t = face[inside], pixel[inside], s[inside], t[inside]
    z = depth[face, 0] + s * (depth[face, 1] - depth[face, 0]) + t * (depth[face, 2] - depth[face, 0])
    # the nearest hit per pixel
    order = np.lexsort((z, pixel[:, 1], pixel[:, 0]))
    pixel, face, s, t = pixel[order], face[order], s[order], t[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = np.any(pixel[1:] != pixel[:-1], axis=1)
    face, s, t = face[first], s[first], t[first]
    c = corners[face]
    points = c[:, 0] + s[:, None] * (c[:, 1] - c[:, 0]) + t[:, None] * (c[:, 2] - c[:, 0])
    normal = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    cosine = np.abs(normal @ direction) / np.maximum(np.linalg.norm(normal, axis=1), np.finfo(float).tiny)
    seen = cosine >= np.cos(max_angle)
    return points[seen], face[seen]


def _small_rotation(rng: np.random.Generator, angle: float) -> np.ndarray:
    # a rotation by ``angle`` radians about a random axis (Rodrigues)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def make_range_scan(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    views: int = 6,
    pitch: float = 0.01,
    max_angle: float = 75.0,
    misregistration: float = 0.0,
    noise: float = 0.0,
    seed: int | np.random.Generator | None = None,
) -> Scan:
    """Scan a mesh the way a range scanner does: grids of rays from several views, merged.

    Each view is an orthographic range image along one of ``views`` directions spread over
    the sphere: a square grid of rays ``pitch`` apart (its phase random), each keeping the
    first surface it meets unless it meets it more than ``max_angle`` degrees from head-on
    (a scanner loses grazing returns). The points of a view lie in rows, stretched where
    the surface slants; where views overlap, their grids interleave. Each view is moved by
    a small rigid registration error, a rotation by ``misregistration`` radians about the
    mesh's centre and a shift of ``misregistration`` diagonals, before they are merged.

    Parameters
    ----------
    vertices : (n_v, 3) float array
    faces : (n_f, 3) int array
    views : int
        Number of views (>= 1).
    pitch : float
        Spacing of the rays, relative to the bounding-box diagonal, in (0, 1).
    max_angle : float
        Most oblique return kept, in degrees, in (0, 90].
    misregistration : float
        Size of each view's registration error, in [0, 1).
    noise : float
        Standard deviation of the Gaussian noise per axis, relative to the diagonal.
    seed : None, int or numpy.random.Generator

    Returns
    -------
    Scan
        Its points view after view, no outliers; ``face_index`` is the face each ray met.

    Examples
    --------
    >>> import trimesh
    >>> box = trimesh.creation.box()
    >>> scan = make_range_scan(box.vertices, box.faces, views=6, pitch=0.02, seed=0)
    >>> bool(np.abs(np.abs(scan.points).max(axis=1) - 0.5).max() < 1e-12)  # on the box
    True
    """
    rng = np.random.default_rng(seed)
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if isinstance(views, bool) or not isinstance(views, (int, np.integer)) or views < 1:
        raise ValueError(f"views must be a positive integer, got {views!r}")
    pitch = float(pitch)
    if not (np.isfinite(pitch) and 0 < pitch < 1):
        raise ValueError(f"pitch must lie in (0, 1), got {pitch!r}")
    if not (np.isfinite(max_angle) and 0 < max_angle <= 90):
        raise ValueError(f"max_angle must lie in (0, 90] degrees, got {max_angle!r}")
    misregistration = checked_fraction(misregistration, "misregistration")
    noise = checked_fraction(noise, "noise")
    corners, double_area, face_normals = face_geometry(vertices, faces)
    diagonal = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    all_points, all_normals, all_faces = [], [], []
    for direction in _view_directions(int(views)):
        points, face = _range_image(
            corners, direction, pitch * diagonal, rng.random(2), np.radians(float(max_angle))
        )
        normals = face_normals[face]
        if misregistration:
            rotation = _small_rotation(rng, misregistration)
            shift = rng.normal(size=3)
            shift *= misregistration * diagonal / np.linalg.norm(shift)
            points = (points - centre) @ rotation.T + centre + shift
            normals = normals @ rotation.T
        all_points.append(points)
        all_normals.append(normals)
        all_faces.append(face)
    points = np.concatenate(all_points)
    points = points + rng.normal(scale=noise * diagonal, size=points.shape)
    settings = dict(
        views=int(views),
        pitch=pitch,
        max_angle=float(max_angle),
        misregistration=misregistration,
        noise=noise,
        seed=seed if isinstance(seed, (int, np.integer)) else None,
    )
    return Scan(
        points=points,
        normals=np.concatenate(all_normals),
        outlier=np.zeros(len(points), dtype=bool),
        face_index=np.concatenate(all_faces),
        diagonal=diagonal,
        settings=settings,
    )
