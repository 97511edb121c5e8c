"""Multi-class sampling: the paper's Table II setting, its Fig. 11 on the bunny, and the
conflicts ratio of Fig. 9 against eps.

    python benchmarks/bench_classes.py [--meshes DIR] [--out FILE]

Table II: 512 samples per class, sampling ratio 1/16, 2 classes (and their union),
3 classes (every subset), 7 classes (and their union); the paper's GPU figures beside.
Each case runs in a fresh process so that its peak memory is its own. Writes
``benchmarks/results/bench_classes.json`` and ``.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import multiprocessing
import resource
import sys
import time
from pathlib import Path

import _common
import numpy as np

PAPER_TABLE_II = {2: (14.670, 128.11), 3: (37.553, 288.11), 7: (212.133, 448.31)}


def _stats(points, area, planar):
    from surfwbn.analysis import interior_mask_square, spacing_stats

    mask = interior_mask_square(points) if planar else None
    stats = spacing_stats(points, area, mask=mask)
    return {"delta_min": stats.delta_min, "delta_avg": stats.delta_avg}


def _run(case: dict) -> dict:
    import surfwbn
    from surfwbn.exchange import load_surface

    planar = case["mesh"] is None
    surface = surfwbn.unit_square() if planar else load_surface(case["mesh"])
    from surfwbn.sampler import (
        SamplerConfig,
        finish_run,
        initial_state,
        prepare,
        result_from_state,
        step,
    )
    from surfwbn.transport.classes import class_spec

    config = SamplerConfig(
        quad_ratio=case.get("quad_ratio", 1 / 8), **({"eps": case["eps"]} if "eps" in case else {})
    )
    baseline = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    start = time.perf_counter()
    # the loop of surfwbn.sample, driven here to keep the final state for the plans
    problem = prepare(surface, class_spec(case["counts"], combos=case["combos"]), config)
    state = initial_state(problem, 0)
    while state.iteration < config.iteration_cap(len(case["counts"])) and not state.converged:
        state = step(problem, state)
    state, separated = finish_run(problem, state)
    result = result_from_state(problem, state, seed=0, separated=separated)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - baseline
    row = {
        **case,
        "mesh": "unit square" if planar else Path(case["mesh"]).stem,
        "seconds": seconds,
        "peak_memory_mb": peak,
        "iterations": result.iterations,
    }
    row["classes"] = [
        _stats(result.points[result.classes == c], surface.area, planar) for c in range(len(case["counts"]))
    ]
    row["union"] = _stats(result.points, surface.area, planar)
    if case.get("conflicts"):
        from surfwbn.analysis import conflicts_ratio, plan_conflicts_ratio
        from surfwbn.transport.quadrature import square_grid_quadrature

        dense = square_grid_quadrature(250**2)
        row["conflicts_ratio"] = conflicts_ratio(result.points, result.classes, dense.points, dense.masses)
        row["plan_conflicts_ratio"] = plan_conflicts_ratio(problem, state)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=Path, default=_common.shared_meshes_dir())
    parser.add_argument("--out", type=Path, default=_common.RESULTS / "bench_classes.json")
    args = parser.parse_args(argv)
    info = _common.machine()
    table_ii = [
        {
            "group": "table2",
            "mesh": None,
            "counts": [512] * k,
            "combos": "all" if k == 3 else "union",
            "quad_ratio": 1 / 16,
        }
        for k in (2, 3, 7)
    ]
    conflicts = [
        {
            "group": "conflicts",
            "mesh": None,
            "counts": [500, 500],
            "combos": "union",
            "eps": eps,
            "conflicts": True,
        }
        for eps in (0.05, 0.1, 0.15, 0.25, 0.4, 0.6, 1.0)
    ]
    bunny = _common.find_mesh(args.meshes, "stanford-bunny.obj")
    figure_11 = []
    if bunny is not None:
        figure_11 = [
            {"group": "fig11", "mesh": str(bunny), "counts": counts, "combos": "union"}
            for counts in ([2000, 2000], [2000], [4000])
        ]
    context = multiprocessing.get_context("spawn")
    rows = []
    for case in table_ii + conflicts + figure_11:
        with context.Pool(1) as pool:
            rows.append(pool.apply(_run, (case,)))
        print(
            f"  done: {case['group']} {case['counts'][:3]}{'...' if len(case['counts']) > 3 else ''}",
            file=sys.stderr,
        )

    lines = [
        "Table II (512 per class, sampling ratio 1/16):",
        "",
        "| classes | time (s) | paper GPU (s) | peak MB | paper MB | iterations "
        "| mean class δ_avg | union δ_avg |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        if row["group"] == "table2":
            k = len(row["counts"])
            paper_s, paper_mb = PAPER_TABLE_II[k]
            class_avg = np.mean([c["delta_avg"] for c in row["classes"]])
            lines.append(
                f"| {k} | {row['seconds']:.2f} | {paper_s:.2f} | {row['peak_memory_mb']:.0f} "
                f"| {paper_mb:.0f} | {row['iterations']} | {class_avg:.3f} "
                f"| {row['union']['delta_avg']:.3f} |"
            )
    lines += [
        "",
        "Conflicts ratio R, two classes of 500 on the square:",
        "",
        "| ε | R (plan barycentres) | R (Voronoi centroids) | union δ_avg |",
        "|---|---|---|---|",
    ]
    for row in rows:
        if row["group"] == "conflicts":
            lines.append(
                f"| {row['eps']} | {row['plan_conflicts_ratio']:.3f} | {row['conflicts_ratio']:.3f} "
                f"| {row['union']['delta_avg']:.3f} |"
            )
    if figure_11:
        lines += ["", "Bunny (Fig. 11), δ_min / δ_avg:", "", "| counts | classes | union | time (s) |"]
        lines.append("|---|---|---|---|")
        for row in rows:
            if row["group"] == "fig11":
                parts = ", ".join(f"{s['delta_min']:.3f} / {s['delta_avg']:.3f}" for s in row["classes"])
                union = row["union"]
                lines.append(
                    f"| {row['counts']} | {parts} | {union['delta_min']:.3f} / {union['delta_avg']:.3f} "
                    f"| {row['seconds']:.1f} |"
                )
    table = "\n".join(lines)
    print(table)
    title = "Several classes: Table II, the conflicts ratio, the bunny's Fig. 11"
    _common.write_results(args.out, title, {"rows": rows}, table, info)
    return 0


if __name__ == "__main__":
    sys.exit(main())
