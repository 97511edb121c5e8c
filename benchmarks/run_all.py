"""The whole speed, scale and quality table: surfwbn next to Open3D, point-cloud-utils and
MeshLab, scaling in n, 100k samples on a 1M-face mesh, and the paper's Table II.

    python benchmarks/run_all.py [--quick] [--meshes DIR] [--out-dir DIR] [--skip SECTION ...]

Every case runs in a fresh process, so that its peak memory (resident set, above the
process's baseline after imports) is its own; the compiled kernels are loaded from
numba's cache by a warm-up call before the clock starts. In the full peer comparison
(``core``) and Table II (``classes``) surfwbn, Open3D and point-cloud-utils report the
fastest of three runs, MeshLab its one; in ``scaling``, ``large`` and ``--quick`` surfwbn
runs once (Open3D still three times). Times are wall seconds on the
machine at hand and are always shown next to Open3D's ``sample_points_poisson_disk`` on
the same mesh in the same run. Quality: nearest-neighbour distance over the hexagonal
spacing d_hex = sqrt(2 A / (sqrt(3) N)) (delta_min, its 1st percentile, delta_avg) and the
coefficient of variation of the area each sample captures (nearest-sample assignment of
a 150 N-piece exact-area refinement).

Sections (``--skip`` any of them):

- ``core``: unit square n = 1024 and the bunny at n = 1k, 5k, 20k (quick: square and
  bunny 5k), every method at the same requested N; point-cloud-utils and MeshLab are
  asked for N within 0.5 % and their achieved N is reported. surfwbn runs with its
  defaults and with ``FAST_CONFIG`` (``surfwbn-fast``, ``--quality fast``).
- ``startup``: wall time of fresh processes (best of 3): ``import surfwbn``, ``surfwbn
  --help``, and a first run (the square at 1024) with the kernels in numba's cache; the
  full run adds one that compiles them first (an empty cache).
- ``scaling``: the bunny at n = 5k, 20k, 50k, 100k (quick: 1k, 2k, 5k): set-up time, time
  per outer iteration, peak memory, and the exponents of power laws fitted to both.
- ``large``: n = 100k on the bunny subdivided twice (1.1M faces; not in quick).
- The set-up of the ``scaling`` and ``large`` runs by stage (the stages the package reports
  on its ``surfwbn.progress`` logger), beside the time of the iterations.
- ``classes``: Table II, 512 per class, ratio 1/16, 2, 3 (every subset) and 7 classes,
  against the paper's GPU figures (quick: 2 classes).

Writes ``run_all.json`` and ``run_all.md`` (``run_all_quick.*`` with ``--quick``) to
``benchmarks/results/`` (``--out-dir``), headed by the machine. The quick variant's
quality figures are checked by the test suite (``tests/test_benchmarks.py``); its times
are reported, never checked.
"""

from __future__ import annotations

import argparse
import logging
import multiprocessing
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import _common
import numpy as np

PAPER_TABLE_II = {2: (14.670, 128.11), 3: (37.553, 288.11), 7: (212.133, 448.31)}
PEERS = ("open3d", "pcu", "meshlab")
#: surfwbn's rows: its defaults, and FAST_CONFIG
SURFWBN_METHODS = ("surfwbn", "surfwbn-fast")

# the quality surfwbn's quick core cases (the square at 1024, the bunny at 5000) must
# reach, checked by the test suite (deterministic under seed 0): the bars of the n = 20k
# target (delta_avg >= 0.87, capacity cv <= 0.05) less a small margin for other builds of
# numpy and scipy, and delta_min a little above the core bar of 0.55
QUALITY_BARS = {"delta_min": 0.57, "delta_p01": 0.72, "delta_avg": 0.865, "capacity_cv": 0.045}


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _load(mesh: str | None, subdivisions: int = 0):
    from surfwbn.exchange import load_surface
    from surfwbn.mesh.surface import make_surface, unit_square

    if mesh is None:
        return unit_square()
    surface = load_surface(mesh)
    if subdivisions:
        import trimesh

        vertices, faces = surface.vertices, surface.faces
        for _ in range(subdivisions):
            vertices, faces = trimesh.remesh.subdivide(vertices, faces)
        surface = make_surface(vertices, faces)
    return surface


