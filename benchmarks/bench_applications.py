"""The paper's Section 5 applications at its sizes: colour stippling (Fig. 16), scatterplot
abstraction (Fig. 17) and object placement with sizes (Figs. 1 and 15).

    python benchmarks/bench_applications.py [--out FILE] [--only stipple|abstract|place]

Stippling: the data_gen test image (240 x 160), 20,000 dots, both colour models.
Abstraction: the data_gen three-class scatter at the Fig. 17 counts, 1/30 kept.
Placement: 62/250/1000 on the unit square (Fig. 1) and 200/1000/1000 on spot (Fig. 15).
Writes ``benchmarks/results/bench_applications.json`` and ``.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import _common
import numpy as np
from scipy.ndimage import gaussian_filter
from scipy.spatial import cKDTree

from surfwbn.analysis import nearest_distances


def stipple_rows(seed: int = 0) -> list[dict]:
    from data_gen.images import gradient_patch_image
    from surfwbn.apps.stipple import decompose, stipple_image

    rgb = gradient_patch_image(240, 160, seed=0)
    rows = []
    for model in ("rgb-cmyk-k", "cmyk"):
        start = time.perf_counter()
        dots = stipple_image(rgb, 20000, model=model, seed=seed)
        seconds = time.perf_counter() - start
        channels = decompose(rgb, model)
        ink = channels.ink()
        rng = np.random.default_rng(7)
        share_error, correlations, class_ratio, randoms = 0.0, [], [], []
        for index, name in enumerate(dots.names):
            c = channels.names.index(name)
            mine = dots.points[dots.classes == index]
            share_error = max(share_error, abs(len(mine) / len(dots.points) - ink[c] / ink.sum()))
            coverage = channels.coverage[c]
            grid = np.histogram2d(mine[:, 1], mine[:, 0], bins=(16, 24), range=[[0, dots.height], [0, 1]])[0]
            cover = coverage.reshape(16, 10, 24, 10).mean(axis=(1, 3))
            correlations.append(
                np.corrcoef(gaussian_filter(grid[::-1], 1).ravel(), gaussian_filter(cover, 1).ravel())[0, 1]
            )
            weights = coverage.ravel() / coverage.sum()
            pick = rng.choice(weights.size, len(mine), p=weights)
            r, col = np.divmod(pick, coverage.shape[1])
            random = np.column_stack(
                [(col + rng.random(len(mine))) / 240, dots.height * (1 - (r + rng.random(len(mine))) / 160)]
            )
            randoms.append(random)
            class_ratio.append(nearest_distances(mine).min() / nearest_distances(random).min())
        rows.append(
            {
                "case": f"stipple {model}",
                "n": 20000,
                "seconds": seconds,
                "iterations": dots.result.iterations,
                "counts": dict(zip(dots.names, dots.counts.tolist(), strict=True)),
                "max_share_error": share_error,
                "min_density_correlation": float(min(correlations)),
                "min_class_delta_min_over_random": float(min(class_ratio)),
                "union_delta_min_over_random": float(
                    nearest_distances(dots.points).min() / nearest_distances(np.vstack(randoms)).min()
                ),
            }
        )
    return rows


def abstract_rows(seed: int = 0) -> list[dict]:
    from data_gen.scatter import three_class_scatter
    from surfwbn.apps.abstract import abstract_scatter

    points, labels = three_class_scatter(seed=0)
    start = time.perf_counter()
    abstraction = abstract_scatter(points, labels, fraction=1 / 30, seed=seed)
    seconds = time.perf_counter() - start
    low, high = points.min(axis=0), points.max(axis=0)
    edges = [np.linspace(low[a], high[a], 11) for a in range(2)]

    def error(sample, reference):
        p, q = np.histogram2d(*sample.T, bins=edges)[0], np.histogram2d(*reference.T, bins=edges)[0]
        return 0.5 * np.abs(p / p.sum() - q / q.sum()).sum()

    rng = np.random.default_rng(5)
    errors, random_errors, random_union = [], [], []
    for c, count in enumerate(abstraction.counts):
        own = points[labels == c]
        errors.append(error(abstraction.points[abstraction.classes == c], own))
        draws = [own[rng.choice(len(own), count, replace=False)] for _ in range(20)]
        random_errors.append(float(np.mean([error(d, own) for d in draws])))
        random_union.append(draws[0])
    mine, random = nearest_distances(abstraction.points), nearest_distances(np.vstack(random_union))
    return [
        {
            "case": "abstract Fig. 17",
            "points": len(points),
            "counts": list(abstraction.counts),
            "seconds": seconds,
            "iterations": abstraction.result.iterations,
            "binned_error": errors,
            "random_binned_error": random_errors,
            "union_nn_mean_over_random": float(mine.mean() / random.mean()),
            "union_nn_p01_over_random": float(np.percentile(mine, 1) / np.percentile(random, 1)),
        }
    ]


def _delta_avg(points: np.ndarray, area: float) -> float:
    from surfwbn.analysis import spacing_stats

    return spacing_stats(points, area).delta_avg


def place_rows(seed: int = 0) -> list[dict]:
    from surfwbn.apps.placement import overlap_ratios, place_objects
    from surfwbn.exchange import bundled_mesh_path, load_surface
    from surfwbn.mesh.surface import unit_square

    rows = []
    for name, surface, counts in (
        ("square Fig. 1", unit_square(), [62, 250, 1000]),
        ("spot Fig. 15", load_surface(bundled_mesh_path()), [200, 1000, 1000]),
    ):
        start = time.perf_counter()
        placed = place_objects(surface, counts, seed=seed)
        seconds = time.perf_counter() - start
        ratios = overlap_ratios(placed.points, placed.classes, placed.class_radii)
        cross = ~np.eye(len(counts), dtype=bool)
        radii = placed.radii
        pairs = cKDTree(placed.points).query_pairs(2 * radii.max(), output_type="ndarray")
        gap = np.linalg.norm(placed.points[pairs[:, 0]] - placed.points[pairs[:, 1]], axis=1)
        touching = gap < radii[pairs[:, 0]] + radii[pairs[:, 1]]
        other = placed.classes[pairs[:, 0]] != placed.classes[pairs[:, 1]]
        sampled = overlap_ratios(placed.result.points, placed.classes, placed.class_radii)
        rows.append(
            {
                "case": f"place {name}",
                "counts": counts,
                "seconds": seconds,
                "iterations": placed.result.iterations,
                "min_ratio_between_classes": float(ratios[cross].min()),
                "min_ratio_within_classes": float(np.diag(ratios).min()),
                "objects_overlapping_another_class": int(len(np.unique(pairs[touching & other]))),
                "objects": int(sum(counts)),
                "sampled_min_ratio_between_classes": float(sampled[cross].min()),
                "sampled_min_ratio_within_classes": float(np.diag(sampled).min()),
                "overlapping_before_separation": placed.separation.overlapping_before,
                "moved_by_separation": placed.separation.moved,
                "separation_steps": placed.separation.steps,
                "class_delta_avg_before_after": [
                    [
                        round(_delta_avg(p[placed.classes == c], surface.area), 4)
                        for p in (placed.result.points, placed.points)
                    ]
                    for c in range(len(counts))
                ],
            }
        )
    return rows


def _table(rows: list[dict]) -> str:
    lines = ["| case | counts | time (s) | iterations | result |", "|---|---|---|---|---|"]
    for row in rows:
        counts = row["counts"]
        counts = " / ".join(str(c) for c in (counts.values() if isinstance(counts, dict) else counts))
        if row["case"].startswith("stipple"):
            result = (
                f"share off by at most {100 * row['max_share_error']:.4f} %; density correlation "
                f"≥ {row['min_density_correlation']:.4f}; δ_min over random's: class "
                f"≥ {row['min_class_delta_min_over_random']:.1f}×, union "
                f"{row['union_delta_min_over_random']:.0f}×"
            )
        elif row["case"].startswith("abstract"):
            errors = " / ".join(f"{e:.3f}" for e in row["binned_error"])
            randoms = " / ".join(f"{e:.3f}" for e in row["random_binned_error"])
            result = (
                f"binned error {errors} (random subsets {randoms}); union nearest-neighbour distance "
                f"{row['union_nn_mean_over_random']:.2f}× a random subset's, "
                f"{row['union_nn_p01_over_random']:.1f}× at the 1st percentile"
            )
        else:
            result = (
                "after sampling, closest pair between classes "
                f"{row['sampled_min_ratio_between_classes']:.2f} (r_a + r_b), within a class "
                f"{row['sampled_min_ratio_within_classes']:.2f} (2r); "
                f"separation moved {row['moved_by_separation']}"
            )
        lines.append(f"| {row['case']} | {counts} | {row['seconds']:.1f} | {row['iterations']} | {result} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=_common.RESULTS / "bench_applications.json")
    parser.add_argument("--only", choices=("stipple", "abstract", "place"))
    args = parser.parse_args()
    info = _common.machine()
    runs = {"stipple": stipple_rows, "abstract": abstract_rows, "place": place_rows}
    rows = []
    for name, run in runs.items():
        if args.only in (None, name):
            for row in run():
                rows.append(row)
                print(json.dumps(row))
    table = _table(rows)
    print(table)
    title = "The paper's applications: stippling, scatterplot abstraction, object placement"
    _common.write_results(args.out, title, {"rows": rows}, table, info)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
