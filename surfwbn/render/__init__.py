"""Pictures: cameras, renderers, figures and the class palette.

:func:`render_samples_png` draws samples on their surface (PyVista off screen, or
matplotlib's painter's drawing where VTK cannot render); the plane's applications and the
spectra have figures of their own. The viewer (``surfwbn_viewer``) shares the cameras
(:mod:`.camera`), the spheres (:mod:`.pyvista_renderer`) and the palette (:mod:`.palette`).

Modules: ``views`` (the named views), ``palette`` (class colours, legend), ``camera``
(orthographic cameras fitted to an object), ``scene`` (what a 3D picture shows),
``pyvista_renderer`` and ``painter`` (the two renderers), ``figures`` (the PNG of samples),
``applications`` (stippling and abstraction pictures), ``spectra`` (the analysis figure).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .applications import render_abstraction_png, render_stippling_png, write_stippling_svg
    from .camera import Camera, place_camera, view_camera
    from .figures import render_samples_png
    from .palette import CLASS_COLOURS, class_colours, legend_entries
    from .pyvista_renderer import quiet_vtk, sphere_mesh
    from .scene import sample_radius, surface_geometry
    from .spectra import render_analysis_png
    from .views import VIEWS

# the names import their modules on first use (PEP 562): the palette and the views load no
# plotting library, and the palette sits below the rest of the package (surfwbn.convert uses it)
__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "VIEWS": ".views",
        "CLASS_COLOURS": ".palette",
        "class_colours": ".palette",
        "legend_entries": ".palette",
        "Camera": ".camera",
        "view_camera": ".camera",
        "place_camera": ".camera",
        "sample_radius": ".scene",
        "surface_geometry": ".scene",
        "quiet_vtk": ".pyvista_renderer",
        "sphere_mesh": ".pyvista_renderer",
        "render_samples_png": ".figures",
        "render_stippling_png": ".applications",
        "write_stippling_svg": ".applications",
        "render_abstraction_png": ".applications",
        "render_analysis_png": ".spectra",
    },
)

__all__ = [
    "VIEWS",
    "CLASS_COLOURS",
    "class_colours",
    "legend_entries",
    "Camera",
    "view_camera",
    "place_camera",
    "sample_radius",
    "surface_geometry",
    "quiet_vtk",
    "sphere_mesh",
    "render_samples_png",
    "render_stippling_png",
    "write_stippling_svg",
    "render_abstraction_png",
    "render_analysis_png",
]
