"""The manifest of a batch: which shapes there are, which are done, and the lines that record them."""

from __future__ import annotations

import datetime
import glob
import hashlib
import json
import logging
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..exchange.atomic import atomic_write
from .settings import BatchSettings

if TYPE_CHECKING:
    from .worker import ShapeSamples

__all__ = [
    "MANIFEST_NAME",
    "ShapeTask",
    "BatchPlan",
    "BatchInputs",
    "find_inputs",
    "find_shapes",
    "file_sha256",
    "read_manifest",
    "write_manifest",
    "open_manifest",
    "check_settings",
    "plan_batch",
    "output_matches",
    "shape_record",
]

log = logging.getLogger(__name__)

MANIFEST_NAME = "manifest.jsonl"


@dataclass(frozen=True)
class ShapeTask:
    """One shape to sample.

    Attributes
    ----------
    source : Path
        Absolute path of the mesh file.
    output : str
        Output path relative to the output folder, with ``/`` separators.
    sha256 : str or None
        Hex digest of the file's bytes (None when it could not be read).
    density_file : Path or None
        Absolute path of the shape's density file, with a ``{stem}`` density pattern.
    density_sha256 : str or None
        Hex digest of that file's bytes (None without one, or when it could not be read).
    """

    source: Path
    output: str
    sha256: str | None
    density_file: Path | None = None
    density_sha256: str | None = None


@dataclass(frozen=True)
class BatchPlan:
    """Shapes to sample and shapes the manifest already holds.

    Attributes
    ----------
    todo : tuple of ShapeTask
    skipped : tuple of dict
        Manifest records of the shapes skipped (status ``done``, or ``failed`` when failed
        shapes are not retried).
    ignored : tuple of Path
        Files the inputs named or held that are neither meshes nor point clouds (by their
        extension), left out of the batch.
    """

    todo: tuple[ShapeTask, ...]
    skipped: tuple[dict, ...]
    ignored: tuple[Path, ...] = ()

    @property
    def total(self) -> int:
        """Number of shapes in the batch."""
        return len(self.todo) + len(self.skipped)

    @property
    def skipped_failed(self) -> int:
        """Skipped shapes that had failed in an earlier run."""
        return sum(record["status"] == "failed" for record in self.skipped)


def _pattern_base(pattern: str) -> Path:
    parts = Path(pattern).parts
    fixed = []
    for part in parts[:-1]:
        if glob.has_magic(part):
            break
        fixed.append(part)
    return Path(*fixed) if fixed else Path(".")


@dataclass(frozen=True)
class BatchInputs:
    """The files a batch's inputs name: the shapes, and the files that are none.

    Attributes
    ----------
    shapes : tuple of (Path, str)
        Absolute path of each mesh or point cloud and its output path relative to the
        output folder.
    ignored : tuple of Path
        Absolute paths of the other files found (``notes.txt``, an OBJ's ``.mtl`` and
        textures), by extension.
    """

    shapes: tuple[tuple[Path, str], ...]
    ignored: tuple[Path, ...]


def _surface_suffixes() -> tuple[str, ...]:
    from ..exchange.meshes import MESH_READERS

    return tuple(MESH_READERS)


def _walk(folder: Path) -> list[Path]:
    # the files below a folder, visible ones only (no .git, no temporary files), following
    # linked folders once each
    found, seen = [], set()
    for root, folders, files in os.walk(folder, followlinks=True):
        real = os.path.realpath(root)
        if real in seen:
            folders[:] = []
            continue
        seen.add(real)
        folders[:] = sorted(name for name in folders if not name.startswith("."))
        found += [Path(root) / name for name in sorted(files) if not name.startswith(".")]
    return found


def _named(entry: str | os.PathLike) -> tuple[list[Path], Path]:
    # the files one input names and the folder its outputs are relative to: a folder's files
    # (all depths) relative to it, a file relative to its folder, a glob's matches (folders
    # among them searched) relative to its fixed leading folders
    text = os.fspath(entry)
    path = Path(os.path.abspath(text))  # symbolic links kept, so that folders stay as named
    if path.is_dir():
        return _walk(path), path
    if path.is_file():
        return [path], path.parent
    if not glob.has_magic(text):
        raise ValueError(f"no such file or folder: {text}")
    files: list[Path] = []
    for name in sorted(glob.glob(text, recursive=True)):
        match = Path(os.path.abspath(name))
        files += _walk(match) if match.is_dir() else [match] if match.is_file() else []
    if not files:
        raise ValueError(f"no file matches {text!r}")
    return files, Path(os.path.abspath(_pattern_base(text)))


