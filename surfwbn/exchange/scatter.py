"""Labelled 2D scatters as CSV: the input and output of scatterplot abstraction."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .atomic import atomic_write
from .paths import check_suffix, readable_file

__all__ = [
    "load_scatter_csv",
    "save_scatter_csv",
]


def load_scatter_csv(
    path: str | os.PathLike, label_column: str, x_column: str = "x", y_column: str = "y"
) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """A labelled 2D scatter from a CSV file with a header row.

    Parameters
    ----------
    path : str or path-like
    label_column : str
        The column holding each point's class (any text: names or numbers).
    x_column, y_column : str
        The coordinate columns.

    Returns
    -------
    points : (m, 2) float array
    labels : (m,) int array
        Class index of each point, 0..k-1, in the order of ``names``.
    names : tuple of str
        The class labels, sorted (numerically if they are all numbers).

    Raises
    ------
    FileNotFoundError, PermissionError
        A missing or unreadable file.
    ValueError
        A file that is not a CSV with a header, a missing column (the message lists the
        columns there are), a coordinate that is not a finite number, no rows.
    """
    import csv

    path = Path(path)
    readable_file(path, "CSV file")
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except (UnicodeDecodeError, csv.Error) as error:
        raise ValueError(f"{path}: could not read a CSV file ({type(error).__name__})") from None
    if not rows:
        raise ValueError(f"{path}: the file is empty")
    header = [name.strip() for name in rows[0]]
    for column in (x_column, y_column, label_column):
        if column not in header:
            raise ValueError(f"{path}: no column {column!r} (it has: {', '.join(header) or 'none'})")
    body = [row for row in rows[1:] if any(cell.strip() for cell in row)]
    if not body:
        raise ValueError(f"{path}: no data rows")
    if any(len(row) != len(header) for row in body):
        line = next(i for i, row in enumerate(body) if len(row) != len(header))
        raise ValueError(f"{path}: row {line + 2} has {len(body[line])} fields, the header {len(header)}")
    table = np.array(body, dtype=object)
    try:
        points = table[:, [header.index(x_column), header.index(y_column)]].astype(np.float64)
    except ValueError:
        raise ValueError(f"{path}: columns {x_column!r} and {y_column!r} must hold numbers") from None
    if not np.all(np.isfinite(points)):
        raise ValueError(f"{path}: columns {x_column!r} and {y_column!r} hold NaN or infinite values")
    text = np.array([cell.strip() for cell in table[:, header.index(label_column)]])
    names = sorted(set(text.tolist()))
    try:
        names = sorted(names, key=float)
    except ValueError:
        pass
    lookup = {name: index for index, name in enumerate(names)}
    labels = np.array([lookup[t] for t in text], dtype=np.int64)
    return points, labels, tuple(names)


def save_scatter_csv(
    path: str | os.PathLike,
    points: np.ndarray,
    labels: np.ndarray,
    names: tuple[str, ...],
    *,
    header: tuple[str, str, str] = ("x", "y", "label"),
) -> Path:
    """Write a labelled 2D scatter as CSV (``x,y,label`` with the class names), atomically."""
    path = check_suffix(path, (".csv",), "CSV file")
    lines = [",".join(header)]
    lines += [f"{x:.17g},{y:.17g},{names[c]}" for (x, y), c in zip(np.asarray(points), labels, strict=True)]
    with atomic_write(path) as handle:
        handle.write(("\n".join(lines) + "\n").encode("utf-8"))
    return path
