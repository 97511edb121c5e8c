"""The public entry point: sample a surface given as a :class:`Surface` or a mesh file."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable

from .io import load_surface
from .sampler import SamplerConfig, SampleResult, SamplerState, SeedLike, sample_surface
from .surface import Surface

__all__ = ["sample"]


def sample(
    surface: Surface | str | os.PathLike,
    n: int,
    *,
    config: SamplerConfig | None = None,
    seed: SeedLike = None,
    callback: Callable[[SamplerState], None] | None = None,
    **settings: float | int,
) -> SampleResult:
    """Put exactly ``n`` blue-noise samples on a surface.

    Parameters
    ----------
    surface : Surface, str or path-like
        A surface, or the path of a mesh file (OBJ, PLY, STL, OFF, GLB).
    n : int
        Number of samples.
    config : SamplerConfig, optional
        Sampler settings; defaults to ``SamplerConfig()``.
    seed : None, int or numpy.random.Generator
        Same seed, same output.
    callback : callable, optional
        Called with the :class:`~surfwbn.sampler.SamplerState` after each iteration.
    **settings
        Overrides of single ``SamplerConfig`` fields, e.g. ``eps=0.2, max_iter=60``.

    Returns
    -------
    SampleResult
        Points, normals, face indices, energy history and the settings used.

    Examples
    --------
    >>> import surfwbn
    >>> result = surfwbn.sample(surfwbn.unit_square(), 64, seed=0, max_iter=5)
    >>> result.points.shape
    (64, 3)
    """
    if not isinstance(surface, Surface):
        surface = load_surface(surface)
    config = config or SamplerConfig()
    if settings:
        unknown = sorted(set(settings) - {field.name for field in dataclasses.fields(SamplerConfig)})
        if unknown:
            raise TypeError(f"unknown sampler setting(s): {', '.join(unknown)}")
        config = dataclasses.replace(config, **settings)
    return sample_surface(surface, n, config, seed=seed, callback=callback)