def find_inputs(
    inputs: str | os.PathLike | Sequence[str | os.PathLike], out_dir: str | os.PathLike, format: str = "npz"
) -> BatchInputs:
    """The meshes and point clouds that files, folders and glob patterns name, and each one's output.

    Parameters
    ----------
    inputs : str, path-like, or a sequence of them
        Files, folders (searched at every depth; hidden files and folders left out) and glob
        patterns (``**`` matches any number of folders: ``meshes/**/*.obj``; a folder that a
        pattern matches is searched too). Files whose extension is no mesh or point-cloud
        format (:data:`surfwbn.exchange.MESH_READERS`) are left out, in ``ignored``.
    out_dir : str or path-like
        The output folder; files inside it are not inputs.
    format : {"npz", "ply"}
        Output extension.

    Returns
    -------
    BatchInputs
        The shapes in the order of the inputs, each file once. A shape's output is its path
        relative to the folder all inputs share, with the extension replaced: that of a
        folder is the folder itself, that of a file its folder, that of a pattern its fixed
        leading folders (``meshes`` for ``meshes/**/*.obj``). So ``batch meshes``, ``batch
        'meshes/**/*'`` and a shell's ``batch meshes/*`` give the same outputs, and files of
        the same name in different folders (``*/model.obj``) stay apart.

    Raises
    ------
    ValueError
        An input that is no file or folder and matches nothing, no mesh or point cloud among
        them all, or two inputs that would be written to the same output.
    """
    entries = [inputs] if isinstance(inputs, (str, os.PathLike)) else list(inputs)
    if not entries:
        raise ValueError("no input given: name mesh files, folders or glob patterns")
    out_dir = Path(os.path.abspath(out_dir))
    suffixes = _surface_suffixes()
    named = [_named(entry) for entry in entries]
    base = Path(os.path.commonpath([folder for _, folder in named]))
    files, ignored, listed = [], [], set()
    for paths, _ in named:
        for path in paths:
            if path in listed or path.is_relative_to(out_dir):
                continue
            listed.add(path)
            (files if path.suffix.lower() in suffixes else ignored).append(path)
    if not files:
        shown = ", ".join(repr(os.fspath(entry)) for entry in entries)
        others = f" ({len(ignored)} other file{'s' if len(ignored) > 1 else ''})" if ignored else ""
        raise ValueError(f"no mesh or point cloud in {shown}{others}")
    shapes: list[tuple[Path, str]] = []
    seen: dict[str, Path] = {}
    for path in files:
        output = path.relative_to(base).with_suffix(f".{format}").as_posix()
        if output in seen:
            raise ValueError(f"{seen[output]} and {path} would both be written to {output}")
        seen[output] = path
        shapes.append((path, output))
    return BatchInputs(tuple(shapes), tuple(ignored))


def find_shapes(
    inputs: str | os.PathLike | Sequence[str | os.PathLike], out_dir: str | os.PathLike, format: str = "npz"
) -> list[tuple[Path, str]]:
    """The meshes and point clouds that files, folders and glob patterns name, and each one's output.

    :func:`find_inputs` without the files left out.

    Returns
    -------
    list of (Path, str)
        Absolute input path and output path relative to ``out_dir``.
    """
    return list(find_inputs(inputs, out_dir, format).shapes)


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 digest of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_manifest(path: str | os.PathLike) -> dict[str, dict]:
    """The records of a manifest, the last one per output; {} when the file does not exist.

    A torn last line (a run killed while writing it) is dropped.

    Raises
    ------
    ValueError
        If a line other than the last is not a JSON record with an ``output``.
    """
    path = Path(path)
    if not path.exists():
        return {}
    lines = path.read_text(encoding="utf-8").splitlines()
    records: dict[str, dict] = {}
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
            output = record["output"]
        except (json.JSONDecodeError, KeyError, TypeError):
            if number == len(lines):
                log.warning("%s: dropping torn last line %d", path, number)
                continue
            raise ValueError(f"{path}: line {number} is not a manifest record") from None
        records[output] = record
    return records


def write_manifest(path: str | os.PathLike, records: Iterable[Mapping]) -> None:
    """Replace a manifest atomically with ``records``, one JSON line each."""
    path = Path(path)
    with atomic_write(path) as handle:
        for record in records:
            handle.write((json.dumps(record, sort_keys=True) + "\n").encode("utf-8"))


def open_manifest(out_dir: str | os.PathLike) -> dict[str, dict]:
    """Read the manifest of an output folder and rewrite it compacted (one line per shape)."""
    manifest = Path(out_dir) / MANIFEST_NAME
    records = read_manifest(manifest)
    if manifest.exists():
        write_manifest(manifest, records.values())
    return records


