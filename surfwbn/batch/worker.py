"""The task each Dask worker runs: read one mesh, sample it, send the samples and their quality back."""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass

import numpy as np

from ..analysis import spacing_stats
from ..api import sample
from ..exchange.meshes import load_surface, load_vertex_density
from ..mesh.surface import Surface
from .settings import BatchSettings

__all__ = ["ShapeSamples", "normalize_unit_sphere", "sample_shape", "one_line"]


@dataclass(frozen=True)
class ShapeSamples:
    """What :func:`sample_shape` sends back for one shape.

    Attributes
    ----------
    points, normals : (n, 3) float arrays, or None on failure
    face_index : (n,) int array, or None on failure
        Face of the input mesh under each sample.
    quality : dict
        ``delta_min``, ``delta_avg``, ``p01``, ``p05`` (nearest-neighbour spacing over the
        hexagonal spacing, :func:`surfwbn.analysis.spacing_stats`), ``iterations``,
        ``converged``, ``energy``; empty on failure.
    normalization : dict or None
        ``center`` (3 floats) and ``scale`` with ``unit-sphere``: sample = (x - center) * scale.
    file_settings : dict
        Parameters stored in the output file.
    seconds : float
        Wall time on the worker, reading included.
    cpu_seconds : float
        CPU time of the worker process over the same span (below ``seconds`` when the
        machine is busier than its cores).
    worker : str or None
        Address of the Dask worker that ran it.
    error : str or None
        One-line message when the shape failed.
    classes : (n,) int array or None
        Class of each sample with several classes; None with one (or on failure).
    colors : (n, 3) float array or None
        The mesh's colours at the samples where it has them (``SampleResult.colors``).
    """

    points: np.ndarray | None
    normals: np.ndarray | None
    face_index: np.ndarray | None
    quality: dict
    normalization: dict | None
    file_settings: dict
    seconds: float
    cpu_seconds: float = 0.0
    worker: str | None = None
    error: str | None = None
    classes: np.ndarray | None = None
    colors: np.ndarray | None = None

    @classmethod
    def failure(
        cls, error: str, seconds: float = 0.0, cpu_seconds: float = 0.0, worker: str | None = None
    ) -> ShapeSamples:
        """The result of a shape that failed with the one-line message ``error``."""
        return cls(None, None, None, {}, None, {}, seconds, cpu_seconds, worker, error)


def normalize_unit_sphere(surface: Surface) -> tuple[Surface, np.ndarray, float]:
    """Move a surface's area centroid to the origin and scale its farthest vertex to distance 1.

    Parameters
    ----------
    surface : Surface

    Returns
    -------
    Surface
        The moved and scaled surface (same faces, normals and face numbering).
    center : (3,) float array
        The area centroid, in the input's units.
    scale : float
        The factor: x' = (x - center) * scale.

    Examples
    --------
    >>> from surfwbn import make_surface
    >>> square = make_surface([[2, 2, 5], [4, 2, 5], [4, 4, 5], [2, 4, 5]], [[0, 1, 2], [0, 2, 3]])
    >>> moved, center, scale = normalize_unit_sphere(square)
    >>> center.tolist(), round(scale * 2**0.5, 12), round(moved.area, 12)
    ([3.0, 3.0, 5.0], 1.0, 2.0)
    """
    centroids = surface.vertices[surface.faces].mean(axis=1)
    center = (surface.face_areas[:, None] * centroids).sum(axis=0) / surface.area
    used = np.unique(surface.faces)
    radius = float(np.linalg.norm(surface.vertices[used] - center, axis=1).max())
    scale = 1.0 / radius
    moved = dataclasses.replace(
        surface,
        vertices=(surface.vertices - center) * scale,
        face_areas=surface.face_areas * scale**2,
        area=surface.area * scale**2,
    )
    return moved, center, scale


def one_line(error: BaseException) -> str:
    """The first line of an error's message, with its type unless it is an input error."""
    text = str(error).splitlines()[0] if str(error) else ""
    if isinstance(error, (ValueError, OSError)) and text:
        return text
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _worker_address() -> str | None:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return None


def _shape_density(
    source: str | os.PathLike, settings: BatchSettings, density_file: str | os.PathLike | None
):
    # the target density of one shape: its own .npy file, or vertex properties of the mesh
    if settings.density is None:
        return None
    spec = settings.density if density_file is None else os.fspath(density_file)
    return load_vertex_density(spec, source, settings.n_classes)


def sample_shape(
    source: str | os.PathLike, settings: BatchSettings, density_file: str | os.PathLike | None = None
) -> ShapeSamples:
    """Sample one mesh file: the task each Dask worker runs.

    Never raises for a bad mesh or density: the error comes back as ``ShapeSamples.error``,
    so one bad shape is recorded and the batch goes on.

    Parameters
    ----------
    source : str or path-like
        Mesh file.
    settings : BatchSettings
    density_file : str or path-like, optional
        The shape's density file, as the batch resolved it
        (:meth:`BatchSettings.density_file`, which is used when omitted) for a ``{stem}``
        pattern; ignored otherwise.

    Returns
    -------
    ShapeSamples
    """
    start, cpu_start = time.perf_counter(), time.process_time()
    worker = _worker_address()
    if settings.density is None or settings.density_names is not None:
        density_file = None  # uniform, or the density is in the mesh
    elif density_file is None:
        density_file = settings.density_file(source)
    try:
        surface = load_surface(source)
        density = _shape_density(source, settings, density_file)
        normalization = None
        if settings.normalize == "unit-sphere":
            surface, center, scale = normalize_unit_sphere(surface)
            normalization = {"center": center.tolist(), "scale": scale}
        try:
            result = sample(surface, settings.n, density=density, config=settings.config, seed=settings.seed)
        except ValueError as error:
            # a density of the wrong length or with bad values: name the file it came from
            if density_file is None or not str(error).startswith("density"):
                raise
            raise ValueError(f"{density_file}: {error}") from None
        stats = spacing_stats(result.points, surface.area)
    except Exception as error:  # one bad shape must not stop the batch, whatever it raises
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        return ShapeSamples.failure(one_line(error), seconds, cpu, worker)
    quality = {
        "delta_min": stats.delta_min,
        "delta_avg": stats.delta_avg,
        "p01": stats.p01,
        "p05": stats.p05,
        "iterations": result.iterations,
        "converged": result.converged,
        "energy": float(result.energy_history[-1]),
    }
    file_settings = dict(result.settings(), source=os.path.realpath(source), normalize=settings.normalize)
    if settings.density is not None:
        file_settings["density"] = settings.density if density_file is None else os.fspath(density_file)
    if normalization is not None:
        file_settings.update(normalize_center=normalization["center"], normalize_scale=normalization["scale"])
    return ShapeSamples(
        points=result.points,
        normals=result.normals,
        face_index=result.face_index,
        classes=result.classes if settings.n_classes > 1 else None,
        colors=result.colors,
        quality=quality,
        normalization=normalization,
        file_settings=file_settings,
        seconds=time.perf_counter() - start,
        cpu_seconds=time.process_time() - cpu_start,
        worker=worker,
    )
