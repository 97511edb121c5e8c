"""surfwbn: Wasserstein blue-noise sampling of surfaces (Qin et al., ACM TOG 36(5), 2017).

The main entry point is :func:`sample`::

    import surfwbn
    result = surfwbn.sample("bunny.obj", 5000, seed=0)
    result.points, result.normals, result.face_index

    two = surfwbn.sample("bunny.obj", [2000, 2000], seed=0)   # two classes and their union
    two.classes
"""

from typing import TYPE_CHECKING

from ._lazy import lazy_exports

if TYPE_CHECKING:
    from .api import as_surface, image_density, sample
    from .mesh.surface import Surface, make_surface, planar_rectangle, unit_square
    from .sampler import FAST_CONFIG, SamplerConfig, SampleResult
    from .transport.classes import ClassSpec, class_spec

# The names below import on first use (PEP 562), so that ``import surfwbn`` and the command
# line's ``--help`` do not load scipy and numba: ``surfwbn.sample`` imports surfwbn.api.
__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "sample": ".api",
        "image_density": ".api",
        "as_surface": ".api",
        "ClassSpec": ".transport.classes",
        "class_spec": ".transport.classes",
        "SamplerConfig": ".sampler",
        "FAST_CONFIG": ".sampler",
        "SampleResult": ".sampler",
        "Surface": ".mesh.surface",
        "make_surface": ".mesh.surface",
        "planar_rectangle": ".mesh.surface",
        "unit_square": ".mesh.surface",
    },
)

__all__ = [
    "sample",
    "SampleResult",
    "SamplerConfig",
    "FAST_CONFIG",
    "ClassSpec",
    "class_spec",
    "image_density",
    "Surface",
    "make_surface",
    "as_surface",
    "planar_rectangle",
    "unit_square",
]
__version__ = "0.1.0"
