"""Compiled loops of the transport chain (numba), each the twin of the numpy code it replaces.

Each outer iteration of the sampler touches every sample-quadrature pair a few times: the
pair costs of :mod:`surfwbn.transport.cost`, the c-transform of
:mod:`surfwbn.transport.sinkhorn` that builds the kernel, and the pair table's merges.
In numpy each of these is a chain of gathers and temporaries of the size of the pairs;
here each is one pass over the pairs in compressed sparse row order, threaded over rows
(quadrature points). The Sinkhorn sweeps themselves stay with scipy.sparse, whose single
matrix-vector products are as fast. The clustering passes of
:mod:`surfwbn.transport.quadrature` are here too. The callers keep their numpy code as the
fallback where ``AVAILABLE`` is False, which gives the same results to float32 rounding.
Private: plain arrays in (CSR ``indptr``/``indices``, float32 values), new or
preallocated arrays out.
"""

from __future__ import annotations

import numpy as np

from .._numba import AVAILABLE, njit, prange, threads_for

__all__ = [
    "AVAILABLE",
    "BEND_SERIES",
    "pair_dot",
    "bend_series",
    "quad_ctransform",
    "rows_in_order",
    "kept_counts",
    "merge_rows",
    "nearest_listed",
    "cluster_totals",
    "grid_clusters",
]


#: (asin(s) / s)^2 = 1 + sum_k BEND_SERIES[k - 1] u^k, u = s^2, to u^5: the coefficients
#: 2^(2n - 1) / (n^2 binomial(2n, n)), n = k + 1; 2e-5 from the exact value at u = 1/4
#: (normals 60 degrees apart), closer below
BEND_SERIES = (1 / 3, 8 / 45, 4 / 35, 512 / 6300, 2048 / 33264)


