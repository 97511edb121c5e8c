"""Speed of ``surfwbn analyze`` on the bunny, and the 2D statistics of reference point sets.

Part 1 times the analysis of surfwbn samples on the Stanford bunny (n = 5k and 20k by
default): preparing the domain (refinement, projector, boundary, DDA reference), then one
point set (spacing, Q6, capacity, coverage, distance to the surface, DDA). The sampling
itself is not timed.

Part 2 measures, on the unit square with n = 1024 and several seeds each, surfwbn's
samples against uniform random points, a jittered grid, dart throwing at relative radius
0.75 and a hexagonal lattice (26 x 30 = 780 points): delta_min, delta_avg, Q6 (PSA's
orientational order on the torus), nu_eff and Omega (PSA's definitions).

Times are wall clock and, because the machine may be shared, the process's CPU time too.

    python benchmarks/bench_analysis.py [--meshes DIR] [--sizes 5000,20000] [--seeds 3] [--out FILE]

Writes ``benchmarks/results/bench_analysis.json`` and ``.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import _common
import numpy as np


def _time_bunny(mesh: Path, n: int) -> dict:
    import surfwbn
    from surfwbn.analysis import analyze_points, make_domain
    from surfwbn.exchange import load_surface

    surface = load_surface(mesh)
    points = surfwbn.sample(surface, n, seed=0).points
    start, cpu = time.perf_counter(), time.process_time()
    domain = make_domain(surface, n)
    prepared = time.perf_counter()
    result = analyze_points(points, domain)
    done, cpu = time.perf_counter(), time.process_time() - cpu
    summary = result.summary()
    return {
        "mesh": mesh.name,
        "n": n,
        "domain_s": prepared - start,
        "analysis_s": done - prepared,
        "total_s": done - start,
        "cpu_s": cpu,
        **{key: summary[key] for key in ("delta_min", "delta_avg", "q6", "capacity_cv", "coverage_radius")},
        "dda_low": summary.get("dda_low_frequency_power"),
        "dda_peak": summary.get("dda_peak_power"),
        "dda_peak_frequency": summary.get("dda_peak_frequency"),
    }


def _plane_row(name: str, sets: list[np.ndarray]) -> dict:
    from surfwbn.analysis import interior_mask_square, orientational_order, plane_spectrum, spacing_stats

    values = []
    for points in sets:
        n = len(points)
        # the periodic sets are measured on the torus; surfwbn's (made for the square) as in
        # the other benchmarks, away from the border
        mask = interior_mask_square(points) if name == "surfwbn" else None
        stats = spacing_stats(points, 1.0, mask=mask)
        spectrum = plane_spectrum(points, image_frequency=0.5)
        values.append(
            [
                stats.delta_min,
                stats.delta_avg,
                orientational_order(points, periodic=True),
                spectrum.effective_nyquist,
                spectrum.oscillation,
            ]
        )
    mean = np.mean(values, axis=0)
    return {
        "set": name,
        "n": n,
        "seeds": len(sets),
        "delta_min": mean[0],
        "delta_avg": mean[1],
        "q6": mean[2],
        "nu_eff": mean[3],
        "omega": mean[4],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=Path, default=_common.shared_meshes_dir())
    parser.add_argument("--sizes", default="5000,20000")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--out", type=Path, default=_common.RESULTS / "bench_analysis.json")
    args = parser.parse_args()
    info = _common.machine()

    import surfwbn
    from surfwbn.analysis import dart_throwing, hex_lattice, hex_spacing, jittered_grid, random_square
    from surfwbn.mesh.surface import unit_square

    bunny = _common.find_mesh(args.meshes, "stanford-bunny.obj")
    timings = []
    if bunny is not None:
        for n in (int(v) for v in args.sizes.split(",")):
            timings.append(_time_bunny(bunny, n))
    columns = [
        "mesh",
        "n",
        "domain (s)",
        "analysis (s)",
        "total (s)",
        "CPU (s)",
        "δ_min",
        "δ_avg",
        "Q6",
        "cap cv",
    ]
    lines = []
    if timings:
        lines += [
            "| " + " | ".join(columns + ["DDA low", "DDA peak"]) + " |",
            "|---" * (len(columns) + 2) + "|",
        ]
    for t in timings:
        lines.append(
            f"| {t['mesh']} | {t['n']} | {t['domain_s']:.2f} | {t['analysis_s']:.2f} | {t['total_s']:.2f} | "
            f"{t['cpu_s']:.2f} | "
            f"{t['delta_min']:.3f} | {t['delta_avg']:.3f} | {t['q6']:.3f} | {t['capacity_cv']:.3f} | "
            f"{t['dda_low']:.3f} | {t['dda_peak']:.2f} at {t['dda_peak_frequency']:.2f} |"
        )

    n, seeds = 1024, range(args.seeds)
    radius = 0.75 * hex_spacing(1.0, n)
    rows = [
        _plane_row("surfwbn", [surfwbn.sample(unit_square(), n, seed=s).points[:, :2] for s in seeds]),
        _plane_row("random", [random_square(n, seed=s) for s in seeds]),
        _plane_row("jittered grid", [jittered_grid(32, seed=s) for s in seeds]),
        _plane_row("dart throwing 0.75", [dart_throwing(n, radius, seed=s) for s in seeds]),
        _plane_row("hexagonal lattice", [hex_lattice(26, 30)]),
    ]
    if lines:
        lines.append("")
    lines += ["| set | n | seeds | δ_min | δ_avg | Q6 | ν_eff | Ω |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['set']} | {r['n']} | {r['seeds']} | {r['delta_min']:.3f} | {r['delta_avg']:.3f} | "
            f"{r['q6']:.3f} | {r['nu_eff']:.3f} | {r['omega']:.3f} |"
        )
    table = "\n".join(lines)
    print(table)
    title = "Analysis: its speed on the bunny, reference point sets on the square"
    _common.write_results(args.out, title, {"bunny": timings, "plane": rows}, table, info)


if __name__ == "__main__":
    main()
