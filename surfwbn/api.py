"""The public entry point: sample a surface given as a :class:`Surface`, a file or another library's mesh."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from .convert import as_surface as convert_to_surface
from .exchange.images import read_image
from .exchange.meshes import load_surface
from .mesh.surface import Surface
from .pointcloud import PointSurface
from .progress import IterationBar, stage, stage_lines
from .sampler import QUALITIES, SamplerConfig, SampleResult, SamplerState, SeedLike, sample_surface
from .transport.classes import ClassSpec, PointMeasures, class_spec
from .transport.density import DensityLike, darkness_density

__all__ = ["sample", "as_surface", "image_density"]


def sample(
    surface: object,
    n: int | Sequence[int] | ClassSpec,
    *,
    combos: str | Sequence[Sequence[int]] = "union",
    weights: Sequence[float] | None = None,
    random_weights: bool = False,
    density: DensityLike | Sequence[DensityLike] = None,
    targets: PointMeasures | None = None,
    config: SamplerConfig | None = None,
    quality: str | None = None,
    seed: SeedLike = 0,
    points: bool = False,
    callback: Callable[[SamplerState], None] | None = None,
    progress: bool = False,
    **settings: float | int,
) -> SampleResult:
    """Put exactly ``n`` blue-noise samples on a surface, in one or several classes.

    Parameters
    ----------
    surface : Surface, PointSurface, path, mesh or point cloud object, or arrays
        A surface (a mesh, or a point cloud from
        :func:`~surfwbn.pointcloud.make_point_surface`); the path of a mesh file (OBJ, PLY,
        STL, OFF, GLB) or a point cloud file (PLY or OBJ without faces, PCD, XYZ); a
        trimesh, Open3D (legacy or tensor) or PyVista mesh or point cloud; a pair ``(V, F)``
        of vertices and integer faces or ``(points, normals)``; an (n, 3) array of points or
        an (n, 6) one of points and normals. See :func:`as_surface`.
    n : int, sequence of int or ClassSpec
        Number of samples, or samples per class: each class and the union of the
        combined classes are blue noise at once (Qin et al. 2017, Section 3.2). A
        :class:`~surfwbn.transport.classes.ClassSpec` (from :func:`~surfwbn.transport.classes.class_spec`)
        carries its own combos and weights, and ``combos``, ``weights`` and
        ``random_weights`` are then ignored.
    combos : str or sequence
        Combined classes: ``"union"`` (default), ``"all"`` subsets, ``"none"``, or a list
        such as ``"0+1,1+2"`` (see :func:`surfwbn.transport.classes.parse_combos`).
    weights : sequence of float, optional
        Weight of each measure, classes first then combos; normalised. The paper's
        defaults (e.g. (1, 1, 2) / 4 for two classes and their union) when omitted.
    random_weights : bool
        Random factors r_i on the weights at each iteration (Eq. 16).
    density : callable, (n_v,) array, or a list of one per class, optional
        Target density: ``density(points)`` of (m, 3) positions, or one value per mesh
        vertex; a combined class follows the mean of its members' densities. Uniform
        when omitted. :func:`surfwbn.image_density` makes one from an image.
    targets : PointMeasures, optional
        Discrete class measures on given points instead of densities, e.g. each class's
        own scatter (:func:`surfwbn.transport.classes.point_measures`): the samples of class c are
        fitted to ``targets.masses[c]`` and the union to their mean.
    config : SamplerConfig, optional
        Sampler settings; defaults to ``SamplerConfig()``.
    quality : {"default", "fast"}, optional
        A named preset instead of ``config`` (:data:`surfwbn.sampler.QUALITIES`): ``"fast"``
        is :data:`~surfwbn.sampler.FAST_CONFIG`, fewer iterations on a coarser quadrature.
    seed : None, int >= 0 or numpy.random.Generator
        0 by default, so that the same call gives the same output; None draws a fresh seed.
    points : bool
        Take a mesh as a point cloud: its vertices, with the area-weighted normals of the
        faces around them (:func:`as_surface`).
    callback : callable, optional
        Called with the :class:`~surfwbn.sampler.SamplerState` after each iteration.
    progress : bool
        Show the run on stderr: a line per set-up stage (reading, quadrature, feature
        lines, ...) and a tqdm bar over the iterations. Off by default: the library writes
        nothing; the stages are INFO records of the logger ``surfwbn.progress`` either way.
    **settings
        Overrides of single ``SamplerConfig`` fields, e.g. ``eps=0.2, max_iter=60``.

    Returns
    -------
    SampleResult
        Points, normals, face indices, classes, energy history and the settings used; its
        ``source`` is the absolute path of a file sampled, its ``surface`` the surface read.

    Examples
    --------
    >>> import surfwbn
    >>> result = surfwbn.sample(surfwbn.unit_square(), 64, seed=0, max_iter=5)
    >>> result.points.shape
    (64, 3)
    >>> two = surfwbn.sample(surfwbn.unit_square(), [40, 20], seed=0, max_iter=5)
    >>> [int((two.classes == c).sum()) for c in (0, 1)]
    [40, 20]
    """
    spec = (
        n
        if isinstance(n, ClassSpec)
        else class_spec(n, combos=combos, weights=weights, random_weights=random_weights)
    )
    if quality is not None:
        if config is not None:
            raise TypeError("give either config or quality, not both")
        if quality not in QUALITIES:
            raise ValueError(f"quality must be one of {', '.join(map(repr, QUALITIES))}, got {quality!r}")
        config = QUALITIES[quality]
    config = config or SamplerConfig()
    if settings:
        unknown = sorted(set(settings) - {field.name for field in dataclasses.fields(SamplerConfig)})
        if unknown:
            raise TypeError(f"unknown sampler setting(s): {', '.join(unknown)}")
        config = dataclasses.replace(config, **settings)
    source = str(Path(surface).resolve()) if isinstance(surface, (str, os.PathLike)) else None
    cap = config.iteration_cap(spec.n_classes)
    # live lines, on a terminal or not (a notebook's stderr is none); the errors are exceptions
    with stage_lines(enabled=progress, live=True), IterationBar(cap, quiet=not progress) as bar:
        with stage(f"reading {surface}") if source is not None else nullcontext():
            surface = as_surface(surface, points=points)
        result = sample_surface(
            surface, spec, config, density=density, targets=targets, seed=seed, callback=_chain(bar, callback)
        )
    return result if source is None else dataclasses.replace(result, source=source)


def as_surface(source: object, *, points: bool = False) -> Surface | PointSurface:
    """Any surface :func:`sample` takes, as a :class:`~surfwbn.mesh.surface.Surface` or a
    :class:`~surfwbn.pointcloud.PointSurface`.

    Parameters
    ----------
    source : path, Surface, PointSurface, mesh or point cloud object, or arrays
        A path (str or path-like) is read by :func:`surfwbn.exchange.load_surface`; anything
        else is converted by :func:`surfwbn.convert.as_surface` (trimesh, Open3D and PyVista
        objects, ``(V, F)`` and ``(points, normals)`` pairs, (n, 3) and (n, 6) arrays).
    points : bool
        Take a mesh as a point cloud: its vertices, with the area-weighted normals of the
        faces around them.

    Returns
    -------
    Surface or PointSurface

    Raises
    ------
    TypeError
        If ``source`` is of none of the accepted types (the message lists them).
    ValueError, FileNotFoundError, PermissionError
        A file that cannot be read, or a mesh or points that fail the builders' checks.
    """
    if isinstance(source, (str, os.PathLike)):
        return load_surface(source, points=points)
    return convert_to_surface(source, points=points)


def _chain(bar: IterationBar, callback: Callable[[SamplerState], None] | None):
    # the sampler's callback: the bar's update (a no-op when quiet), then the user's
    def both(state: SamplerState) -> None:
        bar.update(state)
        if callback is not None:
            callback(state)

    return callback if bar.quiet else both


def image_density(path: str | os.PathLike) -> Callable[[np.ndarray], np.ndarray]:
    """A density on the unit square from an image file: dark pixels are dense.

    :func:`surfwbn.exchange.images.read_image` then
    :func:`surfwbn.transport.density.darkness_density`: the image covers [0, 1]^2 with its
    top row at y = 1, density = 1 - luminance in [0, 1].

    Parameters
    ----------
    path : str or path-like
        Any image matplotlib can read (PNG; JPEG with Pillow).

    Returns
    -------
    callable
        ``density(points)`` for (m, 3) points of the square.

    Raises
    ------
    FileNotFoundError, ValueError
        A missing or unreadable image.
    """
    return darkness_density(read_image(path, what="density image"))
