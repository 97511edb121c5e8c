"""Compiled loops of the mesh code (numba), each the twin of the numpy code it replaces.

The face shapes and lattice pieces of :mod:`surfwbn.mesh.surface`, the stable edge order of
:mod:`surfwbn.mesh.features` and the closest points of :mod:`surfwbn.mesh.projection`; the
callers keep their numpy code as the fallback where ``AVAILABLE`` is False. Private: plain
arrays in, new or preallocated arrays out.
"""

from __future__ import annotations

import numpy as np

from .._numba import AVAILABLE, njit, prange, threads_for

__all__ = [
    "AVAILABLE",
    "face_shape",
    "lattice_pieces",
    "pair_order",
    "closest_on_candidates",
]


if AVAILABLE:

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
    with threads_for(candidates.size * 8):
        _closest_on_candidates(points, candidates, triangles, out_points, out_face, out_distance, out_edge)
    return out_points, out_face, out_distance, out_edge


def face_shape(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n_f,) longest edge and (n_f,) height over it of each triangle of ``corners``
    (n_f, 3, 3), in one pass: the values of the numpy norms and cross product."""
    longest = np.empty(len(corners))
    height = np.empty(len(corners))
    with threads_for(len(corners) * 8):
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
    with threads_for(total * 4):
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
