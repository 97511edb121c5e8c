"""Cost of geodesic transport costs next to Euclidean ones, per iteration and in set-up.

Runs each case (metric x n on the Stanford bunny) in a fresh process: the set-up (quadrature,
projector and, for the geodesic metric, the graph and its table of exceptions), the mean
wall time of one outer iteration over a full run, and the quality of the result
(nearest-neighbour spacing over d_hex, capacity CV). It also times potpourri3d's heat method
on the same mesh, the alternative for the graph searches: one factorisation, then one
solve per source; the table needs one source per quadrature point.

With ``--closest fandisk,cow`` it also samples those meshes (n = 5000, both metrics) and
measures, for the closest pairs in straight-line distance, their distance along the
surface (heat method on the mesh subdivided to an eighth of the spacing): are the close
pairs close on the surface, or only across a crease, a gap or a thin part?

    python benchmarks/bench_geodesic.py [--meshes DIR] [--sizes 5000,20000] [--out FILE]
    python benchmarks/bench_geodesic.py --sizes "" --closest fandisk,cow

Writes ``benchmarks/results/bench_geodesic.json`` and ``.md`` (``--out``), the closest-pairs
check alone ``bench_geodesic_closest.*`` beside them.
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


def _run_case(case: dict) -> dict:
    from surfwbn.analysis import capacity_stats, spacing_stats
    from surfwbn.exchange import load_surface
    from surfwbn.mesh.surface import refine
    from surfwbn.sampler import SamplerConfig, finish_run, initial_state, prepare, step

    surface = load_surface(case["mesh"])
    config = SamplerConfig(metric=case["metric"])
    start = time.perf_counter()
    problem = prepare(surface, case["n"], config)
    state = initial_state(problem, 0)
    setup = time.perf_counter() - start
    times = []
    while state.iteration < config.iteration_cap(1) and not state.converged:
        tick = time.perf_counter()
        state = step(problem, state)
        times.append(time.perf_counter() - tick)
    # the end of surfwbn.sample: close pairs pushed apart (timed with the iterations)
    tick = time.perf_counter()
    state, _ = finish_run(problem, state)
    finish = time.perf_counter() - tick
    stats = spacing_stats(state.points, surface.area)
    pieces = refine(surface, np.sqrt(surface.area / (150 * case["n"])))
    table = problem.geodesic
    return {
        **case,
        "mesh": Path(case["mesh"]).stem,
        "setup_seconds": setup,
        "seconds_per_iteration": float(np.mean(times)),
        "iterations": state.iteration,
        "total_seconds": setup + float(np.sum(times)) + finish,
        "peak_memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "exceptions_per_quad_point": table.n_exceptions / table.size if table else 0.0,
        "graph_edges": table.graph_edges if table else 0,
        "delta_min": stats.delta_min,
        "delta_p01": stats.p01,
        "delta_avg": stats.delta_avg,
        "capacity_cv": capacity_stats(state.points, pieces.centroids, pieces.areas).cv,
    }


def _heat_method(mesh: str, sizes: list[int]) -> dict:
    import potpourri3d as pp3d

    from surfwbn.exchange import load_surface

    surface = load_surface(mesh)
    start = time.perf_counter()
    solver = pp3d.MeshHeatMethodDistanceSolver(surface.vertices, surface.faces)
    build = time.perf_counter() - start
    sources = np.linspace(0, len(surface.vertices) - 1, 20).astype(int)
    start = time.perf_counter()
    for source in sources:
        solver.compute_distance(int(source))
    solve = (time.perf_counter() - start) / len(sources)
    # the table has one source per quadrature point (m = 8 n)
    return {
        "build_seconds": build,
        "seconds_per_source": solve,
        "table_seconds": {str(n): build + 8 * n * solve for n in sizes},
    }


def _closest_pairs(case: dict) -> dict:
    import potpourri3d as pp3d
    import trimesh
    from scipy.spatial import cKDTree

    import surfwbn
    from surfwbn.analysis import capacity_stats, hex_spacing, spacing_stats
    from surfwbn.exchange import load_surface
    from surfwbn.mesh.surface import refine

    surface = load_surface(case["mesh"])
    n = case["n"]
    points = surfwbn.sample(surface, n, seed=0, metric=case["metric"]).points
    stats = spacing_stats(points, surface.area)
    pieces = refine(surface, np.sqrt(surface.area / (150 * n)))
    d_hex = hex_spacing(surface.area, n)
    vertices, faces = trimesh.remesh.subdivide_to_size(
        surface.vertices, surface.faces, max_edge=d_hex / 8, max_iter=16
    )
    fine = trimesh.Trimesh(vertices, faces, process=True)
    solver = pp3d.MeshHeatMethodDistanceSolver(fine.vertices, fine.faces)
    on_fine = cKDTree(fine.vertices)
    distance, neighbour = cKDTree(points).query(points, k=2)
    order = np.argsort(distance[:, 1], kind="stable")[: 2 * case["pairs"] : 2]  # each pair once
    along = []
    for k in order:
        start = on_fine.query(points[k])[1]
        end = on_fine.query(points[neighbour[k, 1]])[1]
        along.append(float(solver.compute_distance(int(start))[end]))
    return {
        **case,
        "mesh": Path(case["mesh"]).stem,
        "delta_min": stats.delta_min,
        "delta_p01": stats.p01,
        "delta_avg": stats.delta_avg,
        "capacity_cv": capacity_stats(points, pieces.centroids, pieces.areas).cv,
        "closest_chords": (distance[order, 1] / d_hex).tolist(),
        "closest_along_surface": (np.array(along) / d_hex).tolist(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--meshes", type=Path, default=_common.shared_meshes_dir(), help="folder with stanford-bunny.obj"
    )
    parser.add_argument("--sizes", default="5000,20000", help="sample counts")
    parser.add_argument("--closest", default="", help="meshes for the closest-pairs check, e.g. fandisk,cow")
    parser.add_argument("--out", type=Path, default=_common.RESULTS / "bench_geodesic.json")
    args = parser.parse_args(argv)
    info = _common.machine()
    bunny = _common.find_mesh(args.meshes, "stanford-bunny.obj")
    if bunny is None:
        print(f"stanford-bunny.obj not found in {args.meshes}", file=sys.stderr)
        return 1
    sizes = [int(v) for v in args.sizes.split(",") if v]
    context = multiprocessing.get_context("spawn")
    closest = []
    lines = [
        "| mesh | metric | δ_min | δ_p01 | δ_avg | cap cv "
        "| closest pairs: chord / d_hex | along the surface / d_hex |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in filter(None, args.closest.split(",")):
        for metric in ("euclidean", "geodesic"):
            mesh = _common.find_mesh(args.meshes, f"{name}.obj")
            if mesh is None:
                print(f"{name}.obj not found in {args.meshes}", file=sys.stderr)
                return 1
            case = {"metric": metric, "mesh": str(mesh), "n": 5000, "pairs": 15}
            with context.Pool(1) as pool:
                closest.append(pool.apply(_closest_pairs, (case,)))
            row = closest[-1]
            lines.append(
                f"| {name} | {metric} | {row['delta_min']:.3f} | {row['delta_p01']:.3f} "
                f"| {row['delta_avg']:.3f} | {row['capacity_cv']:.3f} | "
                + " ".join(f"{v:.2f}" for v in row["closest_chords"])
                + " | "
                + " ".join(f"{v:.2f}" for v in row["closest_along_surface"])
                + " |"
            )
            print(lines[-1], file=sys.stderr)
    if not sizes:
        table = "\n".join(lines)
        print(table)
        path = args.out.with_name(f"{args.out.stem}_closest.json")
        title = "Closest pairs along the surface, Euclidean and geodesic costs"
        _common.write_results(path, title, {"rows": closest}, table, info)
        return 0
    rows = []
    for n in sizes:
        for metric in ("euclidean", "geodesic"):
            with context.Pool(1) as pool:
                rows.append(pool.apply(_run_case, ({"metric": metric, "mesh": str(bunny), "n": n},)))
            print(f"  done: {metric} n={n}", file=sys.stderr)
    with context.Pool(1) as pool:
        heat = pool.apply(_heat_method, (str(bunny), sizes))

    table = [
        "| n | metric | set-up s | s / iteration | iterations | total s | peak MB | exceptions / quad point "
        "| δ_min | δ_p01 | δ_avg | cap cv |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        table.append(
            f"| {row['n']} | {row['metric']} | {row['setup_seconds']:.2f} "
            f"| {row['seconds_per_iteration']:.3f} | {row['iterations']} | {row['total_seconds']:.1f} "
            f"| {row['peak_memory_mb']:.0f} "
            f"| {row['exceptions_per_quad_point']:.1f} | {row['delta_min']:.3f} | {row['delta_p01']:.3f} "
            f"| {row['delta_avg']:.3f} | {row['capacity_cv']:.3f} |"
        )
    table += [
        "",
        f"Heat method (potpourri3d) on the bunny: factorisation {heat['build_seconds']:.2f} s, "
        f"{1e3 * heat['seconds_per_source']:.1f} ms per source; one source per quadrature point: "
        + ", ".join(f"n = {n}: {s:.0f} s" for n, s in heat["table_seconds"].items())
        + ".",
    ]
    if closest:
        table += ["", *lines]
    text = "\n".join(table)
    print(text)
    data = {"rows": rows, "heat_method": heat, "closest": closest}
    _common.write_results(args.out, "Geodesic costs against Euclidean ones on the bunny", data, text, info)
    return 0


if __name__ == "__main__":
    sys.exit(main())