def quality(points: np.ndarray, surface) -> dict:
    """Spacing statistics and capacity CV of samples on a surface (see the module text)."""
    from surfwbn.analysis import capacity_stats, interior_mask_square, spacing_stats
    from surfwbn.mesh.surface import refine

    mask = interior_mask_square(points) if surface.planar_square else None
    stats = spacing_stats(points, surface.area, mask=mask)
    pieces = refine(surface, np.sqrt(surface.area / (150 * len(points))))
    capacity = capacity_stats(points, pieces.centroids, pieces.areas)
    return {
        "delta_min": stats.delta_min,
        "delta_p01": stats.p01,
        "delta_avg": stats.delta_avg,
        "capacity_cv": capacity.cv,
    }


def _warm_up() -> None:
    # loads the compiled kernels (numba's on-disk cache; compiles on the very first run),
    # those of the plane and those of a mesh's quadrature
    import trimesh

    import surfwbn
    from surfwbn.mesh.surface import make_surface

    surfwbn.sample(surfwbn.unit_square(), 64, seed=0, max_iter=2)
    sphere = trimesh.creation.icosphere(subdivisions=2)
    surfwbn.sample(make_surface(sphere.vertices, sphere.faces), 64, seed=0, max_iter=2)


def _peer(method: str, surface, n: int) -> np.ndarray:
    v, f = surface.vertices, surface.faces
    if method == "open3d":
        import open3d as o3d

        o3d.utility.random.seed(0)
        mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f))
        return np.asarray(mesh.sample_points_poisson_disk(n).points)
    if method == "pcu":
        import point_cloud_utils as pcu

        face, bary = pcu.sample_mesh_poisson_disk(v, f.astype(np.int32), n, random_seed=1)
        return pcu.interpolate_barycentric_coords(f, face, bary, v)
    if method == "meshlab":
        import pymeshlab

        meshset = pymeshlab.MeshSet()
        meshset.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=f))
        meshset.generate_sampling_poisson_disk(samplenum=n, exactnumflag=True, exactnumtolerance=0.005)
        return np.asarray(meshset.current_mesh().vertex_matrix())
    raise ValueError(f"unknown method {method!r}")


def run_case(case: dict) -> dict:
    """One case in this process: a method on one input; returns its row."""
    import surfwbn
    from surfwbn.sampler import memory_estimate

    surface = _load(case.get("mesh"), case.get("subdivisions", 0))
    method = case["method"]
    row = {**case, "mesh": case.get("label") or ("unit square" if case.get("mesh") is None else "bunny")}
    row["faces"] = int(len(surface.faces))
    ours = method in SURFWBN_METHODS
    if ours:
        _warm_up()
    else:
        _peer(method, surface, 64)  # imports and first-call costs are not timed
    baseline = _peak_rss_mb()
    if ours:
        options = {"quad_ratio": case["quad_ratio"]} if "quad_ratio" in case else {}
        if method == "surfwbn-fast":
            from surfwbn.sampler import FAST_CONFIG

            options["config"] = FAST_CONFIG
        seconds = np.inf
        # the fastest of the case's runs (the same samples each time, same seed)
        for _ in range(case.get("repeats", 1)):
            run_stamps: list[float] = []
            with _stage_seconds() as run_stages:
                begin = time.perf_counter()
                run = surfwbn.sample(
                    surface,
                    case["counts"] if "counts" in case else case["n"],
                    seed=0,
                    callback=lambda state, stamps=run_stamps: stamps.append(time.perf_counter()),
                    **({"combos": case["combos"]} if "combos" in case else {}),
                    **options,
                )
                elapsed = time.perf_counter() - begin
            if elapsed < seconds:
                seconds, start, stamps, result, stages = elapsed, begin, run_stamps, run, run_stages
        points = result.points
        iterations = result.iterations
        # set-up: quadrature, projector and start, up to the first iteration's own time
        per_iteration = (stamps[-1] - stamps[0]) / (len(stamps) - 1) if len(stamps) > 1 else seconds
        estimate = memory_estimate(surface, case.get("counts", case.get("n")), result.config)
        row.update(
            estimated_memory_mb=estimate / 2**20,
            iterations=iterations,
            setup_seconds=stamps[0] - start - per_iteration,
            setup_stages=stages,
            seconds_per_iteration=per_iteration,
            quadrature_size=result.quadrature_size,
        )
        if "counts" in case:
            row["classes"] = [
                quality(points[result.classes == c], surface)["delta_avg"] for c in range(len(case["counts"]))
            ]
    else:
        # point-cloud-utils returns a count off by up to 50 % on some meshes: the count
        # asked for is corrected (untimed) until the count returned is within 1 %
        asked = case["n"]
        for _ in range(6 if method == "pcu" else 0):
            got = len(_peer(method, surface, asked))
            if abs(got - case["n"]) <= 0.01 * case["n"]:
                break
            asked = max(int(round(asked * case["n"] / got)), 1)
        row["n_asked_of_peer"] = asked
        baseline = _peak_rss_mb()
        # the fastest of three runs (MeshLab's one), so that a loaded machine slows the
        # peers no more than it can slow surfwbn's single run
        seconds = np.inf
        for _ in range(1 if method == "meshlab" else 3):
            start = time.perf_counter()
            points = _peer(method, surface, asked)
            seconds = min(seconds, time.perf_counter() - start)
    row.update(
        seconds=seconds,
        peak_memory_mb=_peak_rss_mb() - baseline,
        achieved_n=int(len(points)),
    )
    if case.get("quality", True):
        row.update(quality(points, surface))
    return row


