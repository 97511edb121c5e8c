import numpy as np
import pytest

from surfwbn.threads import query_workers
from surfwbn.transport.cost import neighbour_table


def test_all_cores_unless_the_environment_says(monkeypatch):
    from surfwbn.threads import SMALL_QUERY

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


def test_the_table_does_not_depend_on_the_threads(monkeypatch):
    from surfwbn.transport.cost import quad_trees

    rng = np.random.default_rng(0)
    samples, quad = rng.random((2000, 3)), rng.random((25000, 3))  # large enough for threads
    tables = [neighbour_table(samples, quad, 0.05, trees=quad_trees(quad, parts)) for parts in (1, 2, 3)]
    monkeypatch.setenv("SURFWBN_THREADS", "1")
    tables.append(neighbour_table(samples, quad, 0.05))
    for table in tables[1:]:
        assert np.array_equal(table.indptr, tables[0].indptr)
        assert np.array_equal(table.indices, tables[0].indices)
    assert len(quad_trees(quad, 3)) == 3 and len(quad_trees(quad[:100])) == 1


def test_one_blas_thread_gives_the_same_products():
    from threadpoolctl import threadpool_info

    from surfwbn.threads import one_blas_thread

    def blas_threads():
        return [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]

    rng = np.random.default_rng(1)
    points, axes = rng.normal(size=(300_000, 3)), np.linalg.qr(rng.normal(size=(3, 3)))[0]
    weights = rng.random(len(points))
    before = blas_threads()
    products = [points @ axes.T, (points * weights[:, None]).T @ points]
    with one_blas_thread():
        assert blas_threads() and set(blas_threads()) == {1}
        np.testing.assert_array_equal(points @ axes.T, products[0])
        np.testing.assert_array_equal((points * weights[:, None]).T @ points, products[1])
    assert blas_threads() == before
