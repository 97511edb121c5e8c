"""The fixed settings of the applications, apart from their code so that they load cheaply.

The command line builds its help texts and choices from them without importing the
applications (and scipy and numba with them).
"""

from __future__ import annotations

from ..sampler.config import SamplerConfig

__all__ = ["ABSTRACTION_CONFIG", "MODELS", "RECONSTRUCTION_QUALITY"]

#: The sampler settings of an abstraction: a plain barycentric step (θ = 0.8) and ε = 0.2.
#: The targets are random point sets, on which the over-relaxed default step lets a few
#: representatives of one class close in on each other.
ABSTRACTION_CONFIG = SamplerConfig(eps=0.2, theta=0.8)

#: The ``--quality`` of a reconstruction unless asked: ``fast`` (:data:`surfwbn.sampler.FAST_CONFIG`).
#: Screened Poisson smooths over the last bit of regularity the defaults add: on the noisy
#: bunny at n = 4000 both gave a Chamfer distance of 0.00117 of the diagonal, in half the time.
RECONSTRUCTION_QUALITY = "fast"

#: Colour models: the channels each one prints, with the RGB colour of their dots.
MODELS: dict[str, tuple[tuple[str, tuple[float, float, float]], ...]] = {
    "cmyk": (
        ("cyan", (0.0, 1.0, 1.0)),
        ("magenta", (1.0, 0.0, 1.0)),
        ("yellow", (1.0, 1.0, 0.0)),
        ("black", (0.0, 0.0, 0.0)),
    ),
    "rgb-cmyk-k": (
        ("cyan", (0.0, 1.0, 1.0)),
        ("magenta", (1.0, 0.0, 1.0)),
        ("yellow", (1.0, 1.0, 0.0)),
        ("red", (1.0, 0.0, 0.0)),
        ("green", (0.0, 1.0, 0.0)),
        ("blue", (0.0, 0.0, 1.0)),
        ("black", (0.0, 0.0, 0.0)),
    ),
}