@contextmanager
def _stage_seconds() -> Iterator[dict[str, float]]:
    # the seconds of each top-level set-up stage the package reports on its progress
    # logger (projector, quadrature, feature lines, trees, first layout), summed by name
    from surfwbn.progress import LOGGER

    seconds: dict[str, float] = {}

    class Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if getattr(record, "seconds", None) is not None and getattr(record, "depth", 0) == 0:
                seconds[record.stage] = seconds.get(record.stage, 0.0) + record.seconds

    handler, level = Collect(), LOGGER.level
    LOGGER.addHandler(handler)
    LOGGER.setLevel(logging.INFO)
    try:
        yield seconds
    finally:
        LOGGER.removeHandler(handler)
        LOGGER.setLevel(level)


def _in_fresh_process(case: dict) -> dict:
    context = multiprocessing.get_context("spawn")
    with context.Pool(1) as pool:
        return pool.apply(run_case, (case,))


def core_cases(quick: bool, bunny: Path | None) -> list[dict]:
    """The peer comparison: the square (surfwbn, Open3D) and the bunny (every method)."""
    cases = [{"section": "core", "method": m, "mesh": None, "n": 1024} for m in (*SURFWBN_METHODS, "open3d")]
    if bunny is not None:
        for n in (5000,) if quick else (1000, 5000, 20000):
            methods = (*SURFWBN_METHODS, "open3d") if quick else (*SURFWBN_METHODS, *PEERS)
            cases += [{"section": "core", "method": m, "mesh": str(bunny), "n": n} for m in methods]
    # every method of the full comparison reports its fastest of three runs (MeshLab: one)
    repeats = 1 if quick else 3
    return [{**case, "repeats": repeats} if case["method"] in SURFWBN_METHODS else case for case in cases]


def scaling_cases(quick: bool, bunny: Path) -> list[dict]:
    sizes = (1000, 2000, 5000) if quick else (5000, 20000, 50000, 100000)
    return [
        {"section": "scaling", "method": "surfwbn", "mesh": str(bunny), "n": n, "quality": not quick}
        for n in sizes
    ]


def large_cases(bunny: Path) -> list[dict]:
    common = {"section": "large", "mesh": str(bunny), "subdivisions": 2, "label": "bunny, subdivided x2"}
    return [{**common, "method": "surfwbn", "n": 100000}, {**common, "method": "open3d", "n": 100000}]


def class_cases(quick: bool) -> list[dict]:
    return [
        {
            "section": "classes",
            "method": "surfwbn",
            "mesh": None,
            "counts": [512] * k,
            "combos": "all" if k == 3 else "union",
            "quad_ratio": 1 / 16,
            "repeats": 1 if quick else 3,
        }
        for k in ((2,) if quick else (2, 3, 7))
    ]


def _process_seconds(code: list[str], env: dict | None = None, repeats: int = 3) -> float:
    # the fastest wall time of ``repeats`` fresh processes running ``code``
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(code, check=True, capture_output=True, env=env)
        best = min(best, time.perf_counter() - start)
    return best


