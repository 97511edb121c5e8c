"""Applications built on the sampler: the paper's Section 5 uses of Wasserstein blue noise.

Colour stippling of an image (:mod:`~surfwbn.apps.stipple`), abstraction of a multi-class
scatterplot (:mod:`~surfwbn.apps.abstract`), multi-size object placement on a surface
(:mod:`~surfwbn.apps.placement`) and surface reconstruction from oriented samples
(:mod:`~surfwbn.apps.reconstruction`). Each takes its input as arrays or a
:class:`~surfwbn.mesh.surface.Surface` and returns a frozen result; reading and writing files is
left to :mod:`surfwbn.exchange` and the CLI.
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_exports

if TYPE_CHECKING:
    from .abstract import (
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
    from .presets import ABSTRACTION_CONFIG, MODELS
    from .reconstruction import Reconstruction, poisson_reconstruct
    from .stipple import InkChannels, Stippling, decompose, ink_counts, stipple_image

# Imported on first use (PEP 562): the command line reads .presets without loading the apps.
_MODULES = {
    ".presets": ("ABSTRACTION_CONFIG", "MODELS"),
    ".abstract": (
        "Abstraction",
        "abstract_scatter",
        "point_effective_area",
        "representative_counts",
    ),
    ".placement": (
        "Placement",
        "instance_geometry",
        "overlap_ratios",
        "place_objects",
        "random_tangent_frames",
        "separate_objects",
    ),
    ".reconstruction": ("Reconstruction", "poisson_reconstruct"),
    ".stipple": ("InkChannels", "Stippling", "decompose", "ink_counts", "stipple_image"),
}
__getattr__, __dir__ = lazy_exports(
    __name__, {name: module for module, names in _MODULES.items() for name in names}
)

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
