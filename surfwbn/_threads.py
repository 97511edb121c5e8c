"""How many threads the library's KD-tree queries may use.

``SURFWBN_THREADS`` in the environment sets it (a positive count); unset, every core is
used (scipy's ``workers=-1``) for large queries and one thread for small ones. A process
that already runs one task per core, such as a batch worker, sets it to 1 so that its
queries do not compete with the other workers'.
"""

from __future__ import annotations

import os

__all__ = ["query_workers"]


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
