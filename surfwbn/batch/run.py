"""Running a batch: submit the shapes left, write each output and its manifest line as it arrives."""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..exchange.atomic import check_destination
from ..exchange.samples import save_samples
from .client import dask_client
from .lock import output_folder
from .manifest import (
    MANIFEST_NAME,
    BatchPlan,
    ShapeTask,
    check_settings,
    find_inputs,
    open_manifest,
    plan_batch,
    read_manifest,
    shape_record,
    write_manifest,
)
from .settings import BatchSettings
from .worker import ShapeSamples, one_line, sample_shape

__all__ = ["BatchSummary", "run_batch", "sample_batch"]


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
    # an output that cannot be written (a name too long for the file system) fails at once,
    # without sampling; the others are submitted
    refused = {task: _unwritable(out_dir / task.output) for task in plan.todo}
    pending = {
        client.submit(sample_shape, str(task.source), settings, task.density_file, pure=False): task
        for task in plan.todo
        if refused[task] is None
    }
    done = failed = 0
    try:
        with open(manifest, "a", encoding="utf-8") as lines:

            def record(task: ShapeTask, samples: ShapeSamples) -> None:
                written = out_dir / task.output if samples.error is None else None
                entry = shape_record(task, samples, settings, written)
                lines.write(json.dumps(entry, sort_keys=True) + "\n")
                lines.flush()
                os.fsync(lines.fileno())
                if callback is not None:
                    callback(entry)

            for task, error in refused.items():
                if error is not None:
                    record(task, ShapeSamples.failure(error))
                    failed += 1
            for future in as_completed(list(pending)):
                task = pending.pop(future)
                samples = _write_output(out_dir / task.output, _result(future), settings)
                done, failed = (done + 1, failed) if samples.error is None else (done, failed + 1)
                record(task, samples)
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


def _unwritable(target: Path) -> str | None:
    # why the output of a shape cannot be written, or None when it can
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        check_destination(target, "output")
    except OSError as error:
        return one_line(error)
    return None


def _result(future) -> ShapeSamples:
    # the samples of a finished task; a worker that died or a lost task is a failure too
    try:
        samples = future.result()
    except Exception as error:
        samples = ShapeSamples.failure(f"the task was lost: {one_line(error)}")
    future.release()
    return samples


def _write_output(target: Path, samples: ShapeSamples, settings: BatchSettings) -> ShapeSamples:
    # write the samples of one shape; whatever stops it (a full disk, a refused name) makes the
    # shape a failure, recorded, and the batch goes on
    if samples.error is None and len(samples.points) != settings.total:
        return dataclasses.replace(
            samples, error=f"{len(samples.points)} samples instead of {settings.total}"
        )
    if samples.error is not None:
        return samples
    try:
        save_samples(
            target,
            samples.points,
            samples.normals,
            samples.face_index,
            classes=samples.classes,
            settings=samples.file_settings,
            colors=samples.colors,
        )
    except Exception as error:  # one output that cannot be written must not stop the batch
        return dataclasses.replace(samples, error=f"could not write the output: {one_line(error)}")
    return samples


def sample_batch(
    inputs: str | os.PathLike | Sequence[str | os.PathLike],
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
    """Sample every mesh and point cloud that ``inputs`` name into ``out_dir``, resuming an earlier run.

    The steps: :func:`find_inputs`, :func:`output_folder`, :func:`open_manifest`,
    :func:`check_settings`, :func:`plan_batch`, then (only when some shape is left)
    :func:`dask_client` and :func:`run_batch`.

    Parameters
    ----------
    inputs : str, path-like, or a sequence of them
        Mesh and point-cloud files, folders (searched at every depth) and glob patterns
        (``**`` for any folders); other files are left out (``BatchPlan.ignored``), see
        :func:`find_inputs`.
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
        An input names nothing, there is no mesh or point cloud, two files would share an
        output, or the settings differ from the manifest's.
    OSError
        The folder cannot be created or is held by another batch; the cluster cannot be
        reached.
    """
    found = find_inputs(inputs, out_dir, settings.format)
    with output_folder(out_dir) as out:
        records = open_manifest(out)
        check_settings(records, settings, out / MANIFEST_NAME)
        plan = plan_batch(found.shapes, out, records, retry_failed=retry_failed, settings=settings)
        plan = dataclasses.replace(plan, ignored=found.ignored)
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