if AVAILABLE:

    @njit(parallel=True, cache=True)
    def _pair_dot(indptr, indices, samples, quads, difference, out):
        m = len(indptr) - 1
        for j in prange(m):
            qx, qy, qz = quads[j, 0], quads[j, 1], quads[j, 2]
            for p in range(indptr[j], indptr[j + 1]):
                k = indices[p]
                if difference:
                    dx = samples[k, 0] - qx
                    dy = samples[k, 1] - qy
                    dz = samples[k, 2] - qz
                    out[p] = dx * dx + dy * dy + dz * dz
                else:
                    out[p] = samples[k, 0] * qx + samples[k, 1] * qy + samples[k, 2] * qz

    @njit(parallel=True, cache=True)
    def _bend_series(cosine, out):
        c1, c2, c3, c4, c5 = BEND_SERIES
        for p in prange(len(cosine)):
            u = max(0.5 * (1.0 - cosine[p]), 0.0)
            out[p] = 1.0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5))))

    @njit(parallel=True, cache=True)
    def _ctransform_logits(cost_over_eps, f_over_eps, indptr, indices, shifted, row_max):
        # per pair (f_k - C_jk) / eps less its row's maximum
        m = len(indptr) - 1
        for j in prange(m):
            start, stop = indptr[j], indptr[j + 1]
            top = np.float32(-np.inf)
            for p in range(start, stop):
                logit = f_over_eps[indices[p]] - cost_over_eps[p]
                shifted[p] = logit
                if logit > top:
                    top = logit
            row_max[j] = top
            for p in range(start, stop):
                shifted[p] -= top

    @njit(parallel=True, cache=True)
    def _ctransform_rows(log_b, indptr, kernel, row_max, g_over_eps):
        # rows of exp(shifted) scaled to sum to b_j, and g_j / eps
        m = len(indptr) - 1
        for j in prange(m):
            start, stop = indptr[j], indptr[j + 1]
            total = 0.0
            for p in range(start, stop):
                total += kernel[p]
            scale = np.float32(np.exp(log_b[j]) / total)
            for p in range(start, stop):
                kernel[p] *= scale
            g_over_eps[j] = log_b[j] - row_max[j] - np.log(total)

    @njit(cache=True)
    def _rows_in_order(row, sample, indptr, n_samples, out):
        # pairs sorted by (row, sample) with two stable counting sorts, by sample then by
        # row: the order does not depend on how the search found them
        count = np.zeros(n_samples + 1, dtype=np.int64)
        for p in range(len(sample)):
            count[sample[p] + 1] += 1
        for k in range(n_samples):
            count[k + 1] += count[k]
        by_sample = np.empty(len(sample), dtype=np.int64)
        for p in range(len(sample)):
            by_sample[count[sample[p]]] = p
            count[sample[p]] += 1
        place = indptr[:-1].copy()
        for q in range(len(by_sample)):
            p = by_sample[q]
            r = row[p]
            out[place[r]] = sample[p]
            place[r] += 1

    @njit(cache=True, inline="always")
    def _feature_distance(points, normals, scale, i, cluster_points, cluster_normals, c):
        # squared distance of piece i to cluster c in (position, scale * normal), or in
        # position where the normals have width 0
        total = 0.0
        for axis in range(points.shape[1]):
            dp = points[i, axis] - cluster_points[c, axis]
            term = dp * dp
            if normals.shape[1] > 0:
                dn = scale * (normals[i, axis] - cluster_normals[c, axis])
                term += dn * dn
            total += term
        return total

    @njit(parallel=True, cache=True)
    def _nearest_listed(points, normals, scale, cluster_points, cluster_normals, cluster, listed, reach, out):
        # each piece's nearest cluster in (position, scale * normal) among its own and the
        # clusters listed for its own, when that is provably its nearest of all: any cluster
        # not listed lies at least reach[c] from the piece's cluster c, so at least
        # reach[c] - (distance to c) from the piece; -1 where the list cannot decide
        for i in prange(len(points)):
            c = cluster[i]
            own = _feature_distance(points, normals, scale, i, cluster_points, cluster_normals, c)
            best, best_distance = c, own
            for k in range(listed.shape[1]):
                other = listed[c, k]
                total = _feature_distance(points, normals, scale, i, cluster_points, cluster_normals, other)
                if total < best_distance:
                    best, best_distance = other, total
            bound = reach[c] - np.sqrt(own)
            out[i] = best if bound > 0 and best_distance <= bound * bound else -1

    @njit(cache=True)
    def _cluster_totals(cluster, areas, points, normals, mass, point_sums, normal_sums):
        # one pass of area-weighted sums per cluster (a scatter: one thread)
        for i in range(len(cluster)):
            c = cluster[i]
            a = areas[i]
            mass[c] += a
            for axis in range(3):
                point_sums[c, axis] += a * points[i, axis]
                normal_sums[c, axis] += a * normals[i, axis]

    @njit(cache=True)
    def _grid_keys(local, cell, out):
        # each point's grid cell as one key, x fastest, counted from the lowest cell of
        # each axis; returns the cells per axis
        low = np.full(3, np.iinfo(np.int64).max)
        high = np.full(3, np.iinfo(np.int64).min)
        for i in range(len(local)):
            for axis in range(3):
                c = np.int64(np.floor(local[i, axis] / cell))
                low[axis] = min(low[axis], c)
                high[axis] = max(high[axis], c)
        extent = high - low + 1
        for i in range(len(local)):
            x = np.int64(np.floor(local[i, 0] / cell)) - low[0]
            y = np.int64(np.floor(local[i, 1] / cell)) - low[1]
            z = np.int64(np.floor(local[i, 2] / cell)) - low[2]
            out[i] = x + extent[0] * (y + extent[1] * z)
        return extent

    @njit(cache=True, inline="always")
    def _popcount(word):
        # set bits of a uint64 (the SWAR count)
        pairs = np.uint64(0x3333333333333333)
        word = word - ((word >> np.uint64(1)) & np.uint64(0x5555555555555555))
        word = (word & pairs) + ((word >> np.uint64(2)) & pairs)
        word = (word + (word >> np.uint64(4))) & np.uint64(0x0F0F0F0F0F0F0F0F)
        return np.int64((word * np.uint64(0x0101010101010101)) >> np.uint64(56))

    @njit(cache=True)
    def _dense_ranks(keys, size, out):
        # rank of each key among the distinct keys in ascending order, through a bitmap of
        # all ``size`` possible keys and the count of keys before each of its words;
        # returns the count of distinct keys
        words = (size + 63) // 64
        bitmap = np.zeros(words, dtype=np.uint64)
        for i in range(len(keys)):
            bitmap[keys[i] >> 6] |= np.uint64(1) << np.uint64(keys[i] & 63)
        before = np.empty(words, dtype=np.int64)
        count = 0
        for w in range(words):
            before[w] = count
            count += _popcount(bitmap[w])
        for i in range(len(keys)):
            w = keys[i] >> 6
            below = bitmap[w] & ((np.uint64(1) << np.uint64(keys[i] & 63)) - np.uint64(1))
            out[i] = before[w] + _popcount(below)
        return count

    @njit(cache=True)
    def _split_by_side(cell_of, count, normals, areas, out):
        # each cell split in two by the side its points face relative to the cell's
        # area-weighted mean normal, the (cell, side) pairs numbered densely in order
        mean = np.zeros((count, 3))
        for i in range(len(cell_of)):
            c = cell_of[i]
            for axis in range(3):
                mean[c, axis] += areas[i] * normals[i, axis]
        occupied = np.zeros(2 * count, dtype=np.int64)
        for i in range(len(cell_of)):
            c = cell_of[i]
            facing = normals[i, 0] * mean[c, 0] + normals[i, 1] * mean[c, 1] + normals[i, 2] * mean[c, 2]
            out[i] = 2 * c + (1 if facing < 0 else 0)
            occupied[out[i]] = 1
        running = 0
        for k in range(2 * count):
            if occupied[k]:
                occupied[k] = running
                running += 1
        for i in range(len(cell_of)):
            out[i] = occupied[out[i]]

    @njit(cache=True)
    def _kept_counts(indptr, indices, moved, out):
        # pairs per row whose sample has not moved
        for j in range(len(indptr) - 1):
            count = 0
            for p in range(indptr[j], indptr[j + 1]):
                if not moved[indices[p]]:
                    count += 1
            out[j] = count

    @njit(cache=True)
    def _merge_rows(indptr, indices, moved, new_indptr, new_indices, out_indptr, out_indices, out_rows):
        # per row, the kept old pairs and the new ones merged by sample (both ascending)
        for j in range(len(indptr) - 1):
            a, a_end = indptr[j], indptr[j + 1]
            b, b_end = new_indptr[j], new_indptr[j + 1]
            w = out_indptr[j]
            while True:
                while a < a_end and moved[indices[a]]:
                    a += 1
                if a < a_end and (b >= b_end or indices[a] < new_indices[b]):
                    out_indices[w] = indices[a]
                    a += 1
                elif b < b_end:
                    out_indices[w] = new_indices[b]
                    b += 1
                else:
                    break
                out_rows[w] = j
                w += 1


