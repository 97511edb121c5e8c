"""Reference point sets with known spacing and spectra, to compare samplers against.

All are seeded (``seed``: 0 by default, None for a fresh seed, an int or a numpy Generator) and live on
the unit square, seen as a torus where that matters, except :func:`random_on_surface`.
"""

from __future__ import annotations

import numpy as np

from .._validate import random_generator
from ..mesh.surface import Surface

__all__ = ["hex_lattice", "random_square", "jittered_grid", "dart_throwing", "random_on_surface"]


def hex_lattice(columns: int = 26, rows: int = 30) -> np.ndarray:
    """A hexagonal lattice on the unit torus, shape (columns * rows, 2).

    Spacing 1 / columns along x, rows 1 / rows apart, every other row shifted by half a
    spacing; ``rows`` must be even for the torus to close. 26 x 30 is hexagonal to 0.07 %
    (the ideal row spacing is sqrt(3) / 52 = 0.03331, 1 / 30 = 0.03333).
    """
    if rows % 2:
        raise ValueError(f"rows must be even for the lattice to close on the torus, got {rows}")
    i, j = np.meshgrid(np.arange(columns), np.arange(rows))
    return np.column_stack([((i + 0.5 * (j % 2)) / columns).ravel(), (j / rows).ravel()])


def random_square(n: int, *, seed=0) -> np.ndarray:
    """n uniform random points in the unit square, shape (n, 2)."""
    return random_generator(seed).random((n, 2))


def jittered_grid(side: int, *, jitter: float = 1.0, seed=0) -> np.ndarray:
    """One point per cell of a side x side grid, moved uniformly by up to ``jitter`` / 2 cells.

    Two points are never closer than (1 - jitter) / side (neighbouring cells' points are
    at least that far apart along one axis), so the set has that minimum distance.

    Returns
    -------
    (side^2, 2) float array
    """
    rng = random_generator(seed)
    i, j = np.meshgrid(np.arange(side), np.arange(side))
    centre = (np.column_stack([i.ravel(), j.ravel()]) + 0.5) / side
    return centre + (rng.random(centre.shape) - 0.5) * jitter / side


def dart_throwing(n: int, radius: float, *, seed=0, max_attempts: int | None = None) -> np.ndarray:
    """Dart throwing on the unit torus: uniform candidates kept if no kept point is within ``radius``.

    Stops at n points or after ``max_attempts`` candidates (default 2000 n), whichever is
    first. Every pair of the result is at least ``radius`` apart (toroidally).

    Parameters
    ----------
    n : int
        Points wanted.
    radius : float
        Minimum distance.

    Returns
    -------
    (m, 2) float array, m <= n

    Examples
    --------
    >>> from scipy.spatial.distance import pdist
    >>> points = dart_throwing(200, 0.05, seed=0)
    >>> len(points), bool(pdist(points).min() >= 0.05)
    (200, True)
    """
    rng = random_generator(seed)
    cells = max(int(1.0 / radius), 1)  # a cell side >= radius: conflicts are in the 3 x 3 block
    grid: dict[tuple[int, int], list[int]] = {}
    kept = np.empty((n, 2))
    count = 0
    attempts = 2000 * n if max_attempts is None else max_attempts
    batch = 4096
    tried = 0
    while count < n and tried < attempts:
        for x, y in rng.random((batch, 2)):
            tried += 1
            cx, cy = int(x * cells) % cells, int(y * cells) % cells
            clear = True
            for u in (-1, 0, 1):
                for v in (-1, 0, 1):
                    for index in grid.get(((cx + u) % cells, (cy + v) % cells), ()):
                        dx = abs(x - kept[index, 0])
                        dy = abs(y - kept[index, 1])
                        if min(dx, 1 - dx) ** 2 + min(dy, 1 - dy) ** 2 < radius * radius:
                            clear = False
                            break
                    if not clear:
                        break
                if not clear:
                    break
            if clear:
                kept[count] = (x, y)
                grid.setdefault((cx, cy), []).append(count)
                count += 1
                if count == n:
                    break
            if tried >= attempts:
                break
    return kept[:count].copy()


def random_on_surface(surface: Surface, n: int, *, seed=0) -> tuple[np.ndarray, np.ndarray]:
    """n uniform random points on a surface (faces by area, uniform barycentric coordinates).

    Returns
    -------
    points : (n, 3) float array
    face_index : (n,) int array
    """
    rng = random_generator(seed)
    face = rng.choice(len(surface.faces), size=n, p=surface.face_areas / surface.area)
    a, b = rng.random(n), rng.random(n)
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    corners = surface.vertices[surface.faces[face]]
    points = (
        corners[:, 0]
        + a[:, None] * (corners[:, 1] - corners[:, 0])
        + b[:, None] * (corners[:, 2] - corners[:, 0])
    )
    return points, face
