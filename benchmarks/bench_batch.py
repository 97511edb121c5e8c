"""Batch throughput: shapes per minute on a local Dask cluster of 1 and of 2 workers.

    python benchmarks/bench_batch.py [--n 1024] [--shapes 24] [--workers 1,2] [--repeats 1]
                                     [--meshes DIR] [--out FILE]

The set: ``--shapes`` small seeded primitives (spheres, boxes, cylinders, capsules, tori of
random sizes and orientations, a few hundred to a thousand faces each), plus the meshes of
``--meshes`` if given (e.g. the shared spot, fandisk, suzanne, cow and bunny). Each worker
count runs the whole batch into a fresh folder through the library (find_shapes,
plan_batch, dask_client, run_batch); with ``--repeats`` the order alternates. Reported: the
cluster's start-up, the sampling time (first submission to last result) and shapes per
minute over each, the mean wall and CPU time of one shape on its worker, and the
concurrency (the shapes' wall times summed over the sampling time: how many ran at once);
the 1-minute load average before each run says how busy the machine was. Writes
``benchmarks/results/bench_batch.json`` and ``.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import _common
import numpy as np


def make_primitives(folder: Path, count: int, seed: int = 0) -> list[Path]:
    """``count`` small seeded primitive meshes written as OBJ files into ``folder``."""
    import trimesh
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    makers = [
        lambda s: trimesh.creation.icosphere(subdivisions=3, radius=s),
        lambda s: trimesh.creation.box(extents=s * rng.uniform(0.5, 2.0, 3)),
        lambda s: trimesh.creation.cylinder(radius=0.5 * s, height=2 * s, sections=32),
        lambda s: trimesh.creation.capsule(height=s, radius=0.4 * s, count=(16, 16)),
        lambda s: trimesh.creation.torus(major_radius=s, minor_radius=0.3 * s),
    ]
    paths = []
    for k in range(count):
        mesh = makers[k % len(makers)](float(rng.uniform(0.5, 3.0)))
        transform = np.eye(4)
        transform[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        mesh.apply_transform(transform)
        path = folder / f"primitive_{k:03d}.obj"
        mesh.export(path)
        paths.append(path)
    return paths


def run_once(pattern: str, out_dir: Path, n: int, workers: int) -> dict:
    from surfwbn.batch import BatchSettings, dask_client, find_shapes, output_folder, plan_batch, run_batch
    from surfwbn.exchange import load_samples

    settings = BatchSettings(n=n)
    load = os.getloadavg()[0]
    with output_folder(out_dir):
        plan = plan_batch(find_shapes(pattern, out_dir), out_dir, {})
        start = time.perf_counter()
        with dask_client(workers=workers) as client:
            cluster_seconds = time.perf_counter() - start
            records: list[dict] = []
            summary = run_batch(client, plan, out_dir, settings, callback=records.append)
        wall = time.perf_counter() - start
    counts = {len(load_samples(path).points) for path in out_dir.glob("*.npz")}
    if summary.failed or counts != {n}:
        raise RuntimeError(f"batch with {workers} workers: {summary.failed} failed, counts {counts}")
    return {
        "workers": workers,
        "shapes": summary.done,
        "n": n,
        "load_average_before": load,
        "cluster_seconds": cluster_seconds,
        "sampling_seconds": summary.seconds,
        "wall_seconds": wall,
        "shapes_per_minute_sampling": summary.shapes_per_minute,
        "shapes_per_minute_wall": 60.0 * summary.done / wall,
        "mean_task_seconds": float(np.mean([r["seconds"] for r in records])),
        "mean_task_cpu_seconds": float(np.mean([r["cpu_seconds"] for r in records])),
        "concurrency": float(np.sum([r["seconds"] for r in records]) / summary.seconds),
        "tasks": [
            {"output": Path(r["output"]).name, **{k: r[k] for k in ("seconds", "cpu_seconds", "worker")}}
            for r in records
        ],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1024, help="samples per shape (default 1024)")
    parser.add_argument("--shapes", type=int, default=24, help="primitive meshes (default 24)")
    parser.add_argument("--workers", default="1,2", help="worker counts to compare (default 1,2)")
    parser.add_argument("--repeats", type=int, default=1, help="runs per worker count, order alternating")
    parser.add_argument("--meshes", type=Path, help="also the meshes of this folder, e.g. the shared meshes")
    parser.add_argument("--out", type=Path, default=_common.RESULTS / "bench_batch.json")
    args = parser.parse_args(argv)
    info = _common.machine()
    worker_counts = [int(w) for w in args.workers.split(",")]

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        inputs = Path(tmp) / "meshes"
        inputs.mkdir()
        make_primitives(inputs, args.shapes)
        extra = sorted(args.meshes.glob("*.obj")) if args.meshes is not None else []
        for path in extra:
            (inputs / path.name).symlink_to(path)
        for repeat in range(args.repeats):
            for workers in worker_counts if repeat % 2 == 0 else worker_counts[::-1]:
                out_dir = Path(tmp) / f"out_{workers}_{repeat}"
                row = run_once(str(inputs / "*.obj"), out_dir, args.n, workers)
                rows.append(row)
                print(f"{workers} worker(s): {row['sampling_seconds']:.1f} s", file=sys.stderr)

    columns = ["workers", "shapes", "n", "load avg", "cluster start (s)", "sampling (s)"]
    columns += ["task (s)", "task CPU (s)", "concurrency", "shapes/min", "shapes/min incl. start"]
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        lines.append(
            f"| {row['workers']} | {row['shapes']} | {row['n']} | {row['load_average_before']:.1f} | "
            f"{row['cluster_seconds']:.1f} | {row['sampling_seconds']:.1f} | "
            f"{row['mean_task_seconds']:.2f} | {row['mean_task_cpu_seconds']:.2f} | "
            f"{row['concurrency']:.2f} | "
            f"{row['shapes_per_minute_sampling']:.1f} | {row['shapes_per_minute_wall']:.1f} |"
        )
    rate = {
        w: float(np.mean([r["shapes_per_minute_sampling"] for r in rows if r["workers"] == w]))
        for w in worker_counts
    }
    if len(worker_counts) > 1:
        first, last = worker_counts[0], worker_counts[-1]
        means = ", ".join(f"{w} worker(s) {r:.1f}" for w, r in rate.items())
        speedup = rate[last] / rate[first]
        lines += ["", f"Mean shapes/min while sampling: {means}; {last} against {first}: {speedup:.2f}×."]
    table = "\n".join(lines)
    print(table)
    meta = {"cpu_count": os.cpu_count(), "extra_meshes": [p.name for p in extra]}
    data = {"meta": meta, "rows": rows, "mean_shapes_per_minute": rate}
    _common.write_results(args.out, "Batch throughput on a local Dask cluster", data, table, info)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
