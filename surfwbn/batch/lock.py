"""The output folder of a batch: checked before any work, created, and locked against a second batch."""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["check_output_folder", "output_folder"]

log = logging.getLogger(__name__)

_LOCK_NAME = ".surfwbn-batch.lock"


def check_output_folder(out_dir: str | os.PathLike) -> Path:
    """Check that the output folder exists or can be created, without creating it.

    Raises
    ------
    NotADirectoryError, PermissionError
        Naming the folder and why it cannot be made.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise NotADirectoryError(f"cannot create output folder {out_dir}: a file of that name exists")
    ancestor = out_dir.absolute()
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise NotADirectoryError(f"cannot create output folder {out_dir}: {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot create output folder {out_dir}: {ancestor} is not writable")
    return out_dir


def _remove_partial_files(out_dir: Path) -> int:
    removed = 0
    for path in out_dir.rglob(".*.part"):
        if path.is_file():
            path.unlink(missing_ok=True)
            removed += 1
    return removed


def _take_lock(lock_path: Path, out_dir: Path):
    # an exclusive lock on the lock file; the file is removed when the batch ends, so the lock
    # taken must be on the file that is still there under that name (else try the new one)
    import fcntl

    for _ in range(10):
        lock = open(lock_path, "a")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            raise OSError(f"another batch is writing to {out_dir}") from None
        try:
            current = os.stat(lock_path).st_ino
        except FileNotFoundError:
            current = None
        if current == os.fstat(lock.fileno()).st_ino:
            return lock
        lock.close()
    raise OSError(f"could not lock {out_dir}: its lock file keeps changing")


@contextmanager
def output_folder(out_dir: str | os.PathLike) -> Iterator[Path]:
    """Create (if needed) and hold the output folder for one run of a batch.

    While the block runs the folder is locked against a second batch (through a hidden lock
    file, removed at the end), the temporary files a killed run left are removed first, and
    a folder this call created is removed again if the block fails before anything is
    written into it.

    Raises
    ------
    OSError
        If the folder cannot be created, or another batch holds it.
    """
    out_dir = check_output_folder(out_dir)
    created = not out_dir.exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OSError(f"cannot create output folder {out_dir}: {error.strerror or error}") from None
    lock_path = out_dir / _LOCK_NAME
    lock = _take_lock(lock_path, out_dir)
    try:
        removed = _remove_partial_files(out_dir)
        if removed:
            log.info("removed %d temporary files left by an earlier run in %s", removed, out_dir)
        try:
            yield out_dir
        except BaseException:
            if created and [p.name for p in out_dir.iterdir()] == [_LOCK_NAME]:
                lock_path.unlink(missing_ok=True)
                out_dir.rmdir()
            raise
    finally:
        # removed while still held: a batch that opened the old file finds it gone and retries
        lock_path.unlink(missing_ok=True)
        lock.close()