def startup_rows(quick: bool) -> list[dict]:
    """Fresh-process wall times: import, ``--help``, a first run with cached and compiled kernels."""
    python = sys.executable
    first_run = "import surfwbn; surfwbn.sample(surfwbn.unit_square(), 1024, seed=0)"
    # the first run's kernels loaded from numba's cache: filled by one untimed run
    subprocess.run([python, "-c", first_run], check=True, capture_output=True)
    cases = [
        ("import surfwbn", [python, "-c", "import surfwbn"], None, 3),
        ("surfwbn --help", [python, "-m", "surfwbn.cli", "--help"], None, 3),
        ("first run, kernels cached", [python, "-c", first_run], None, 1 if quick else 3),
    ]
    rows = [
        {"section": "startup", "method": "surfwbn", "what": what, "seconds": _process_seconds(code, env, k)}
        for what, code, env, k in cases
    ]
    if not quick:
        with tempfile.TemporaryDirectory() as empty:
            env = {**os.environ, "NUMBA_CACHE_DIR": empty}
            seconds = _process_seconds([python, "-c", first_run], env, 1)
        rows.append(
            {
                "section": "startup",
                "method": "surfwbn",
                "what": "first run, kernels compiled",
                "seconds": seconds,
            }
        )
    return rows


def fit_exponent(sizes, values) -> float:
    """Slope of log(value) against log(n): value ~ n^slope."""
    slope, _ = np.polyfit(np.log(np.asarray(sizes, float)), np.log(np.asarray(values, float)), 1)
    return float(slope)


def _fmt(value, digits=3) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return ""
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _stage_table(rows: list[dict]) -> list[str]:
    # the set-up of each run by stage, in seconds; "other" is the rest of the set-up
    # (checks, the problem's arrays) and the first iteration's start
    names = list(dict.fromkeys(name for r in rows for name in r["setup_stages"]))
    lines = [
        "| input | n | " + " | ".join(names) + " | other | set-up (s) | iterations (s) |",
        "|---|---|" + "---|" * (len(names) + 3),
    ]
    for r in rows:
        stages = r["setup_stages"]
        other = r["setup_seconds"] - sum(stages.values())
        iterating = r["seconds_per_iteration"] * r["iterations"]
        cells = " | ".join(f"{stages.get(name, 0.0):.2f}" for name in names)
        lines.append(
            f"| {r['mesh']} | {r['n']} | {cells} | {other:.2f} | {r['setup_seconds']:.2f} | {iterating:.2f} |"
        )
    return [*lines, ""]