def pair_dot(indptr, indices, samples, quads, *, difference: bool) -> np.ndarray:
    """Per pair (row j, sample k) of a CSR table: |s_k - q_j|^2 or s_k . q_j, float32.

    ``samples`` (n, 3) and ``quads`` (m, 3) are float32; the sums run over the axes in
    order, as in the numpy code.
    """
    out = np.empty(len(indices), dtype=np.float32)
    samples = np.ascontiguousarray(samples, dtype=np.float32)
    quads = np.ascontiguousarray(quads, dtype=np.float32)
    with threads_for(len(indices)):
        _pair_dot(indptr, indices, samples, quads, bool(difference), out)
    return out


def bend_series(cosine: np.ndarray) -> np.ndarray:
    """The series of :data:`BEND_SERIES` at u = (1 - cosine) / 2 of each float32 cosine, in one pass.

    Good where the cosine is at least 1/2; a series rather than an arcsine, which even in a
    branch not taken makes the whole loop many times slower.
    """
    out = np.empty(len(cosine), dtype=np.float32)
    with threads_for(len(cosine)):
        _bend_series(np.ascontiguousarray(cosine, dtype=np.float32), out)
    return out


def quad_ctransform(cost_over_eps, f_over_eps, log_b, indptr, indices) -> tuple[np.ndarray, np.ndarray]:
    """The c-transform of :func:`surfwbn.transport.sinkhorn._quad_ctransform`, two compiled passes per row.

    ``f_over_eps`` is per sample (n,), not per pair. Returns g / eps (m,) float64 and the
    kernel (n_pairs,) float32 whose rows sum to b.
    """
    kernel = np.empty(len(indices), dtype=np.float32)
    row_max = np.empty(len(indptr) - 1, dtype=np.float32)
    g_over_eps = np.empty(len(indptr) - 1, dtype=np.float64)
    f_over_eps = np.ascontiguousarray(f_over_eps, dtype=np.float32)
    with threads_for(len(indices)):
        _ctransform_logits(cost_over_eps, f_over_eps, indptr, indices, kernel, row_max)
        # numpy's exp runs in SIMD lanes, the compiled loop one pair at a time
        np.exp(kernel, out=kernel)
        _ctransform_rows(log_b, indptr, kernel, row_max, g_over_eps)
    return g_over_eps, kernel


def rows_in_order(row: np.ndarray, sample: np.ndarray, indptr: np.ndarray, n_samples: int) -> np.ndarray:
    """The pairs' samples in CSR order, sorted by (row, sample) (int32)."""
    out = np.empty(len(sample), dtype=np.int32)
    _rows_in_order(row, sample, indptr, int(n_samples), out)
    return out


