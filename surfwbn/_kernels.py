"""Compiled, multi-threaded inner loops (numba), with the numpy code as the fallback.

Each outer iteration of the sampler touches every sample-quadrature pair a few times: the
pair costs, the c-transform that builds the kernel, the Sinkhorn matrix-vector products
and the barycentres. In numpy each of these is a chain of gathers and temporaries of the
size of the pairs; here each is one pass over the pairs in compressed sparse row order,
threaded over rows (quadrature points). The Sinkhorn sweeps themselves stay with
scipy.sparse, whose single matrix-vector products are as fast. numba is a dependency of the
package; where it cannot be imported (a Python newer than its wheels), ``AVAILABLE`` is
False and callers use their numpy code, which gives the same results to float32 rounding.

The kernels are private: they take plain arrays (CSR ``indptr``/``indices``, float32
values) and write into preallocated outputs or return new arrays.
"""

from __future__ import annotations

import os

import numpy as np

try:  # pragma: no cover - exercised by whichever branch the install has
    import numba
    from numba import njit, prange

    AVAILABLE = True
    if not {"NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY"} & set(os.environ):
        # OpenMP or numba's own work queue before TBB: an old system TBB is tried and
        # refused with a warning on stderr at the first parallel loop
        numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]
    # OpenMP's threads sleep between compiled loops instead of spinning, which took a core
    # from the KD-tree searches and sparse products in between; read when OpenMP starts,
    # unless already set
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
except ImportError:
    numba = None
    AVAILABLE = False

