"""Sampling many meshes with the same settings on a Dask cluster, resumable through a manifest.

A batch is a list of mesh files (a glob pattern), one output folder and one set of
:class:`BatchSettings`. Each shape is one Dask task, :func:`sample_shape`, which reads the
mesh, samples it with :func:`surfwbn.sample` and sends the samples and their spacing
statistics back; this process writes each output atomically (temporary file, then rename)
and appends one line per shape to ``manifest.jsonl`` in the output folder:

``input`` (absolute path), ``sha256`` (of the input's bytes), ``output`` (relative to the
folder), ``status`` (``done`` or ``failed``), ``error``, ``settings``, ``seconds`` and
``cpu_seconds`` (on the worker), ``finished`` (UTC time), ``points``, ``quality`` (δ_min,
δ_avg, percentiles, iterations, energy), ``normalization`` (centre and scale, with
``unit-sphere``) and ``worker``.

A rerun reads the manifest and skips every shape whose output exists and whose record has
the same input hash (the settings must be those of the earlier run, or the run is refused);
a shape that failed is skipped too unless ``retry_failed``. The manifest keeps one line per
shape: it is compacted when a batch opens the folder and when it ends, and a line torn by a
killed run is dropped. The workers read the meshes by path, so on a cluster of several
machines the inputs must be on a filesystem they share; only this process writes.
"""

from __future__ import annotations

import dataclasses
import datetime
import glob
import hashlib
import json
import logging
import os
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._atomic import atomic_write
from ._validate import positive_float, positive_int
from .analysis import spacing_stats
from .api import sample
from .io import load_surface, save_samples
from .sampler import SURFACE_EPS
from .surface import Surface

__all__ = [
    "MANIFEST_NAME",
    "FORMATS",
    "NORMALIZATIONS",
    "BatchSettings",
    "ShapeTask",
    "ShapeSamples",
    "BatchPlan",
    "BatchSummary",
    "find_shapes",
    "file_sha256",
    "read_manifest",
    "write_manifest",
    "open_manifest",
    "check_settings",
    "plan_batch",
    "normalize_unit_sphere",
    "sample_shape",
    "check_output_folder",
    "output_folder",
    "dask_client",
    "run_batch",
    "sample_batch",
]

log = logging.getLogger(__name__)

MANIFEST_NAME = "manifest.jsonl"
FORMATS = ("npz", "ply")
NORMALIZATIONS = ("none", "unit-sphere")
_LOCK_NAME = ".surfwbn-batch.lock"