def kept_counts(indptr: np.ndarray, indices: np.ndarray, moved: np.ndarray) -> np.ndarray:
    """Pairs per row of a CSR table whose sample is not flagged in ``moved`` (n,) bool."""
    out = np.empty(len(indptr) - 1, dtype=np.int64)
    _kept_counts(indptr, indices, moved, out)
    return out


def merge_rows(
    indptr: np.ndarray,
    indices: np.ndarray,
    moved: np.ndarray,
    new_indptr: np.ndarray,
    new_indices: np.ndarray,
    out_indptr: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """A CSR table's pairs of unmoved samples merged, row by row and in sample order, with
    new pairs (CSR ``new_indptr``/``new_indices``, samples ascending per row) into rows
    laid out by ``out_indptr``. Returns the indices and the row of each pair (int32)."""
    total = int(out_indptr[-1])
    out_indices = np.empty(total, dtype=np.int32)
    out_rows = np.empty(total, dtype=np.int32)
    _merge_rows(indptr, indices, moved, new_indptr, new_indices, out_indptr, out_indices, out_rows)
    return out_indices, out_rows


def nearest_listed(
    points: np.ndarray,
    normals: np.ndarray | None,
    scale: float,
    cluster_points: np.ndarray,
    cluster_normals: np.ndarray | None,
    cluster: np.ndarray,
    listed: np.ndarray,
    reach: np.ndarray,
) -> np.ndarray:
    """(p,) int64: each piece's nearest cluster in (position, scale * normal), or in position
    where the normals are None, among its own cluster and the clusters ``listed`` (count, k)
    for it, where every cluster not listed is at least ``reach`` (count,) from its own; -1
    where that does not prove it nearest of all."""
    out = np.empty(len(points), dtype=np.int64)
    if normals is None or cluster_normals is None:
        normals, cluster_normals = np.empty((len(points), 0)), np.empty((len(cluster_points), 0))
    with threads_for(len(points) * 4 * (1 + listed.shape[1])):
        _nearest_listed(
            np.ascontiguousarray(points, dtype=np.float64),
            np.ascontiguousarray(normals, dtype=np.float64),
            float(scale),
            np.ascontiguousarray(cluster_points, dtype=np.float64),
            np.ascontiguousarray(cluster_normals, dtype=np.float64),
            np.ascontiguousarray(cluster, dtype=np.int64),
            np.ascontiguousarray(listed, dtype=np.int64),
            np.ascontiguousarray(reach, dtype=np.float64),
            out,
        )
    return out


def cluster_totals(
    cluster: np.ndarray, areas: np.ndarray, points: np.ndarray, normals: np.ndarray, count: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per cluster: the areas' sum (count,), and the area-weighted sums of the points and of
    the normals (count, 3), in one pass."""
    mass = np.zeros(count)
    point_sums = np.zeros((count, 3))
    normal_sums = np.zeros((count, 3))
    _cluster_totals(
        np.ascontiguousarray(cluster, dtype=np.int64),
        np.ascontiguousarray(areas, dtype=np.float64),
        np.ascontiguousarray(points, dtype=np.float64),
        np.ascontiguousarray(normals, dtype=np.float64),
        mass,
        point_sums,
        normal_sums,
    )
    return mass, point_sums, normal_sums


# A bitmap of all cells of a grid (two bits per cell: its own and a 64-bit count per 64
# cells) numbers the occupied ones while the grid has at most this many cells per point
# (16 bytes a point); beyond, a sort.
_DENSE_CELLS_PER_POINT = 64


def grid_clusters(local: np.ndarray, normals: np.ndarray, areas: np.ndarray, cell: float) -> np.ndarray:
    """(p,) int64 cluster of each point: its cell of a grid of side ``cell`` over ``local``
    (p, 3), split in two by the side its normal faces relative to the cell's area-weighted
    mean normal, numbered densely in the order of (cell key, side)."""
    local = np.ascontiguousarray(local, dtype=np.float64)
    keys = np.empty(len(local), dtype=np.int64)
    extent = _grid_keys(local, float(cell), keys)
    size = int(np.prod(extent))
    cell_of = np.empty(len(local), dtype=np.int64)
    if size <= _DENSE_CELLS_PER_POINT * len(local):
        count = int(_dense_ranks(keys, size, cell_of))
    else:
        distinct, inverse = np.unique(keys, return_inverse=True)
        cell_of[:] = inverse.ravel()
        count = len(distinct)
    out = np.empty(len(local), dtype=np.int64)
    _split_by_side(
        cell_of,
        count,
        np.ascontiguousarray(normals, dtype=np.float64),
        np.ascontiguousarray(areas, dtype=np.float64),
        out,
    )
    return out
