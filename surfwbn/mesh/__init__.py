"""Triangle meshes: the Surface, its refinement, closest points and sharp feature lines.

Modules: ``surface`` (:class:`Surface` and its builder, refinement, vertex normals),
``projection`` (closest points, and MLS onto a mesh's pieces or a cloud), ``features``
(sharp feature lines and the samples held on them).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .features import FeatureLines, project_onto_lines, sharp_lines
    from .projection import (
        MLSProjector,
        Projection,
        SurfaceProjector,
        build_mls_projector,
        build_projector,
        project,
    )
    from .surface import (
        RefinedSurface,
        Surface,
        make_surface,
        planar_rectangle,
        refine,
        unit_square,
        vertex_normals,
    )

# the names import their modules on first use (PEP 562)
__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "Surface": ".surface",
        "RefinedSurface": ".surface",
        "make_surface": ".surface",
        "planar_rectangle": ".surface",
        "unit_square": ".surface",
        "refine": ".surface",
        "vertex_normals": ".surface",
        "SurfaceProjector": ".projection",
        "MLSProjector": ".projection",
        "Projection": ".projection",
        "build_projector": ".projection",
        "build_mls_projector": ".projection",
        "project": ".projection",
        "FeatureLines": ".features",
        "sharp_lines": ".features",
        "project_onto_lines": ".features",
    },
)

__all__ = [
    "Surface",
    "RefinedSurface",
    "make_surface",
    "planar_rectangle",
    "unit_square",
    "refine",
    "vertex_normals",
    "SurfaceProjector",
    "MLSProjector",
    "Projection",
    "build_projector",
    "build_mls_projector",
    "project",
    "FeatureLines",
    "sharp_lines",
    "project_onto_lines",
]
