import numpy as np
import pytest

from surfwbn._threads import query_workers
from surfwbn.cost import neighbour_table


def test_all_cores_unless_the_environment_says(monkeypatch):
    from surfwbn._threads import SMALL_QUERY

    monkeypatch.delenv("SURFWBN_THREADS", raising=False)
    assert query_workers() == -1 and query_workers(SMALL_QUERY) == -1
    assert query_workers(SMALL_QUERY - 1) == 1  # small queries: one thread
    monkeypatch.setenv("SURFWBN_THREADS", "3")
    assert query_workers() == 3 and query_workers(10) == 3


@pytest.mark.parametrize("value", ["0", "-2", "two"])
def test_bad_thread_counts_are_refused(monkeypatch, value):
    monkeypatch.setenv("SURFWBN_THREADS", value)
    with pytest.raises(ValueError, match="SURFWBN_THREADS must be a positive integer"):
        query_workers()


def test_one_thread_gives_the_same_neighbours(monkeypatch):
    rng = np.random.default_rng(0)
    samples, quad = rng.random((2000, 3)), rng.random((25000, 3))  # a query large enough for threads
    monkeypatch.delenv("SURFWBN_THREADS", raising=False)
    everywhere = neighbour_table(samples, quad, 0.05, 8)
    monkeypatch.setenv("SURFWBN_THREADS", "1")
    one = neighbour_table(samples, quad, 0.05, 8)
    assert np.array_equal(everywhere.indptr, one.indptr) and np.array_equal(everywhere.indices, one.indices)
