"""The regularisation eps against Table I of Qin et al. 2017 on the unit square (n = 1024).

For each eps (relative to the area per sample) the square is sampled with several seeds;
the table gives the mean delta_min, delta_avg (points within 0.05 of the border excluded)
and Q6, next to the paper's rows. The runs keep the transport's own spacing
(``min_distance=None``): the final separation would hide the clumping at large eps.

    python benchmarks/eps_table.py [--seeds 3] [--eps 0.15,0.25] [--out FILE]

Writes ``benchmarks/results/eps_table.json`` and ``.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import _common
import numpy as np

import surfwbn
from surfwbn.analysis import bond_orientational_order, interior_mask_square, spacing_stats

# Table I of the paper: eps -> (delta_min, delta_avg, Q6)
PAPER = {
    "1/40": (0.012, 0.508, 0.367),
    "1/80": (0.342, 0.755, 0.347),
    "1/120": (0.548, 0.846, 0.397),
    "1/150": (0.76, 0.877, 0.42),
    "1/160": (0.673, 0.856, 0.415),
    "1/200": (0.561, 0.894, 0.557),
    "1/240": (0.568, 0.893, 0.537),
    "1/320": (0.526, 0.894, 0.595),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--eps", default="0.1,0.15,0.2,0.25,0.3,0.4,0.6,1.0,2.0")
    parser.add_argument("--out", type=Path, default=_common.RESULTS / "eps_table.json")
    args = parser.parse_args(argv)
    info = _common.machine()
    rows = []
    lines = [
        f"Unit square, n = 1024, means over seeds 0-{args.seeds - 1}, "
        "points within 0.05 of the border excluded.",
        "",
        "| ε (surfwbn) | δ_min | δ_avg | Q6 | iterations |",
        "|---|---|---|---|---|",
    ]
    for eps in (float(v) for v in args.eps.split(",")):
        stats = []
        for seed in range(args.seeds):
            result = surfwbn.sample(surfwbn.unit_square(), 1024, seed=seed, eps=eps, min_distance=None)
            mask = interior_mask_square(result.points)
            spacing = spacing_stats(result.points, 1.0, mask=mask)
            q6 = bond_orientational_order(result.points, mask=mask)
            stats.append((spacing.delta_min, spacing.delta_avg, q6, result.iterations))
        mean = np.mean(stats, axis=0)
        rows.append(
            {"eps": eps, "delta_min": mean[0], "delta_avg": mean[1], "q6": mean[2], "iterations": mean[3]}
        )
        lines.append(f"| {eps:.2f} | {mean[0]:.3f} | {mean[1]:.3f} | {mean[2]:.3f} | {mean[3]:.0f} |")
        print(lines[-1], file=sys.stderr)
    lines += ["", "The paper's Table I:", "", "| ε (paper) | δ_min | δ_avg | Q6 |", "|---|---|---|---|"]
    lines += [f"| {eps} | {dmin:.3f} | {davg:.3f} | {q6:.3f} |" for eps, (dmin, davg, q6) in PAPER.items()]
    table = "\n".join(lines)
    print(table)
    data = {"n": 1024, "seeds": args.seeds, "rows": rows, "paper": PAPER}
    _common.write_results(args.out, "ε against the paper's Table I", data, table, info)
    return 0


if __name__ == "__main__":
    sys.exit(main())
