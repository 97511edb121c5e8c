"""All-or-nothing file outputs: checked before the work, written to temporary files, renamed at the end.

A command that writes several files opens an :class:`OutputSet` of them before it reads or
samples anything. Entering the set checks every destination (the folder exists and takes a
new file, the name fits the file system, the path is not a folder) and reserves a short
hidden temporary file beside each (``.swbn-XXXXXXXX.part``, 19 characters, so that a legal
long name never fails for its temporary's sake). Every :func:`atomic_write` of a path of the
set while it is open fills that path's temporary file; leaving the set without an error
renames them all onto their paths, leaving it with one removes them all, so that no output
appears. Error messages name the user's paths, never the temporary ones.

An :func:`atomic_write` outside any set is a set of one file.
"""

from __future__ import annotations

import contextvars
import errno
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

__all__ = ["OutputSet", "atomic_write", "check_destination", "outputs"]

#: Prefix and suffix of the temporary files (a sweep of a folder may remove ``.*.part``).
TEMP_PREFIX, TEMP_SUFFIX = ".swbn-", ".part"

#: The longest file name assumed where the file system does not say (Linux, macOS, Windows).
DEFAULT_NAME_MAX = 255

# the output sets open in this thread or task, innermost last
_OPEN_SETS: contextvars.ContextVar[tuple[OutputSet, ...]] = contextvars.ContextVar(
    "surfwbn_output_sets", default=()
)