def check_settings(
    records: Mapping[str, Mapping], settings: BatchSettings, manifest: str | os.PathLike
) -> None:
    """Refuse to resume a batch with settings other than those its manifest was written with.

    Raises
    ------
    ValueError
        Naming the first setting that differs, its earlier and its requested value.
    """
    current = json.loads(json.dumps(settings.as_dict()))
    for record in records.values():
        earlier = record.get("settings", {})
        for key in sorted(set(current) | set(earlier)):
            if earlier.get(key) != current.get(key):
                raise ValueError(
                    f"{manifest} was written with {key}={earlier.get(key)!r}, this run asks for "
                    f"{key}={current.get(key)!r}: use the same settings or another output folder"
                )


def plan_batch(
    shapes: Sequence[tuple[Path, str]],
    out_dir: str | os.PathLike,
    records: Mapping[str, Mapping],
    *,
    retry_failed: bool = False,
    settings: BatchSettings | None = None,
) -> BatchPlan:
    """Split the shapes into those to sample and those the manifest already holds.

    A shape is skipped when its record has the input's current SHA-256, the current SHA-256
    of its density file (``density_sha256``: both None without one, or while it is
    missing), and either status ``done`` with the output file of the size and SHA-256 the
    record gives (:func:`output_matches`: a truncated or altered output is sampled again),
    or status ``failed`` (unless ``retry_failed``).
    The records' settings are assumed checked (:func:`check_settings`).

    Parameters
    ----------
    shapes : sequence of (Path, str)
        From :func:`find_shapes`.
    out_dir : str or path-like
    records : mapping
        From :func:`read_manifest`.
    retry_failed : bool
        Sample the shapes that failed before again.
    settings : BatchSettings, optional
        Where each shape's density file is (:meth:`BatchSettings.density_file`); none when
        omitted.

    Returns
    -------
    BatchPlan
    """
    out_dir = Path(out_dir)
    todo: list[ShapeTask] = []
    skipped: list[dict] = []
    for source, output in shapes:
        digest = _digest_or_none(source)
        density_file = settings.density_file(source) if settings is not None else None
        density_digest = _digest_or_none(density_file) if density_file is not None else None
        record = records.get(output)
        if (
            record is not None
            and digest is not None
            and record.get("sha256") == digest
            and record.get("density_sha256") == density_digest
        ):
            if record.get("status") == "done" and output_matches(out_dir / output, record):
                skipped.append(dict(record))
                continue
            if record.get("status") == "failed" and not retry_failed:
                skipped.append(dict(record))
                continue
        todo.append(ShapeTask(source, output, digest, density_file, density_digest))
    return BatchPlan(todo=tuple(todo), skipped=tuple(skipped))


def _digest_or_none(path: str | os.PathLike) -> str | None:
    # the SHA-256 of a file, or None when it cannot be read (the worker reports why)
    try:
        return file_sha256(path)
    except OSError:
        return None


def output_matches(path: str | os.PathLike, record: Mapping) -> bool:
    """Whether ``path`` is the output ``record`` describes: its ``output_bytes`` and ``output_sha256``.

    A record without them (or an unreadable file) does not match, so the shape is sampled again.
    """
    size, digest = record.get("output_bytes"), record.get("output_sha256")
    if size is None or digest is None:
        return False
    try:
        return os.stat(path).st_size == size and file_sha256(path) == digest
    except OSError:
        return False


def shape_record(
    task: ShapeTask, samples: ShapeSamples, settings: BatchSettings, output_file: Path | None = None
) -> dict:
    """The manifest line of one shape: what was sampled, how, by whom and how well.

    ``output_file`` is the written output, whose size and SHA-256 the record keeps
    (``output_bytes``, ``output_sha256``; None for a failed shape) so that a rerun can tell a
    complete output from a damaged one.
    """
    written = output_file is not None and samples.error is None
    return {
        "output_bytes": os.stat(output_file).st_size if written else None,
        "output_sha256": file_sha256(output_file) if written else None,
        "input": str(task.source),
        "sha256": task.sha256,
        "density_file": None if task.density_file is None else str(task.density_file),
        "density_sha256": task.density_sha256,
        "output": task.output,
        "status": "failed" if samples.error is not None else "done",
        "error": samples.error,
        "settings": settings.as_dict(),
        "seconds": round(samples.seconds, 4),
        "cpu_seconds": round(samples.cpu_seconds, 4),
        "finished": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "points": 0 if samples.points is None else len(samples.points),
        "quality": samples.quality or None,
        "normalization": samples.normalization,
        "worker": samples.worker,
    }
