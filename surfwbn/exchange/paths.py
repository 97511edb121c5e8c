"""Where files may be read and written: the checks every reader and writer of the package makes first.

A reader checks that its file exists, is a file and can be read (:func:`readable_file`); a
writer checks the extension and that its folder takes a new file (:func:`check_suffix`,
then :func:`~surfwbn.exchange.atomic.check_destination`), so that a command fails on a bad
path before any work. The writes themselves are all or nothing (:mod:`surfwbn.exchange.atomic`).
"""

from __future__ import annotations

import os
from pathlib import Path

from .atomic import check_destination

__all__ = [
    "readable_file",
    "check_suffix",
]


def readable_file(path: Path, what: str) -> None:
    """Check that ``path`` exists, is a file and can be read; errors name ``what`` it is.

    Raises
    ------
    FileNotFoundError, ValueError, PermissionError
        A missing path, a path that is not a file, a file that cannot be read.
    """
    if not path.exists():
        raise FileNotFoundError(f"{what} not found: {path}")
    if not path.is_file():
        raise ValueError(f"{what} is not a file: {path}")
    if not os.access(path, os.R_OK):
        raise PermissionError(f"{what} is not readable: {path}")


def check_suffix(path: str | os.PathLike, suffixes: tuple[str, ...], what: str) -> Path:
    """Check that ``path`` can be written and has one of ``suffixes``, before any work.

    Raises
    ------
    ValueError
        A wrong extension, or a folder as the path.
    FileNotFoundError, PermissionError
        A missing or read-only folder.
    """
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise ValueError(
            f"{what} {path} must end in {' or '.join(suffixes)}, not {path.suffix.lower() or '(none)'!r}"
        )
    return check_destination(path, what)
