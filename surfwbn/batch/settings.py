"""The settings a batch samples every shape with, and the sampler defaults of a batch."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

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
    density : str or None
        Target density of every shape (uniform when None), one rule for all of them: the
        name of a vertex property each mesh (a PLY) has, or names separated by commas, one
        per class; or the path of a ``.npy`` file of one value per vertex (as for
        ``surfwbn sample --density``) with ``{stem}`` standing for the mesh's file name
        without its extension, ``densities/{stem}.npy``, relative to the current folder.
    """

    n: int | tuple[int, ...]
    format: str = "npz"
    normalize: str = "none"
    seed: int = 0
    config: SamplerConfig = BATCH_CONFIG
    density: str | None = None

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
        if self.density is not None:
            _check_density_rule(self.density, self.n_classes)

    @property
    def total(self) -> int:
        """Samples per shape, all classes together."""
        return sum(self.n) if isinstance(self.n, tuple) else self.n

    @property
    def n_classes(self) -> int:
        """Number of classes: 1 for an integer ``n``."""
        return len(self.n) if isinstance(self.n, tuple) else 1

    @property
    def density_names(self) -> tuple[str, ...] | None:
        """The vertex properties the density is read from; None for a file pattern or no density."""
        if self.density is None or _DENSITY_STEM in self.density:
            return None
        return tuple(name.strip() for name in self.density.split(","))

    def density_file(self, source: str | os.PathLike) -> Path | None:
        """Absolute path of the density file of the mesh ``source``; None unless a ``{stem}`` pattern.

        Examples
        --------
        >>> BatchSettings(n=10, density="/data/{stem}.npy").density_file("meshes/bunny.obj").as_posix()
        '/data/bunny.npy'
        """
        if self.density is None or _DENSITY_STEM not in self.density:
            return None
        return Path(os.path.abspath(self.density.replace(_DENSITY_STEM, Path(source).stem)))

    def as_dict(self) -> dict[str, object]:
        """The settings as a JSON-ready dict (the ``settings`` of each manifest line).

        ``n`` (a list with several classes), ``format``, ``normalize``, ``seed``, ``density``
        (only when given: the rule as written), the config's ``eps``, ``max_iter`` (the cap
        the run has: the config's own or :meth:`SamplerConfig.iteration_cap` for the number
        of classes), and any other field of the config that differs from ``SamplerConfig()``,
        under its own name.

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
            **({"density": self.density} if self.density is not None else {}),
            "eps": self.config.eps,
            "max_iter": self.config.iteration_cap(self.n_classes),
        }
        defaults = SamplerConfig()
        for field in dataclasses.fields(SamplerConfig):
            value = getattr(self.config, field.name)
            if field.name not in settings and value != getattr(defaults, field.name):
                settings[field.name] = value
        return settings


_DENSITY_STEM = "{stem}"


def _check_density_rule(rule: object, n_classes: int) -> None:
    # a {stem} pattern of .npy files, or vertex property names: 1 or one per class
    if not isinstance(rule, str):
        raise TypeError(
            f"density must be a string (vertex property names or a path with {{stem}}), got {rule!r}"
        )
    if _DENSITY_STEM in rule:
        if not rule.lower().endswith(".npy"):
            raise ValueError(
                f"density {rule!r}: a path pattern must name .npy files, e.g. densities/{{stem}}.npy"
            )
        return
    if rule.lower().endswith(".npy") or "/" in rule or os.sep in rule:
        raise ValueError(
            f"density {rule!r}: a file per mesh needs {{stem}} in its path, e.g. densities/{{stem}}.npy"
        )
    names = [name.strip() for name in rule.split(",")]
    if not all(names):
        raise ValueError(f"density {rule!r}: a vertex property name is empty")
    if len(names) not in (1, n_classes):
        accepted = "1" if n_classes == 1 else f"1 or {n_classes}"
        raise ValueError(f"density names {len(names)} vertex properties; give {accepted} (one per class)")
