"""surfwbn: Wasserstein blue-noise sampling of surfaces (Qin et al., ACM TOG 36(5), 2017).

The main entry point is :func:`sample`::

    import surfwbn
    result = surfwbn.sample("bunny.obj", 5000, seed=0)
    result.points, result.normals, result.face_index

    two = surfwbn.sample("bunny.obj", [2000, 2000], seed=0)   # two classes and their union
    two.classes
"""

from .api import image_density, sample
from .classes import ClassSpec, class_spec
from .sampler import SamplerConfig, SampleResult
from .surface import Surface, make_surface, planar_rectangle, unit_square

__all__ = [
    "sample",
    "SampleResult",
    "SamplerConfig",
    "ClassSpec",
    "class_spec",
    "image_density",
    "Surface",
    "make_surface",
    "planar_rectangle",
    "unit_square",
]
__version__ = "0.1.0"