def _folder(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (AttributeError, OSError, ValueError):  # no pathconf (Windows) or no answer
        return DEFAULT_NAME_MAX


def _reserve(path: Path, what: str) -> Path:
    # create the hidden temporary file beside ``path``: the test that the folder takes a file
    folder = _folder(path)
    try:
        handle, name = tempfile.mkstemp(dir=folder, prefix=TEMP_PREFIX, suffix=TEMP_SUFFIX)
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise _error(
            type(error), error.errno, f"{what} folder is not writable: {folder} ({reason})"
        ) from None
    os.close(handle)
    return Path(name)


def _check_folder(path: Path, what: str) -> Path:
    folder = _folder(path)
    if not folder.exists():
        ancestor = folder
        while not ancestor.exists() and ancestor != ancestor.parent:
            ancestor = ancestor.parent
        if ancestor.exists() and not ancestor.is_dir():
            raise _error(
                NotADirectoryError,
                errno.ENOTDIR,
                f"{what} folder does not exist: {folder} ({ancestor} is a file)",
            )
        raise _error(FileNotFoundError, errno.ENOENT, f"{what} folder does not exist: {folder}")
    if not folder.is_dir():
        raise _error(
            NotADirectoryError, errno.ENOTDIR, f"{what} folder does not exist: {folder} (it is a file)"
        )
    return folder


def check_destination(path: str | os.PathLike, what: str = "output", *, reserve: bool = False) -> Path:
    """Check, before any work, that a new file can be written to ``path``; one-line errors.

    Parameters
    ----------
    path : str or path-like
    what : str
        What the file is, for the messages (``"output"``, ``"--png picture"``).
    reserve : bool
        Keep the temporary file the check creates and return its path (for :class:`OutputSet`).

    Returns
    -------
    pathlib.Path
        ``path`` (or, with ``reserve``, the reserved temporary file beside it).

    Raises
    ------
    FileNotFoundError, NotADirectoryError
        The folder does not exist, or a file stands where a folder of the path should be.
    IsADirectoryError
        ``path`` is a folder.
    OSError
        The name is longer than the file system allows (``ENAMETOOLONG``), or the folder does
        not take a new file (``PermissionError`` and others: read-only, ``/proc``).
    """
    path = Path(path)
    if path.name in ("", ".", ".."):
        raise _error(IsADirectoryError, errno.EISDIR, f"{what} path is a folder: {path}")
    folder = _check_folder(path, what)
    length, limit = len(os.fsencode(path.name)), _name_max(folder)
    if length > limit:
        raise _error(
            OSError,
            errno.ENAMETOOLONG,
            f"{what} file name is {length} bytes long, the file system allows at most {limit}: "
            f"{path.name[:24]}...{path.name[-12:]}",
        )
    if path.is_dir():
        raise _error(IsADirectoryError, errno.EISDIR, f"{what} path is a folder: {path}")
    temporary = _reserve(path, what)
    if reserve:
        return temporary
    temporary.unlink(missing_ok=True)
    return path


def _error(kind: type[OSError], code: int | None, message: str) -> OSError:
    # an OSError of this kind and errno whose text is the message alone (no "[Errno n]")
    error = kind(message)
    error.errno = code
    return error


def _umask() -> int:
    # the process's umask (reading it means setting it: set it straight back)
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _user_error(error: OSError, temporary: Path, path: Path) -> OSError:
    # the same error naming the user's path where it named the temporary file or nothing
    if error.errno is None or error.filename not in (None, str(temporary)):
        return error
    renamed = type(error)(error.errno, error.strerror or str(error), str(path))
    renamed.__traceback__ = error.__traceback__
    return renamed


class OutputSet:
    """The files one command writes, all of them or none.

    Parameters
    ----------
    destinations : mapping of str to path, or iterable of paths
        The outputs; a mapping gives what each is for the messages (``{"-o": out, "--png":
        png}``). ``None`` entries (options not given) are left out.

    Notes
    -----
    Use as a context manager around the whole command, loading included: entering checks
    every destination and reserves its temporary file (see :func:`check_destination`), so
    that a path that cannot be written fails before any work. Inside, write each output
    with :func:`atomic_write` (as every writer of the package does) or by name to
    :meth:`temporary`. Leaving without an error renames the written temporaries onto their
    paths and removes the others; leaving with an error removes them all. Only the final
    renames, in the same folders, can fail part-way (a file system that fails a rename of a
    file it just created).
    """

    def __init__(self, destinations: Mapping[str, str | os.PathLike | None] | Iterable) -> None:
        if isinstance(destinations, Mapping):
            pairs = [(str(what), path) for what, path in destinations.items()]
        else:
            pairs = [("output", path) for path in destinations]
        self._what: dict[str, tuple[str, Path]] = {}
        for what, path in pairs:
            if path is None:
                continue
            key = os.path.abspath(path)
            if key in self._what:
                raise ValueError(f"{what} {path} is also {self._what[key][0]}: give each output its own path")
            self._what[key] = (what, Path(path))
        self._temporary: dict[str, Path] = {}
        self._written: set[str] = set()
        self._token: contextvars.Token | None = None

    def __enter__(self) -> OutputSet:
        try:
            for key, (what, path) in self._what.items():
                self._temporary[key] = check_destination(path, what, reserve=True)
        except BaseException:
            self._discard()
            raise
        self._token = _OPEN_SETS.set((*_OPEN_SETS.get(), self))
        return self

    def __exit__(self, kind, error, trace) -> None:
        if self._token is not None:
            _OPEN_SETS.reset(self._token)
            self._token = None
        if error is not None:
            self._discard()
            return
        try:
            self._commit()
        finally:
            self._discard()

    def __contains__(self, path: str | os.PathLike) -> bool:
        return os.path.abspath(path) in self._temporary

    def temporary(self, path: str | os.PathLike) -> Path:
        """The temporary file of output ``path``, for a writer that takes a file name; marks it written."""
        key = os.path.abspath(path)
        if key not in self._temporary:
            raise KeyError(f"{path} is not an output of this set")
        self._written.add(key)
        return self._temporary[key]

    @contextmanager
    def open(self, path: str | os.PathLike) -> Iterator[BinaryIO]:
        """A binary handle on the temporary file of output ``path``, marked written if the block succeeds."""
        key = os.path.abspath(path)
        temporary, target = self._temporary[key], self._what[key][1]
        self._written.discard(key)
        try:
            with open(temporary, "wb") as handle:
                yield handle
        except OSError as error:
            raise _user_error(error, temporary, target) from None
        self._written.add(key)

    def _commit(self) -> None:
        mode = 0o666 & ~_umask()
        for key in list(self._written):
            temporary, target = self._temporary.pop(key), self._what[key][1]
            try:
                os.chmod(temporary, mode)
                os.replace(temporary, target)
            except OSError as error:
                temporary.unlink(missing_ok=True)
                raise _user_error(error, temporary, target) from None

    def _discard(self) -> None:
        for temporary in self._temporary.values():
            temporary.unlink(missing_ok=True)
        self._temporary.clear()
        self._written.clear()


def outputs(destinations: Mapping[str, str | os.PathLike | None] | Iterable) -> OutputSet:
    """The :class:`OutputSet` of ``destinations``: ``with outputs({"-o": out, "--png": png}):``."""
    return OutputSet(destinations)


def _open_set_of(path: Path) -> OutputSet | None:
    for output_set in reversed(_OPEN_SETS.get()):
        if path in output_set:
            return output_set
    return None


@contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Yield a binary file handle whose content replaces ``path`` only if the block succeeds.

    Within an open :class:`OutputSet` holding ``path`` the content waits in the set's
    temporary file until the set closes; otherwise it is renamed onto ``path`` at the end
    of the block. On any error no file appears and ``path`` is left as it was. The file
    gets the permissions a plain ``open`` would give it (0666 less the umask).
    """
    path = Path(path)
    output_set = _open_set_of(path)
    if output_set is not None:
        with output_set.open(path) as handle:
            yield handle
        return
    with OutputSet([path]) as single, single.open(path) as handle:
        yield handle
