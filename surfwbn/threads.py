"""How many threads the library's KD-tree queries and matrix products may use.

``SURFWBN_THREADS`` in the environment sets it (a positive count); unset, every core is
used (scipy's ``workers=-1``) for large queries and one thread for small ones. A process
that already runs one task per core, such as a batch worker, sets it to 1 so that its
queries do not compete with the other workers'.

The set-up's matrix products are long and thin ((p, 3) by (3, 3), or 3 by 3 over p
points): memory-bound, they gain nothing from OpenBLAS's threads, which on cores busy
with other work wait for each other many times longer than the product takes (a frame
change of 6 M points took 2.5 s instead of 0.07 s on two busy cores). The set-up runs
them on one thread (:func:`one_blas_thread`, through threadpoolctl); the results are the
same bit for bit, as OpenBLAS splits a product's output between its threads and computes
each entry alike.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["query_workers", "one_blas_thread"]


# Below this many query points a KD-tree query runs on one thread: scipy starts Python
# threads for each query, which costs about as much as a small query gains (the
# projections and Lloyd steps of two or three classes of 512 on the square ran as fast
# or slightly faster on one thread, on two cores)
SMALL_QUERY = 20_000


def query_workers(size: int | None = None) -> int:
    """The ``workers`` argument for :meth:`scipy.spatial.cKDTree.query`: a count, or -1 for all cores.

    Parameters
    ----------
    size : int, optional
        Number of query points; below ``SMALL_QUERY`` one thread, unless
        ``SURFWBN_THREADS`` says otherwise.
    """
    value = os.environ.get("SURFWBN_THREADS", "").strip()
    if not value:
        return 1 if size is not None and size < SMALL_QUERY else -1
    try:
        count = int(value)
    except ValueError:
        raise ValueError(f"SURFWBN_THREADS must be a positive integer, got {value!r}") from None
    if count < 1:
        raise ValueError(f"SURFWBN_THREADS must be a positive integer, got {value!r}")
    return count


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block's matrix products on one BLAS thread (threadpoolctl's limit).

    The limit holds for the process while the block runs; the products give the same
    results as on several threads.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield
