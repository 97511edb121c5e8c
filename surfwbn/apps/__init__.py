"""Applications built on the sampler: the paper's Section 5 uses of Wasserstein blue noise.

Colour stippling of an image (:mod:`~surfwbn.apps.stipple`), abstraction of a multi-class
scatterplot (:mod:`~surfwbn.apps.abstract`), multi-size object placement on a surface
(:mod:`~surfwbn.apps.placement`) and surface reconstruction from oriented samples
(:mod:`~surfwbn.apps.reconstruction`). Each takes its input as arrays or a
:class:`~surfwbn.surface.Surface` and returns a frozen result; reading and writing files is
left to :mod:`surfwbn.io` and the CLI.
"""

from .abstract import (
    ABSTRACTION_CONFIG,
    Abstraction,
    abstract_scatter,
    point_effective_area,
    representative_counts,
)
from .placement import (
    Placement,
    instance_geometry,
    overlap_ratios,
    place_objects,
    random_tangent_frames,
    separate_objects,
)
from .reconstruction import Reconstruction, poisson_reconstruct
from .stipple import MODELS, InkChannels, Stippling, decompose, ink_counts, stipple_image

__all__ = [
    "ABSTRACTION_CONFIG",
    "Abstraction",
    "abstract_scatter",
    "point_effective_area",
    "representative_counts",
    "Placement",
    "instance_geometry",
    "overlap_ratios",
    "place_objects",
    "random_tangent_frames",
    "separate_objects",
    "Reconstruction",
    "poisson_reconstruct",
    "MODELS",
    "InkChannels",
    "Stippling",
    "decompose",
    "ink_counts",
    "stipple_image",
]
