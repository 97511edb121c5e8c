"""Speed, memory and quality of the core sampler next to Open3D's Poisson-disk sampler.

Runs each case in a fresh process (so that peak memory is that case's own), on the unit
square (n = 1024) and the Stanford bunny (n = 1k, 5k, 20k), prints a table and writes
JSON. Quality: nearest-neighbour distance over the hexagonal spacing (delta_min, its 1st
percentile, delta_avg) and the coefficient of variation of the area each sample captures
(nearest-sample assignment of a dense exact-area refinement).

    python benchmarks/bench_core.py [--meshes DIR] [--sizes 1000,5000,20000] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT_MESHES = HERE.parents[1] / "shared" / "data" / "meshes"


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _quality(points: np.ndarray, surface, planar: bool) -> dict:
    from surfwbn.analysis import bond_orientational_order, capacity_stats, interior_mask_square, spacing_stats
    from surfwbn.surface import refine

    if planar:
        mask = interior_mask_square(points)
        stats = spacing_stats(points, 1.0, mask=mask)
        extra = {"q6": bond_orientational_order(points, mask=mask)}
    else:
        stats = spacing_stats(points, surface.area)
        extra = {}
    pieces = refine(surface, np.sqrt(surface.area / (150 * len(points))))
    capacity = capacity_stats(points, pieces.centroids, pieces.areas)
    return {
        "delta_min": stats.delta_min,
        "delta_p01": stats.p01,
        "delta_avg": stats.delta_avg,
        "capacity_cv": capacity.cv,
        **extra,
    }


def _run_case(case: dict) -> dict:
    """One timing in this (fresh) process: surfwbn or open3d on one input."""
    import surfwbn
    from surfwbn.io import load_surface
    from surfwbn.surface import unit_square

    planar = case["mesh"] is None
    surface = unit_square() if planar else load_surface(case["mesh"])
    if case["method"] == "open3d":
        import open3d  # noqa: F401  (its import is not part of its memory use)
    baseline = _peak_rss_mb()
    if case["method"] == "surfwbn":
        start = time.perf_counter()
        result = surfwbn.sample(surface, case["n"], seed=0)
        seconds = time.perf_counter() - start
        points, iterations = result.points, result.iterations
    else:
        import open3d as o3d

        o3d.utility.random.seed(0)
        mesh = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(surface.vertices), o3d.utility.Vector3iVector(surface.faces)
        )
        start = time.perf_counter()
        cloud = mesh.sample_points_poisson_disk(case["n"])
        seconds = time.perf_counter() - start
        points, iterations = np.asarray(cloud.points), None
    peak = _peak_rss_mb() - baseline
    return {
        **case,
        "mesh": "unit square" if planar else Path(case["mesh"]).stem,
        "achieved_n": int(len(points)),
        "seconds": seconds,
        "peak_memory_mb": peak,
        "iterations": iterations,
        **_quality(points, surface, planar),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=Path, default=DEFAULT_MESHES, help="folder with stanford-bunny.obj")
    parser.add_argument("--sizes", default="1000,5000,20000", help="bunny sample counts")
    parser.add_argument("--out", type=Path, default=HERE / "results" / "core.json")
    args = parser.parse_args(argv)

    cases = [{"method": m, "mesh": None, "n": 1024} for m in ("surfwbn", "open3d")]
    bunny = args.meshes / "stanford-bunny.obj"
    if bunny.is_file():
        for n in (int(v) for v in args.sizes.split(",")):
            cases += [{"method": m, "mesh": str(bunny), "n": n} for m in ("surfwbn", "open3d")]
    else:
        print(f"bunny not found in {args.meshes}; square only", file=sys.stderr)

    context = multiprocessing.get_context("spawn")
    rows = []
    for case in cases:
        with context.Pool(1) as pool:
            rows.append(pool.apply(_run_case, (case,)))
        print(
            f"  done: {case['method']} {Path(case['mesh']).stem if case['mesh'] else 'square'} n={case['n']}",
            file=sys.stderr,
        )

    header = (
        f"{'input':<16}{'n':>7} {'method':<9}{'time s':>8}{'x o3d':>7}{'MB':>7}{'iter':>6}"
        f"{'d_min':>7}{'d_p01':>7}{'d_avg':>7}{'cap cv':>8}"
    )
    print(header)
    print("-" * len(header))
    by_key = {(r["mesh"], r["n"], r["method"]): r for r in rows}
    for row in rows:
        peer = by_key.get((row["mesh"], row["n"], "open3d"))
        row["time_ratio_to_open3d"] = row["seconds"] / peer["seconds"] if peer else None
        ratio = f"{row['time_ratio_to_open3d']:.1f}" if peer and row["method"] != "open3d" else ""
        print(
            f"{row['mesh']:<16}{row['n']:>7} {row['method']:<9}{row['seconds']:>8.2f}{ratio:>7}"
            f"{row['peak_memory_mb']:>7.0f}{row['iterations'] or '':>6}{row['delta_min']:>7.3f}"
            f"{row['delta_p01']:>7.3f}{row['delta_avg']:>7.3f}{row['capacity_cv']:>8.3f}"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    machine = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": multiprocessing.cpu_count(),
    }
    args.out.write_text(json.dumps({"machine": machine, "rows": rows}, indent=2))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