@dataclass(frozen=True)
class BatchSettings:
    """The settings every shape of a batch is sampled with.

    Attributes
    ----------
    n : int
        Samples per shape (exactly).
    format : {"npz", "ply"}
        Output format.
    normalize : {"none", "unit-sphere"}
        ``unit-sphere`` moves the area centroid of each mesh to the origin and scales it so
        that its farthest vertex lies at distance 1, before sampling (the samples are then
        in those coordinates; the manifest keeps the centre and scale).
    seed : int
        Seed of every shape's sampler.
    eps : float
        Entropic regularisation relative to the area per sample (see ``SamplerConfig``);
        by default a curved surface's (``SURFACE_EPS``).
    max_iter : int
        Cap on outer iterations.
    """

    n: int
    format: str = "npz"
    normalize: str = "none"
    seed: int = 0
    eps: float = SURFACE_EPS
    max_iter: int = 50

    def __post_init__(self) -> None:
        positive_int(self.n, "n")
        if self.format not in FORMATS:
            raise ValueError(f"format must be one of {', '.join(FORMATS)}, got {self.format!r}")
        if self.normalize not in NORMALIZATIONS:
            raise ValueError(f"normalize must be one of {', '.join(NORMALIZATIONS)}, got {self.normalize!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise TypeError(f"seed must be an integer, got {self.seed!r}")
        positive_float(self.eps, "eps")
        positive_int(self.max_iter, "max_iter")

    def as_dict(self) -> dict[str, object]:
        """The settings as a JSON-ready dict (the ``settings`` of each manifest line)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ShapeTask:
    """One shape to sample.

    Attributes
    ----------
    source : Path
        Absolute path of the mesh file.
    output : str
        Output path relative to the output folder, with ``/`` separators.
    sha256 : str or None
        Hex digest of the file's bytes (None when it could not be read).
    """

    source: Path
    output: str
    sha256: str | None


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

    @classmethod
    def failure(
        cls, error: str, seconds: float = 0.0, cpu_seconds: float = 0.0, worker: str | None = None
    ) -> ShapeSamples:
        """The result of a shape that failed with the one-line message ``error``."""
        return cls(None, None, None, {}, None, {}, seconds, cpu_seconds, worker, error)


@dataclass(frozen=True)
class BatchPlan:
    """Shapes to sample and shapes the manifest already holds.

    Attributes
    ----------
    todo : tuple of ShapeTask
    skipped : tuple of dict
        Manifest records of the shapes skipped (status ``done``, or ``failed`` when failed
        shapes are not retried).
    """

    todo: tuple[ShapeTask, ...]
    skipped: tuple[dict, ...]

    @property
    def total(self) -> int:
        """Number of shapes in the batch."""
        return len(self.todo) + len(self.skipped)

    @property
    def skipped_failed(self) -> int:
        """Skipped shapes that had failed in an earlier run."""
        return sum(record["status"] == "failed" for record in self.skipped)


@dataclass(frozen=True)
class BatchSummary:
    """Counts and time of one run of a batch.

    Attributes
    ----------
    done, failed : int
        Shapes sampled, and shapes that failed, in this run.
    skipped : int
        Shapes skipped because the manifest already holds them.
    seconds : float
        Wall time from the first submission to the last result (0 when nothing ran).
    skipped_failed : int
        Skipped shapes that had failed in an earlier run (part of ``skipped``).
    cluster_seconds : float
        Time taken to start or reach the cluster and its workers (0 when none was needed).
    """

    done: int
    skipped: int
    failed: int
    seconds: float
    skipped_failed: int = 0
    cluster_seconds: float = 0.0

    @property
    def total(self) -> int:
        return self.done + self.skipped + self.failed

    @property
    def shapes_per_minute(self) -> float:
        """Shapes processed (done or failed) per minute of wall time; 0 when nothing ran."""
        processed = self.done + self.failed
        return 60.0 * processed / self.seconds if self.seconds > 0 else 0.0


def _pattern_base(pattern: str) -> Path:
    parts = Path(pattern).parts
    fixed = []
    for part in parts[:-1]:
        if glob.has_magic(part):
            break
        fixed.append(part)
    return Path(*fixed) if fixed else Path(".")


def find_shapes(pattern: str, out_dir: str | os.PathLike, format: str = "npz") -> list[tuple[Path, str]]:
    """The files matching a glob pattern and the output path of each.

    Parameters
    ----------
    pattern : str
        A glob pattern; ``**`` matches any number of folders (``meshes/**/*.obj``).
    out_dir : str or path-like
        The output folder; files inside it are not inputs.
    format : {"npz", "ply"}
        Output extension.

    Returns
    -------
    list of (Path, str)
        Absolute input path and output path relative to ``out_dir``: the input's path
        relative to the pattern's fixed leading folders, with the extension replaced, so that
        files of the same name in different folders (``*/model.obj``) stay apart.

    Raises
    ------
    ValueError
        If nothing matches, or two inputs would be written to the same output.
    """
    out_dir = Path(os.path.abspath(out_dir))
    base = Path(os.path.abspath(_pattern_base(pattern)))
    matches = []
    for name in sorted(glob.glob(pattern, recursive=True)):
        path = Path(os.path.abspath(name))  # symbolic links kept, so that folders stay as named
        if path.is_file() and not path.is_relative_to(out_dir):
            matches.append(path)
    if not matches:
        raise ValueError(f"no file matches {pattern!r}")
    shapes: list[tuple[Path, str]] = []
    seen: dict[str, Path] = {}
    for path in matches:
        relative = path.relative_to(base) if path.is_relative_to(base) else Path(path.name)
        output = relative.with_suffix(f".{format}").as_posix()
        if output in seen:
            raise ValueError(f"{seen[output]} and {path} would both be written to {output}")
        seen[output] = path
        shapes.append((path, output))
    return shapes


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 digest of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_manifest(path: str | os.PathLike) -> dict[str, dict]:
    """The records of a manifest, the last one per output; {} when the file does not exist.

    A torn last line (a run killed while writing it) is dropped.

    Raises
    ------
    ValueError
        If a line other than the last is not a JSON record with an ``output``.
    """
    path = Path(path)
    if not path.exists():
        return {}
    lines = path.read_text(encoding="utf-8").splitlines()
    records: dict[str, dict] = {}
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
            output = record["output"]
        except (json.JSONDecodeError, KeyError, TypeError):
            if number == len(lines):
                log.warning("%s: dropping torn last line %d", path, number)
                continue
            raise ValueError(f"{path}: line {number} is not a manifest record") from None
        records[output] = record
    return records


def write_manifest(path: str | os.PathLike, records: Iterable[Mapping]) -> None:
    """Replace a manifest atomically with ``records``, one JSON line each."""
    path = Path(path)
    with atomic_write(path) as handle:
        for record in records:
            handle.write((json.dumps(record, sort_keys=True) + "\n").encode("utf-8"))


def check_settings(
    records: Mapping[str, Mapping], settings: BatchSettings, manifest: str | os.PathLike
) -> None:
    """Refuse to resume a batch with settings other than those its manifest was written with.

    Raises
    ------
    ValueError
        Naming the first setting that differs, its earlier and its requested value.
    """
    current = json.loads(json.dumps(settings.as_dict()))
    for record in records.values():
        earlier = record.get("settings", {})
        for key in sorted(set(current) | set(earlier)):
            if earlier.get(key) != current.get(key):
                raise ValueError(
                    f"{manifest} was written with {key}={earlier.get(key)!r}, this run asks for "
                    f"{key}={current.get(key)!r}: use the same settings or another output folder"
                )


def plan_batch(
    shapes: Sequence[tuple[Path, str]],
    out_dir: str | os.PathLike,
    records: Mapping[str, Mapping],
    *,
    retry_failed: bool = False,
) -> BatchPlan:
    """Split the shapes into those to sample and those the manifest already holds.

    A shape is skipped when its record has the input's current SHA-256 and either status
    ``done`` with the output file present, or status ``failed`` (unless ``retry_failed``).
    The records' settings are assumed checked (:func:`check_settings`).

    Parameters
    ----------
    shapes : sequence of (Path, str)
        From :func:`find_shapes`.
    out_dir : str or path-like
    records : mapping
        From :func:`read_manifest`.
    retry_failed : bool
        Sample the shapes that failed before again.

    Returns
    -------
    BatchPlan
    """
    out_dir = Path(out_dir)
    todo: list[ShapeTask] = []
    skipped: list[dict] = []
    for source, output in shapes:
        try:
            digest = file_sha256(source)
        except OSError:
            digest = None  # the worker reports why it cannot be read
        record = records.get(output)
        if record is not None and digest is not None and record.get("sha256") == digest:
            if record.get("status") == "done" and (out_dir / output).is_file():
                skipped.append(dict(record))
                continue
            if record.get("status") == "failed" and not retry_failed:
                skipped.append(dict(record))
                continue
        todo.append(ShapeTask(source=source, output=output, sha256=digest))
    return BatchPlan(todo=tuple(todo), skipped=tuple(skipped))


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


def _one_line(error: BaseException) -> str:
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


def sample_shape(source: str | os.PathLike, settings: BatchSettings) -> ShapeSamples:
    """Sample one mesh file: the task each Dask worker runs.

    Never raises for a bad mesh: the error comes back as ``ShapeSamples.error``, so one bad
    shape is recorded and the batch goes on.

    Parameters
    ----------
    source : str or path-like
        Mesh file.
    settings : BatchSettings

    Returns
    -------
    ShapeSamples
    """
    start, cpu_start = time.perf_counter(), time.process_time()
    worker = _worker_address()
    try:
        surface = load_surface(source)
        normalization = None
        if settings.normalize == "unit-sphere":
            surface, center, scale = normalize_unit_sphere(surface)
            normalization = {"center": center.tolist(), "scale": scale}
        result = sample(surface, settings.n, seed=settings.seed, eps=settings.eps, max_iter=settings.max_iter)
        stats = spacing_stats(result.points, surface.area)
    except Exception as error:  # one bad shape must not stop the batch, whatever it raises
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu_start
        return ShapeSamples.failure(_one_line(error), seconds, cpu, worker)
    quality = {
        "delta_min": stats.delta_min,
        "delta_avg": stats.delta_avg,
        "p01": stats.p01,
        "p05": stats.p05,
        "iterations": result.iterations,
        "converged": result.converged,
        "energy": float(result.energy_history[-1]),
    }
    file_settings = dict(result.settings(), source=str(source), normalize=settings.normalize)
    if normalization is not None:
        file_settings.update(normalize_center=normalization["center"], normalize_scale=normalization["scale"])
    return ShapeSamples(
        points=result.points,
        normals=result.normals,
        face_index=result.face_index,
        quality=quality,
        normalization=normalization,
        file_settings=file_settings,
        seconds=time.perf_counter() - start,
        cpu_seconds=time.process_time() - cpu_start,
        worker=worker,
    )


def check_output_folder(out_dir: str | os.PathLike) -> Path:
    """Check that the output folder exists or can be created, without creating it.

    Raises
    ------
    NotADirectoryError, PermissionError
        Naming the folder and why it cannot be made.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise NotADirectoryError(f"cannot create output folder {out_dir}: a file of that name exists")
    ancestor = out_dir.absolute()
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise NotADirectoryError(f"cannot create output folder {out_dir}: {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot create output folder {out_dir}: {ancestor} is not writable")
    return out_dir


def _remove_partial_files(out_dir: Path) -> int:
    removed = 0
    for path in out_dir.rglob(".*.part"):
        if path.is_file():
            path.unlink(missing_ok=True)
            removed += 1
    return removed


@contextmanager
def output_folder(out_dir: str | os.PathLike) -> Iterator[Path]:
    """Create (if needed) and hold the output folder for one run of a batch.

    While the block runs the folder is locked against a second batch, the temporary files a
    killed run left are removed first, and a folder this call created is removed again if
    the block fails before anything is written into it.

    Raises
    ------
    OSError
        If the folder cannot be created, or another batch holds it.
    """
    import fcntl

    out_dir = check_output_folder(out_dir)
    created = not out_dir.exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OSError(f"cannot create output folder {out_dir}: {error.strerror or error}") from None
    lock_path = out_dir / _LOCK_NAME
    lock = open(lock_path, "a")
    try:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OSError(f"another batch is writing to {out_dir}") from None
        removed = _remove_partial_files(out_dir)
        if removed:
            log.info("removed %d temporary files left by an earlier run in %s", removed, out_dir)
        try:
            yield out_dir
        except BaseException:
            if created and [p.name for p in out_dir.iterdir()] == [_LOCK_NAME]:
                lock_path.unlink(missing_ok=True)
                out_dir.rmdir()
            raise
    finally:
        lock.close()


def _worker_version() -> str:
    from . import __version__

    return __version__


def _warm_up(client, who: str) -> None:
    """Import surfwbn on every worker now: a worker without it fails here, with one message."""
    try:
        client.run(_worker_version)
    except Exception as error:  # whatever the worker's unpickling raised
        raise OSError(f"{who} cannot run surfwbn ({_one_line(error)}): install it there") from None


@contextmanager
def dask_client(
    *, workers: int | None = None, scheduler: str | None = None, timeout: float = 10.0
) -> Iterator[object]:
    """A Dask client: on a new local cluster, or connected to an existing scheduler.

    Parameters
    ----------
    workers : int, optional
        Local cluster only: worker processes, one thread each (default: the CPU count).
    scheduler : str, optional
        Address of an existing scheduler, e.g. ``tcp://10.0.0.5:8786``; it must have at
        least one worker within ``timeout``.
    timeout : float
        Seconds to wait for the scheduler to answer and for a worker to be there.

    Yields
    ------
    distributed.Client

    Raises
    ------
    ModuleNotFoundError
        If Dask is not installed (the ``batch`` extra).
    OSError
        If the scheduler does not answer, or has no worker, within ``timeout``, or a worker
        cannot import surfwbn.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ModuleNotFoundError("batch sampling needs Dask: pip install 'surfwbn[batch]'") from None
    timeout = positive_float(timeout, "timeout")
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=timeout)
        except (OSError, TimeoutError):
            raise OSError(f"no Dask scheduler answered at {scheduler} within {timeout:g} s") from None
        except ValueError as error:
            raise ValueError(f"bad scheduler address {scheduler!r}: {error}") from None
        try:
            try:
                client.wait_for_workers(1, timeout=timeout)
            except TimeoutError:
                raise OSError(
                    f"the Dask scheduler at {scheduler} has no worker (waited {timeout:g} s)"
                ) from None
            _warm_up(client, f"the Dask workers of {scheduler}")
            yield client
        finally:
            client.close()
        return
    workers = positive_int(workers if workers is not None else os.cpu_count() or 1, "workers")
    share = max(1, (os.cpu_count() or 1) // workers)
    cluster = LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",  # its HTTP server on a free port: never clashes with another cluster
        silence_logs=logging.CRITICAL,  # a shape's failure is reported in its record
        # one task per worker process: the cores shared out among the workers' KD-tree
        # queries and compiled loops, or the workers compete for the same cores
        env={"SURFWBN_THREADS": str(share), "NUMBA_NUM_THREADS": str(share)},
    )
    try:
        client = Client(cluster)
        try:
            _warm_up(client, "the local Dask workers")
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def _record(task: ShapeTask, samples: ShapeSamples, settings: BatchSettings) -> dict:
    return {
        "input": str(task.source),
        "sha256": task.sha256,
        "output": task.output,
        "status": "failed" if samples.error is not None else "done",
        "error": samples.error,
        "settings": settings.as_dict(),
        "seconds": round(samples.seconds, 4),
        "cpu_seconds": round(samples.cpu_seconds, 4),
        "finished": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "points": 0 if samples.points is None else len(samples.points),
        "quality": samples.quality or None,
        "normalization": samples.normalization,
        "worker": samples.worker,
    }


def run_batch(
    client,
    plan: BatchPlan,
    out_dir: str | os.PathLike,
    settings: BatchSettings,
    *,
    callback: Callable[[dict], None] | None = None,
) -> BatchSummary:
    """Sample the shapes of a plan on a Dask cluster, writing outputs and manifest lines.

    Each result is written as it arrives: the output atomically, then its manifest line
    (flushed to disk), so a run killed at any point leaves complete outputs and records
    only. At the end the manifest is compacted to one line per shape.

    Parameters
    ----------
    client : distributed.Client
    plan : BatchPlan
    out_dir : str or path-like
        The output folder, already created (see :func:`output_folder`).
    settings : BatchSettings
    callback : callable, optional
        Called with each new manifest record, in the order shapes finish.

    Returns
    -------
    BatchSummary
    """
    from distributed import as_completed

    out_dir = Path(out_dir)
    manifest = out_dir / MANIFEST_NAME
    start = time.perf_counter()
    pending = {
        client.submit(sample_shape, str(task.source), settings, pure=False): task for task in plan.todo
    }
    done = failed = 0
    try:
        with open(manifest, "a", encoding="utf-8") as lines:
            for future in as_completed(list(pending)):
                task = pending.pop(future)
                try:
                    samples = future.result()
                except Exception as error:  # the worker died or the task was lost
                    samples = ShapeSamples.failure(f"the task was lost: {_one_line(error)}")
                future.release()
                if samples.error is None and len(samples.points) != settings.n:
                    samples = dataclasses.replace(
                        samples, error=f"{len(samples.points)} samples instead of {settings.n}"
                    )
                if samples.error is None:
                    target = out_dir / task.output
                    target.parent.mkdir(parents=True, exist_ok=True)
                    save_samples(
                        target,
                        samples.points,
                        samples.normals,
                        samples.face_index,
                        settings=samples.file_settings,
                    )
                    done += 1
                else:
                    failed += 1
                record = _record(task, samples, settings)
                lines.write(json.dumps(record, sort_keys=True) + "\n")
                lines.flush()
                os.fsync(lines.fileno())
                if callback is not None:
                    callback(record)
    finally:
        for future in pending:
            future.cancel()
    seconds = time.perf_counter() - start
    write_manifest(manifest, read_manifest(manifest).values())
    return BatchSummary(
        done=done,
        skipped=len(plan.skipped),
        failed=failed,
        seconds=seconds,
        skipped_failed=plan.skipped_failed,
    )


def sample_batch(
    pattern: str,
    out_dir: str | os.PathLike,
    settings: BatchSettings,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    timeout: float = 10.0,
    retry_failed: bool = False,
    on_plan: Callable[[BatchPlan], None] | None = None,
    callback: Callable[[dict], None] | None = None,
) -> BatchSummary:
    """Sample every mesh matching ``pattern`` into ``out_dir``, resuming an earlier run.

    The steps: :func:`find_shapes`, :func:`output_folder`, :func:`open_manifest`,
    :func:`check_settings`, :func:`plan_batch`, then (only when some shape is left)
    :func:`dask_client` and :func:`run_batch`.

    Parameters
    ----------
    pattern : str
        Glob pattern of mesh files (``**`` for any folders).
    out_dir : str or path-like
        Output folder, created if needed; holds the outputs and ``manifest.jsonl``.
    settings : BatchSettings
        Must equal those of the manifest's earlier runs.
    workers, scheduler, timeout
        The cluster: see :func:`dask_client`.
    retry_failed : bool
        Sample the shapes that failed before again.
    on_plan : callable, optional
        Called with the :class:`BatchPlan` once the cluster is up (at once when nothing is left).
    callback : callable, optional
        Called with each new manifest record.

    Returns
    -------
    BatchSummary

    Raises
    ------
    ValueError
        No file matches, two files would share an output, or the settings differ from the
        manifest's.
    OSError
        The folder cannot be created or is held by another batch; the cluster cannot be
        reached.
    """
    shapes = find_shapes(pattern, out_dir, settings.format)
    with output_folder(out_dir) as out:
        records = open_manifest(out)
        check_settings(records, settings, out / MANIFEST_NAME)
        plan = plan_batch(shapes, out, records, retry_failed=retry_failed)
        if not plan.todo:
            if on_plan is not None:
                on_plan(plan)
            return BatchSummary(0, len(plan.skipped), 0, 0.0, skipped_failed=plan.skipped_failed)
        start = time.perf_counter()
        with dask_client(workers=workers, scheduler=scheduler, timeout=timeout) as client:
            cluster_seconds = time.perf_counter() - start
            if on_plan is not None:
                on_plan(plan)
            summary = run_batch(client, plan, out, settings, callback=callback)
        return dataclasses.replace(summary, cluster_seconds=cluster_seconds)


def open_manifest(out_dir: str | os.PathLike) -> dict[str, dict]:
    """Read the manifest of an output folder and rewrite it compacted (one line per shape)."""
    manifest = Path(out_dir) / MANIFEST_NAME
    records = read_manifest(manifest)
    if manifest.exists():
        write_manifest(manifest, records.values())
    return records
