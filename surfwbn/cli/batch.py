"""``surfwbn batch meshes/ -n N -o OUT_DIR``: sample many meshes on a Dask cluster."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from ._common import add_count_option, add_metric_option, add_sampler_options, config_from_args

__all__ = ["add_parser", "run"]

# failures listed one per line on stderr at the end; the rest are in the manifest
_FAILURES_SHOWN = 10
# files left out (not meshes nor point clouds) named on their one line
_IGNORED_SHOWN = 3


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``batch`` on the subcommand table ``commands``."""
    from ..batch import BATCH_CONFIG

    batch = commands.add_parser(
        "batch",
        help="sample every mesh of folders, files or patterns, on a Dask cluster, resumably",
        description="Put exactly N blue-noise samples on every mesh and point cloud of the folders "
        "(searched at every depth), files and glob patterns given, one Dask task per shape, on a "
        "local cluster or an existing one; other files (notes.txt, textures) are left out, named on "
        "one line. Writes one output per shape, at its path relative to the folder the inputs "
        "share, and OUT_DIR/manifest.jsonl; a rerun skips the shapes done before whose files (and "
        "density files) are unchanged.",
    )
    batch.add_argument(
        "inputs",
        nargs="+",
        metavar="INPUT",
        help="mesh or point-cloud files, folders, or glob patterns, quoted: 'meshes/**/*.obj'",
    )
    add_count_option(batch, "samples per mesh, or per class: 2000,2000")
    batch.add_argument(
        "-o", "--output", type=Path, required=True, metavar="OUT_DIR", help="output folder, created if needed"
    )
    batch.add_argument("--format", choices=("npz", "ply"), default="npz", help="output format (default npz)")
    batch.add_argument(
        "--normalize",
        choices=("none", "unit-sphere"),
        default="none",
        help="unit-sphere: area centroid to the origin, farthest vertex at distance 1 (default none)",
    )
    batch.add_argument(
        "--density",
        metavar="RULE",
        help="target density of every mesh: a vertex property each PLY mesh has (names separated by "
        "commas: one per class), or a .npy file per mesh, one value per vertex, with {stem} for the "
        "mesh's name: 'densities/{stem}.npy'",
    )
    batch.add_argument(
        "--workers", type=int, help="local cluster: worker processes, one thread each (default: CPU count)"
    )
    batch.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://host:8786")
    batch.add_argument(
        "--connect-timeout",
        type=float,
        default=10.0,
        help="seconds to wait for the scheduler and a worker (default 10)",
    )
    add_sampler_options(batch, base=BATCH_CONFIG)
    add_metric_option(batch)
    batch.add_argument(
        "--retry-failed", action="store_true", help="sample again the meshes that failed before"
    )


@contextmanager
def _terminate_as_interrupt():
    """Turn SIGTERM into KeyboardInterrupt, so that a terminated batch shuts its cluster down."""

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


# a straight sequence of option checks, each a branch of its own, before one batch run
def run(args: argparse.Namespace) -> int:  # noqa: C901
    """Run ``surfwbn batch``; returns 0, or 1 when some meshes failed."""
    from tqdm import tqdm

    from ..batch import BATCH_CONFIG, BatchSettings, sample_batch

    start = time.perf_counter()
    settings = BatchSettings(
        n=args.count[0] if len(args.count) == 1 else tuple(args.count),
        format=args.format,
        normalize=args.normalize,
        seed=args.seed,
        config=config_from_args(args, base=BATCH_CONFIG),
        density=args.density,
    )
    if args.scheduler is not None and args.workers is not None:
        raise ValueError("--workers sets up a local cluster; it cannot be combined with --scheduler")
    if args.workers is not None and args.workers <= 0:
        raise ValueError(f"--workers must be a positive integer, got {args.workers}")
    if args.connect_timeout <= 0:
        raise ValueError(f"--connect-timeout must be positive, got {args.connect_timeout:g}")

    bars: list = []
    failures: list[dict] = []
    counts = {"done": 0, "failed": 0, "skipped": 0}

    def started(plan) -> None:
        counts["skipped"] = len(plan.skipped)
        if plan.ignored and not args.quiet:
            print(_ignored_line(plan.ignored), file=sys.stderr)
        if plan.todo and not args.quiet:
            bars.append(
                tqdm(total=plan.total, initial=len(plan.skipped), desc="batch", unit="shape", file=sys.stderr)
            )

    def report(record: dict) -> None:
        counts[record["status"]] += 1
        if record["status"] == "failed":
            failures.append(record)
        for bar in bars:
            bar.update(1)
            bar.set_postfix(done=counts["done"], failed=counts["failed"], skipped=counts["skipped"])

    try:
        with _terminate_as_interrupt():
            summary = sample_batch(
                args.inputs,
                args.output,
                settings,
                workers=args.workers,
                scheduler=args.scheduler,
                timeout=args.connect_timeout,
                retry_failed=args.retry_failed,
                on_plan=started,
                callback=report,
            )
    finally:
        for bar in bars:
            bar.close()

    manifest = args.output / "manifest.jsonl"
    if not args.quiet:
        for record in failures[:_FAILURES_SHOWN]:
            error = record["error"]
            named = error if record["input"] in error else f"{record['input']}: {error}"
            print(f"failed: {named}", file=sys.stderr)
        if len(failures) > _FAILURES_SHOWN:
            print(f"... and {len(failures) - _FAILURES_SHOWN} more failed (see {manifest})", file=sys.stderr)
        earlier = (
            f" ({summary.skipped_failed} had failed before; --retry-failed)" if summary.skipped_failed else ""
        )
        rate = (
            f" ({summary.cluster_seconds:.1f} s to start the cluster, "
            f"{summary.shapes_per_minute:.1f} shapes/min while sampling)"
            if summary.done + summary.failed
            else ""
        )
        print(
            f"{summary.total} shapes: {summary.done} done, {summary.skipped} skipped{earlier}, "
            f"{summary.failed} failed in {time.perf_counter() - start:.1f} s{rate} -> {manifest}"
        )
    return 1 if summary.failed or summary.skipped_failed else 0


def _ignored_line(ignored) -> str:
    # one line naming the files left out: the first few, relative to here where below it
    def shown(path: Path) -> str:
        relative = os.path.relpath(path)
        return path.as_posix() if relative.startswith("..") else Path(relative).as_posix()

    names = ", ".join(shown(path) for path in ignored[:_IGNORED_SHOWN])
    more = f" and {len(ignored) - _IGNORED_SHOWN} more" if len(ignored) > _IGNORED_SHOWN else ""
    what = (
        "file that is not a mesh or point cloud"
        if len(ignored) == 1
        else "files that are not meshes or point clouds"
    )
    return f"surfwbn batch: left out {len(ignored)} {what}: {names}{more}"
