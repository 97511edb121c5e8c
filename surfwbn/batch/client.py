"""The Dask client of a batch: a new local cluster, or an existing scheduler and its workers."""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager

from .._validate import positive_float, positive_int
from ..progress import stage
from .worker import one_line

__all__ = ["dask_client"]


def _worker_version() -> str:
    from .. import __version__

    return __version__


def _warm_up(client, who: str) -> None:
    """Import surfwbn on every worker now: a worker without it fails here, with one message."""
    try:
        client.run(_worker_version)
    except Exception as error:  # whatever the worker's unpickling raised
        raise OSError(f"{who} cannot run surfwbn ({one_line(error)}): install it there") from None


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
            client = stage(f"connecting to {scheduler}")(Client)(scheduler, timeout=timeout)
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
    cluster = stage(f"starting a local Dask cluster of {workers} workers")(LocalCluster)(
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
            stage("loading surfwbn on the workers")(_warm_up)(client, "the local Dask workers")
            yield client
        finally:
            client.close()
    finally:
        cluster.close()