def markdown(rows: list[dict], summary: dict) -> str:
    """The tables as Markdown."""
    lines = []
    peers = {(r["mesh"], r["n"], r["method"]): r for r in rows if "n" in r}

    def ratio(row):
        reference = peers.get((row["mesh"], row["n"], "open3d"))
        if reference is None or row["method"] == "open3d":
            return ""
        return f"{row['seconds'] / reference['seconds']:.1f}"

    core = [r for r in rows if r["section"] in ("core", "large")]
    if core:
        lines += [
            "| input | faces | N asked | N got | method | time (s) | × Open3D | peak MB | iterations "
            "| δ_min | δ_p01 | δ_avg | cap cv |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in core:
            lines.append(
                f"| {r['mesh']} | {r['faces']} | {r['n']} | {r['achieved_n']} | {r['method']} "
                f"| {r['seconds']:.2f} | {ratio(r)} | {r['peak_memory_mb']:.0f} "
                f"| {_fmt(r.get('iterations'))} "
                f"| {_fmt(r.get('delta_min'))} | {_fmt(r.get('delta_p01'))} | {_fmt(r.get('delta_avg'))} "
                f"| {_fmt(r.get('capacity_cv'))} |"
            )
        lines.append("")
    scaling = [r for r in rows if r["section"] == "scaling"]
    if scaling:
        lines += [
            "| n | quadrature m | set-up (s) | per iteration (s) | iterations | total (s) | peak MB "
            "| estimate MB | δ_avg | cap cv |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in scaling:
            lines.append(
                f"| {r['n']} | {r['quadrature_size']} | {r['setup_seconds']:.2f} "
                f"| {r['seconds_per_iteration']:.3f} | {r['iterations']} | {r['seconds']:.2f} "
                f"| {r['peak_memory_mb']:.0f} | {r['estimated_memory_mb']:.0f} | {_fmt(r.get('delta_avg'))} "
                f"| {_fmt(r.get('capacity_cv'))} |"
            )
        lines += [
            "",
            "Fitted exponents (value ∝ n^k): time per iteration "
            f"k = {summary['exponent_time_per_iteration']:.2f}, "
            f"peak memory k = {summary['exponent_peak_memory']:.2f}.",
            "",
        ]
    staged = [r for r in rows if r["section"] in ("scaling", "large") and r.get("setup_stages")]
    if staged:
        lines += _stage_table(staged)
    startup = [r for r in rows if r["section"] == "startup"]
    if startup:
        lines += ["| start-up (fresh process) | time (s) |", "|---|---|"]
        lines += [f"| {r['what']} | {r['seconds']:.2f} |" for r in startup]
        lines.append("")
    classes = [r for r in rows if r["section"] == "classes"]
    if classes:
        lines += [
            "| classes | time (s) | paper GPU (s) | paper / ours | peak MB | paper MB | iterations "
            "| mean class δ_avg | union δ_avg |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in classes:
            k = len(r["counts"])
            paper_s, paper_mb = PAPER_TABLE_II[k]
            lines.append(
                f"| {k} | {r['seconds']:.2f} | {paper_s:.1f} | {paper_s / r['seconds']:.1f} "
                f"| {r['peak_memory_mb']:.0f} | {paper_mb:.0f} | {r['iterations']} "
                f"| {np.mean(r['classes']):.3f} | {r['delta_avg']:.3f} |"
            )
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="CI-sized cases")
    parser.add_argument(
        "--meshes", type=Path, default=_common.shared_meshes_dir(), help="folder with stanford-bunny.obj"
    )
    parser.add_argument("--out-dir", type=Path, default=_common.RESULTS)
    parser.add_argument(
        "--skip", nargs="*", default=[], choices=["core", "scaling", "large", "classes", "startup"]
    )
    args = parser.parse_args(argv)

    bunny = _common.find_mesh(args.meshes, "stanford-bunny.obj")
    if bunny is None:
        print(f"stanford-bunny.obj not found in {args.meshes}: square cases only", file=sys.stderr)
    cases: list[dict] = []
    if "core" not in args.skip:
        cases += core_cases(args.quick, bunny)
    if "scaling" not in args.skip and bunny is not None:
        cases += scaling_cases(args.quick, bunny)
    if "large" not in args.skip and bunny is not None and not args.quick:
        cases += large_cases(bunny)
    if "classes" not in args.skip:
        cases += class_cases(args.quick)

    machine = _common.machine()
    rows = []
    for case in cases:
        row = _in_fresh_process(case)
        rows.append(row)
        print(
            f"  {row['section']:<8} {row['method']:<12} {row['mesh']:<22} "
            f"n={row.get('n', row.get('counts'))}: "
            f"{row['seconds']:.2f} s, {row['peak_memory_mb']:.0f} MB",
            file=sys.stderr,
        )
    if "startup" not in args.skip:
        for row in startup_rows(args.quick):
            rows.append(row)
            print(f"  {row['section']:<8} {row['what']:<30}: {row['seconds']:.2f} s", file=sys.stderr)
    summary: dict = {}
    scaling = [r for r in rows if r["section"] == "scaling"]
    if len(scaling) >= 2:
        sizes = [r["n"] for r in scaling]
        summary["exponent_time_per_iteration"] = fit_exponent(
            sizes, [r["seconds_per_iteration"] for r in scaling]
        )
        summary["exponent_peak_memory"] = fit_exponent(sizes, [r["peak_memory_mb"] for r in scaling])
    for row in rows:
        if row["method"] != "open3d" and "n" in row:
            peer = next(
                (
                    r
                    for r in rows
                    if r["method"] == "open3d" and r["mesh"] == row["mesh"] and r["n"] == row["n"]
                ),
                None,
            )
            row["time_ratio_to_open3d"] = row["seconds"] / peer["seconds"] if peer else None

    table = markdown(rows, summary)
    print(table)
    stem = "run_all_quick" if args.quick else "run_all"
    title = "Speed, scale and quality: surfwbn, its peers and the paper's Table II"
    title += " (quick cases)" if args.quick else ""
    _common.write_results(
        args.out_dir / f"{stem}.json", title, {"summary": summary, "rows": rows}, table, machine
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
