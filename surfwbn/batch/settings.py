"""The settings a batch samples every shape with, and the sampler defaults of a batch."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .._validate import positive_int
from ..sampler import SURFACE_EPS, SamplerConfig

__all__ = ["BATCH_CONFIG", "FORMATS", "NORMALIZATIONS", "BatchSettings"]

FORMATS = ("npz", "ply")
NORMALIZATIONS = ("none", "unit-sphere")

#: The sampler settings of a batch unless told otherwise: those of ``surfwbn sample``
#: (``SamplerConfig()``, its iteration cap included), but a curved surface's eps for every
#: mesh, planar or not, so that a batch's settings do not depend on its shapes.
BATCH_CONFIG = SamplerConfig(eps=SURFACE_EPS)


@dataclass(frozen=True)
class BatchSettings:
    """The settings every shape of a batch is sampled with.

    Attributes
    ----------
    n : int or tuple of int
        Samples per shape (exactly), or per class: ``(2000, 2000)`` samples two classes and
        their union (:func:`surfwbn.sample`'s ``n``).
    format : {"npz", "ply"}
        Output format.
    normalize : {"none", "unit-sphere"}
        ``unit-sphere`` moves the area centroid of each mesh to the origin and scales it so
        that its farthest vertex lies at distance 1, before sampling (the samples are then
        in those coordinates; the manifest keeps the centre and scale).
    seed : int
        Seed of every shape's sampler.
    config : SamplerConfig
        The sampler's settings, the same for every shape; :data:`BATCH_CONFIG` by default.
    """

    n: int | tuple[int, ...]
    format: str = "npz"
    normalize: str = "none"
    seed: int = 0
    config: SamplerConfig = BATCH_CONFIG

    def __post_init__(self) -> None:
        if isinstance(self.n, (list, tuple)):
            if not self.n:
                raise ValueError("n must be a positive integer or one per class, got none")
            object.__setattr__(self, "n", tuple(positive_int(count, "n") for count in self.n))
        else:
            positive_int(self.n, "n")
        if self.format not in FORMATS:
            raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {self.format!r}")
        if self.normalize not in NORMALIZATIONS:
            raise ValueError(f"normalize must be one of {', '.join(NORMALIZATIONS)}, got {self.normalize!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise TypeError(f"seed must be an integer, got {self.seed!r}")
        if not isinstance(self.config, SamplerConfig):
            raise TypeError(f"config must be a SamplerConfig, got {type(self.config).__name__}")

    @property
    def total(self) -> int:
        """Samples per shape, all classes together."""
        return sum(self.n) if isinstance(self.n, tuple) else self.n

    @property
    def n_classes(self) -> int:
        """Number of classes: 1 for an integer ``n``."""
        return len(self.n) if isinstance(self.n, tuple) else 1

    def as_dict(self) -> dict[str, object]:
        """The settings as a JSON-ready dict (the ``settings`` of each manifest line).

        ``n`` (a list with several classes), ``format``, ``normalize``, ``seed``, the config's
        ``eps``, ``max_iter`` (the cap the run has: the config's own or
        :meth:`SamplerConfig.iteration_cap` for the number of classes), and any other field of
        the config that differs from ``SamplerConfig()``, under its own name.

        Examples
        --------
        >>> BatchSettings(n=100).as_dict()
        {'n': 100, 'format': 'npz', 'normalize': 'none', 'seed': 0, 'eps': 0.22, 'max_iter': 16}
        >>> BatchSettings(n=(50, 50)).as_dict()["max_iter"]
        80
        """
        settings: dict[str, object] = {
            "n": list(self.n) if isinstance(self.n, tuple) else self.n,
            "format": self.format,
            "normalize": self.normalize,
            "seed": self.seed,
            "eps": self.config.eps,
            "max_iter": self.config.iteration_cap(self.n_classes),
        }
        defaults = SamplerConfig()
        for field in dataclasses.fields(SamplerConfig):
            value = getattr(self.config, field.name)
            if field.name not in settings and value != getattr(defaults, field.name):
                settings[field.name] = value
        return settings