__all__ = [
    "AVAILABLE",
    "pair_dot",
    "bend_series",
    "quad_ctransform",
    "closest_on_candidates",
    "rows_in_order",
    "kept_counts",
    "merge_rows",
    "nearest_listed",
    "cluster_totals",
    "face_shape",
    "lattice_pieces",
    "grid_clusters",
    "pair_order",
    "empty_radii",
    "interleaved_bits",
    "kernels_cached",
    "compiled_kernels",
    "warm_up",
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

    @njit(cache=True, inline="always")
    def _closest_on_triangle(p, a, b, c):
        # Ericson, Real-Time Collision Detection, 5.1.5: barycentric weights (of a, b, c)
        # of the closest point of triangle abc to p, and whether it lies on the boundary
        # (an edge or a corner); scalar code, no temporaries
        abx, aby, abz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        acx, acy, acz = c[0] - a[0], c[1] - a[1], c[2] - a[2]
        apx, apy, apz = p[0] - a[0], p[1] - a[1], p[2] - a[2]
        d1 = abx * apx + aby * apy + abz * apz
        d2 = acx * apx + acy * apy + acz * apz
        if d1 <= 0.0 and d2 <= 0.0:
            return 1.0, 0.0, 0.0, True
        bpx, bpy, bpz = p[0] - b[0], p[1] - b[1], p[2] - b[2]
        d3 = abx * bpx + aby * bpy + abz * bpz
        d4 = acx * bpx + acy * bpy + acz * bpz
        if d3 >= 0.0 and d4 <= d3:
            return 0.0, 1.0, 0.0, True
        vc = d1 * d4 - d3 * d2
        if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
            t = d1 / (d1 - d3)
            return 1.0 - t, t, 0.0, True
        cpx, cpy, cpz = p[0] - c[0], p[1] - c[1], p[2] - c[2]
        d5 = abx * cpx + aby * cpy + abz * cpz
        d6 = acx * cpx + acy * cpy + acz * cpz
        if d6 >= 0.0 and d5 <= d6:
            return 0.0, 0.0, 1.0, True
        vb = d5 * d2 - d1 * d6
        if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
            t = d2 / (d2 - d6)
            return 1.0 - t, 0.0, t, True
        va = d3 * d6 - d5 * d4
        if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
            t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
            return 0.0, 1.0 - t, t, True
        denominator = 1.0 / (va + vb + vc)
        v = vb * denominator
        w = vc * denominator
        return 1.0 - v - w, v, w, False

    @njit(parallel=True, cache=True)
    def _closest_on_candidates(points, candidates, triangles, out_points, out_face, out_distance, out_edge):
        n, k = candidates.shape
        for i in prange(n):
            best = np.inf
            p = points[i]
            for c in range(k):
                face = candidates[i, c]
                a, b, d = triangles[face, 0], triangles[face, 1], triangles[face, 2]
                wa, wb, wc, boundary = _closest_on_triangle(p, a, b, d)
                qx = wa * a[0] + wb * b[0] + wc * d[0]
                qy = wa * a[1] + wb * b[1] + wc * d[1]
                qz = wa * a[2] + wb * b[2] + wc * d[2]
                gap = np.sqrt((qx - p[0]) ** 2 + (qy - p[1]) ** 2 + (qz - p[2]) ** 2)
                if gap < best:
                    best = gap
                    out_points[i, 0], out_points[i, 1], out_points[i, 2] = qx, qy, qz
                    out_face[i] = face
                    out_edge[i] = boundary
            out_distance[i] = best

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

    @njit(parallel=True, cache=True)
    def _lattice_pieces(corners, faces, divisions, face_areas, offsets, out, out_areas, out_parents):
        # the centroids of the k^2 sub-triangles of each face, upward ones then downward,
        # each in (i, j) order, as _lattice_centroids lays them, their areas and face
        for f in prange(len(faces)):
            face = faces[f]
            k = divisions[f]
            p = offsets[f]
            area = face_areas[face] / np.float64(k * k)
            for q in range(p, p + k * k):
                out_areas[q] = area
                out_parents[q] = face
            for down in range(2):
                shift = (2.0 / 3.0) if down else (1.0 / 3.0)
                for i in range(k):
                    for j in range(k - i - down):
                        b1 = (i + shift) / k
                        b2 = (j + shift) / k
                        for axis in range(3):
                            origin = corners[face, 0, axis]
                            e1 = corners[face, 1, axis] - origin
                            e2 = corners[face, 2, axis] - origin
                            out[p, axis] = origin + b1 * e1 + b2 * e2
                        p += 1

    @njit(parallel=True, cache=True)
    def _face_shape(corners, tiny, longest, height):
        # each face's longest edge and its height over it (twice its area over that edge),
        # as numpy's norms and cross product sum them: ((x + y) + z)
        for f in prange(corners.shape[0]):
            best = 0.0
            for i in range(3):
                j = (i + 2) % 3
                dx = corners[f, i, 0] - corners[f, j, 0]
                dy = corners[f, i, 1] - corners[f, j, 1]
                dz = corners[f, i, 2] - corners[f, j, 2]
                length = np.sqrt((dx * dx + dy * dy) + dz * dz)
                if i == 0 or length > best:
                    best = length
            ax = corners[f, 1, 0] - corners[f, 0, 0]
            ay = corners[f, 1, 1] - corners[f, 0, 1]
            az = corners[f, 1, 2] - corners[f, 0, 2]
            bx = corners[f, 2, 0] - corners[f, 1, 0]
            by = corners[f, 2, 1] - corners[f, 1, 1]
            bz = corners[f, 2, 2] - corners[f, 1, 2]
            cx = ay * bz - az * by
            cy = az * bx - ax * bz
            cz = ax * by - ay * bx
            longest[f] = best
            height[f] = np.sqrt((cx * cx + cy * cy) + cz * cz) / max(best, tiny)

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

    @njit(cache=True, inline="always")
    def _counting_pass(keys, size, order, out):
        # ``order`` stably sorted by keys[order] (in [0, size)) into ``out``
        start = np.zeros(size + 1, dtype=np.int64)
        for t in range(len(order)):
            start[keys[order[t]] + 1] += 1
        for k in range(size):
            start[k + 1] += start[k]
        for t in range(len(order)):
            i = order[t]
            out[start[keys[i]]] = i
            start[keys[i]] += 1

    @njit(cache=True)
    def _pair_order(first, second, size, out):
        # the stable order of the pairs (first, second), both in [0, size): two counting
        # sorts, by the second then by the first
        by_second = np.empty(len(first), dtype=np.int64)
        _counting_pass(second, size, np.arange(len(first)), by_second)
        _counting_pass(first, size, by_second, out)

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


if AVAILABLE:

    @njit(parallel=True, cache=True)
    def _interleaved_bits(grid, bits, out):
        # each row's three coordinates' low ``bits`` bits interleaved, x lowest
        for i in prange(grid.shape[0]):
            code = np.uint64(0)
            for bit in range(bits):
                for axis in range(3):
                    code |= ((grid[i, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
            out[i] = code

    @njit(parallel=True, cache=True)
    def _empty_radii(planar, half_square, directions, out):
        for b in prange(planar.shape[0]):
            for a in range(directions.shape[0]):
                ux, uy = directions[a, 0], directions[a, 1]
                best = np.inf
                for k in range(planar.shape[1]):
                    reach = planar[b, k, 0] * ux + planar[b, k, 1] * uy
                    if reach > 0:
                        limit = half_square[b, k] / reach
                        if limit < best:
                            best = limit
                out[b, a] = best


# Below this many pairs (or points) a kernel runs on one thread: waking the others costs
# more than they save, and far more on a machine whose cores are busy with other work.
PARALLEL_MIN_WORK = 500_000


class _threads_for:
    """Context: as many threads as numba has for ``work`` items, else one."""

    def __init__(self, work: int) -> None:
        self.count = int(numba.config.NUMBA_NUM_THREADS) if work >= PARALLEL_MIN_WORK else 1

    def __enter__(self) -> None:
        self.previous = numba.get_num_threads()
        numba.set_num_threads(self.count)

    def __exit__(self, *exc: object) -> None:
        numba.set_num_threads(self.previous)


def pair_dot(indptr, indices, samples, quads, *, difference: bool) -> np.ndarray:
    """Per pair (row j, sample k) of a CSR table: |s_k - q_j|^2 or s_k . q_j, float32.

    ``samples`` (n, 3) and ``quads`` (m, 3) are float32; the sums run over the axes in
    order, as in the numpy code.
    """
    out = np.empty(len(indices), dtype=np.float32)
    samples = np.ascontiguousarray(samples, dtype=np.float32)
    quads = np.ascontiguousarray(quads, dtype=np.float32)
    with _threads_for(len(indices)):
        _pair_dot(indptr, indices, samples, quads, bool(difference), out)
    return out


def bend_series(cosine: np.ndarray) -> np.ndarray:
    """The series of :data:`BEND_SERIES` at u = (1 - cosine) / 2 of each float32 cosine, in one pass.

    Good where the cosine is at least 1/2; a series rather than an arcsine, which even in a
    branch not taken makes the whole loop many times slower.
    """
    out = np.empty(len(cosine), dtype=np.float32)
    with _threads_for(len(cosine)):
        _bend_series(np.ascontiguousarray(cosine, dtype=np.float32), out)
    return out


def quad_ctransform(cost_over_eps, f_over_eps, log_b, indptr, indices) -> tuple[np.ndarray, np.ndarray]:
    """The c-transform of :func:`surfwbn.transport._quad_ctransform`, two compiled passes per row.

    ``f_over_eps`` is per sample (n,), not per pair. Returns g / eps (m,) float64 and the
    kernel (n_pairs,) float32 whose rows sum to b.
    """
    kernel = np.empty(len(indices), dtype=np.float32)
    row_max = np.empty(len(indptr) - 1, dtype=np.float32)
    g_over_eps = np.empty(len(indptr) - 1, dtype=np.float64)
    f_over_eps = np.ascontiguousarray(f_over_eps, dtype=np.float32)
    with _threads_for(len(indices)):
        _ctransform_logits(cost_over_eps, f_over_eps, indptr, indices, kernel, row_max)
        # numpy's exp runs in SIMD lanes, the compiled loop one pair at a time
        np.exp(kernel, out=kernel)
        _ctransform_rows(log_b, indptr, kernel, row_max, g_over_eps)
    return g_over_eps, kernel


def closest_on_candidates(points, candidates, triangles):
    """Closest point of each point on its candidate faces (exact, per face; the nearest wins).

    Returns points (n, 3), face (n,), distance (n,) and on_boundary (n,).
    """
    n = len(points)
    out_points = np.empty((n, 3))
    out_face = np.empty(n, dtype=np.int64)
    out_distance = np.empty(n)
    out_edge = np.empty(n, dtype=np.bool_)
    points = np.ascontiguousarray(points, dtype=np.float64)
    candidates = np.ascontiguousarray(candidates, dtype=np.int64)
    triangles = np.ascontiguousarray(triangles, dtype=np.float64)
    with _threads_for(candidates.size * 8):
        _closest_on_candidates(points, candidates, triangles, out_points, out_face, out_distance, out_edge)
    return out_points, out_face, out_distance, out_edge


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
    with _threads_for(len(points) * 4 * (1 + listed.shape[1])):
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


def face_shape(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n_f,) longest edge and (n_f,) height over it of each triangle of ``corners``
    (n_f, 3, 3), in one pass: the values of the numpy norms and cross product."""
    longest = np.empty(len(corners))
    height = np.empty(len(corners))
    with _threads_for(len(corners) * 8):
        _face_shape(np.ascontiguousarray(corners, dtype=np.float64), np.finfo(float).tiny, longest, height)
    return longest, height


def lattice_pieces(
    corners: np.ndarray, faces: np.ndarray, divisions: np.ndarray, face_areas: np.ndarray, room: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The k^2 equal sub-triangles of ``faces`` (k = ``divisions``), face by face in the
    given order: their centroids (p, 3), areas (p,) and faces (p,); ``corners`` (n_f, 3, 3),
    ``face_areas`` (n_f,). The arrays have ``room`` rows more at the end, left unset, for
    the caller's other pieces."""
    counts = divisions.astype(np.int64) ** 2
    offsets = np.cumsum(counts) - counts
    total = int(counts.sum())
    out = np.empty((total + room, 3))
    out_areas = np.empty(total + room)
    out_parents = np.empty(total + room, dtype=np.int64)
    with _threads_for(total * 4):
        _lattice_pieces(
            np.ascontiguousarray(corners, dtype=np.float64),
            np.ascontiguousarray(faces, dtype=np.int64),
            np.ascontiguousarray(divisions, dtype=np.int64),
            np.ascontiguousarray(face_areas, dtype=np.float64),
            offsets,
            out,
            out_areas,
            out_parents,
        )
    return out, out_areas, out_parents


# A bitmap of all cells of a grid (two bits per cell: its own and a 64-bit count per 64
# cells) numbers the occupied ones while the grid has at most this many cells per point
# (16 bytes a point); beyond, a sort.
_DENSE_CELLS_PER_POINT = 64


def pair_order(first: np.ndarray, second: np.ndarray, size: int) -> np.ndarray:
    """(p,) int64: the stable order of the integer pairs (first, second), both in [0, size):
    ``np.argsort(first * size + second, kind="stable")``, by two counting sorts."""
    out = np.empty(len(first), dtype=np.int64)
    _pair_order(
        np.ascontiguousarray(first, dtype=np.int64),
        np.ascontiguousarray(second, dtype=np.int64),
        int(size),
        out,
    )
    return out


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


def interleaved_bits(grid: np.ndarray, bits: int) -> np.ndarray:
    """(p,) uint64 Morton codes of (p, 3) uint64 grid coordinates: bit b of axis a of each
    row goes to bit 3 b + a, for b below ``bits``."""
    out = np.empty(len(grid), dtype=np.uint64)
    with _threads_for(len(grid) * bits):
        _interleaved_bits(np.ascontiguousarray(grid, dtype=np.uint64), int(bits), out)
    return out


def empty_radii(planar: np.ndarray, half_square: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """min over k of half_square[b, k] / (planar[b, k] . directions[a]), over the positive
    dot products (inf where none), (b, A) float64: :func:`surfwbn.pointcloud.areas._empty_radii`
    without its (b, A, k) temporaries.
    """
    out = np.empty((planar.shape[0], directions.shape[0]))
    with _threads_for(planar.shape[0] * planar.shape[1] * directions.shape[0]):
        _empty_radii(
            np.ascontiguousarray(planar, dtype=np.float64),
            np.ascontiguousarray(half_square, dtype=np.float64),
            np.ascontiguousarray(directions, dtype=np.float64),
            out,
        )
    return out


def _dispatchers() -> dict:
    # the kernels Python calls, by name: the inlined helpers are compiled into their callers
    if not AVAILABLE:
        return {}
    from numba.core.registry import CPUDispatcher

    found = {name: value for name, value in globals().items() if isinstance(value, CPUDispatcher)}
    return {name: kernel for name, kernel in found.items() if kernel.targetoptions.get("inline") != "always"}


def kernels_cached() -> bool:
    """Whether every kernel has a compiled version in numba's on-disk cache, checked without compiling.

    True without numba (nothing to compile). The check reads each kernel's cache index, which
    numba keys to this source file and numba version; where a cache cannot be read, False.
    A False means the first sampling run compiles the kernels, about 10 s (see :func:`warm_up`).
    """
    try:
        return all(kernel._cache._cache_file._load_index() for kernel in _dispatchers().values())
    except Exception:  # noqa: BLE001 - numba's private cache layout; unknown counts as absent
        return False


def compiled_kernels() -> dict[str, int]:
    """The number of compiled signatures of each kernel in this process, by name."""
    return {name: len(kernel.signatures) for name, kernel in _dispatchers().items()}


def warm_up() -> dict[str, int]:
    """Compile every kernel (or load it from numba's cache) on tiny inputs, so later runs start at once.

    Runs the sampler on the unit square, a small mesh with crease features and a point cloud
    (a few hundred samples each), and the incremental neighbour update directly, since a
    run that small never takes it. ``make setup`` calls it once after installing; the kernels
    are cached on disk (numba's ``cache=True``), so it is quick when they are already there.

    Returns
    -------
    dict of str to int
        :func:`compiled_kernels` afterwards: every kernel has at least one signature.
    """
    if not AVAILABLE:
        return {}
    from .api import sample
    from .io import bundled_mesh_path, load_surface
    from .mesh.surface import unit_square
    from .pointcloud import make_point_surface
    from .transport import cost

    sample(unit_square(), 64, seed=0)
    mesh = load_surface(bundled_mesh_path())
    cloud = sample(mesh, 400, seed=0).points
    sample(make_point_surface(cloud), 64, seed=0)
    _warm_merged_rows(cost, np.random.default_rng(0))
    return compiled_kernels()


def _warm_merged_rows(cost, rng: np.random.Generator) -> None:
    # surfwbn.cost.refreshed_table's incremental path, on a table too small for it to choose
    samples = rng.random((50, 3))
    quads = rng.random((200, 3))
    table = cost.neighbour_table(samples, quads, 0.3, slack=0.05)
    moved = np.zeros(len(samples), dtype=bool)
    moved[:3] = True
    movers = np.flatnonzero(moved).astype(table.indices.dtype)
    from scipy.spatial import cKDTree

    found_sample, found_row = cost._search_pairs(
        cKDTree(samples[movers]), movers, table.search_radius, cost.quad_trees(quads), movers=True
    )
    cost._merged_rows(table, moved, found_sample, found_row, samples, quads)
