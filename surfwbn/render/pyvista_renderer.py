"""The scene rendered off screen by PyVista (VTK), where an off-screen OpenGL (EGL or OSMesa) is available."""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from .camera import Camera, fit_frame, place_camera
from .palette import CLOUD_COLOUR, SURFACE_COLOUR
from .scene import Scene, splat_radius

__all__ = [
    "pyvista_image",
    "quiet_vtk",
    "sphere_mesh",
]


def pyvista_image(
    scene: Scene, camera: Camera, size: tuple[int, int], *, required: bool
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


def _pyvista_render(pyvista, scene: Scene, camera: Camera, size: tuple[int, int]) -> np.ndarray:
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
            half = fit_frame(camera, scene.extent_points(), size[0] / size[1]).half_height
            plotter.add_points(
                scene.cloud,
                color=CLOUD_COLOUR,
                point_size=max(2.0, 2 * splat_radius(scene.cloud) * size[1] / (2 * half)),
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
