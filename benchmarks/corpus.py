"""Every shared mesh and corpus model at one count: surfwbn next to Open3D, point-cloud-utils and MeshLab.

    python benchmarks/corpus.py [--quick] [--n N] [--meshes NAME ...] [--peers PEER ...] [--out-dir DIR]

The meshes are the shared test meshes and the corpus (``data_gen.shared``); ``--meshes``
picks some of them by file name or stem, ``--quick`` three small corpus models at
n = 300. ``--peers`` lists the peers to run beside surfwbn (default: every one that is
installed; one not installed is skipped with a note). Each method runs once per mesh, in
this process, after a small untimed warm-up call; surfwbn with seed 0 and the default
settings. Times are wall seconds on the machine at hand, to be read next to Open3D's on
the same mesh in the same run.

Per mesh and method: the time, the count achieved, and over the hexagonal spacing
d_hex = sqrt(2 A / (sqrt(3) N)) the nearest-neighbour statistics delta_min, its 1st
percentile and delta_avg (as ``benchmarks/run_all.py``), the same-sheet delta_avg (the
nearest neighbour among the samples whose normals agree, which on a part thinner than the
spacing is the spacing along each side, see ``surfwbn.analysis.same_sheet_stats``), the
coefficient of variation of the area each sample captures, in space and on its own sheet
(``surfwbn.analysis.capacity_stats`` with normals), and the coverage radius (the
largest distance from the surface to a sample). The Markdown gives, per method and
metric, the worst mesh first, then every row sorted by delta_min, worst first.

Writes ``corpus.json`` and ``corpus.md`` (``corpus_quick.*`` with ``--quick``) to
``benchmarks/results/`` (``--out-dir``), headed by the machine.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import _common
import numpy as np
from run_all import _peer, _warm_up, quality

from data_gen.shared import corpus_dir, shared_meshes_dir

PEERS = ("open3d", "pcu", "meshlab")
# the Python module each peer needs
_MODULES = {"open3d": "open3d", "pcu": "point_cloud_utils", "meshlab": "pymeshlab"}
QUICK_MESHES = ("decimated-knight.off", "halftunnel.off", "bumpy.off")
QUICK_N = 300
# metric: (label, True where larger is better)
METRICS = {
    "delta_min": ("δ_min", True),
    "delta_p01": ("p01", True),
    "delta_avg": ("δ_avg", True),
    "same_sheet_delta_avg": ("δ_avg sheet", True),
    "capacity_cv": ("cap cv", False),
    "same_sheet_capacity_cv": ("cap cv sheet", False),
    "coverage_radius": ("cover", False),
}
_SUFFIXES = (".obj", ".off", ".ply", ".stl")


def mesh_paths(names: list[str] | None = None, *, quick: bool = False) -> list[Path]:
    """The shared meshes and the corpus models, or those named (file name or stem).

    Parameters
    ----------
    names : list of str, optional
        Meshes to keep; every one when omitted.
    quick : bool
        Only the three small corpus models of ``QUICK_MESHES`` (that are present).

    Returns
    -------
    list of Path
        Sorted by folder (shared meshes first) and name; empty where the folders are absent.

    Raises
    ------
    ValueError
        A name that matches none of the meshes present.
    """
    found = []
    for folder in (shared_meshes_dir(), corpus_dir()):
        if folder is not None:
            found += sorted(p for p in folder.iterdir() if p.suffix.lower() in _SUFFIXES)
    if quick:
        names = list(QUICK_MESHES) if names is None else names
        found = [p for p in found if p.name in QUICK_MESHES]
    if names is None:
        return found
    chosen = [p for p in found if p.name in names or p.stem in names]
    missing = sorted(set(names) - {p.name for p in chosen} - {p.stem for p in chosen})
    if missing and found:
        raise ValueError(
            f"--meshes: no mesh named {', '.join(missing)} (have {', '.join(p.name for p in found)})"
        )
    return chosen


def available_peers(asked: list[str] | None = None) -> tuple[list[str], list[str]]:
    """The peers asked for (all of ``PEERS`` by default) split into installed and absent."""
    asked = list(PEERS) if asked is None else asked
    bad = [p for p in asked if p not in PEERS]
    if bad:
        raise ValueError(f"--peers: unknown peer {', '.join(bad)} (accepted: {', '.join(PEERS)})")
    installed = [p for p in asked if importlib.util.find_spec(_MODULES[p]) is not None]
    return installed, [p for p in asked if p not in installed]


def measure(points: np.ndarray, surface) -> dict:
    """Every metric of the module text for samples ``points`` on ``surface``."""
    from surfwbn.analysis import capacity_stats, coverage_radius, same_sheet_stats
    from surfwbn.mesh.projection import build_projector, project
    from surfwbn.mesh.surface import refine

    row = quality(points, surface)
    pieces = refine(surface, np.sqrt(surface.area / (150 * len(points))))
    # the normals of the faces under the samples (the peers return positions only)
    under = project(build_projector(surface, pieces), points)
    normals = surface.face_normals[under.face_index]
    row["same_sheet_delta_avg"] = same_sheet_stats(points, normals, surface.area).delta_avg
    piece_normals = surface.face_normals[pieces.parent_face]
    row["same_sheet_capacity_cv"] = capacity_stats(
        points, pieces.centroids, pieces.areas, normals=normals, quad_normals=piece_normals
    ).cv
    row["coverage_radius"] = coverage_radius(points, surface.area, pieces.centroids)
    return row


def run_method(method: str, surface, n: int) -> tuple[float, np.ndarray]:
    """One timed run of ``method`` for ``n`` samples; returns (seconds, points)."""
    import surfwbn

    start = time.perf_counter()
    if method == "surfwbn":
        points = surfwbn.sample(surface, n, seed=0).points
    else:
        points = _peer(method, surface, n)
    return time.perf_counter() - start, np.asarray(points, dtype=np.float64)


def run_mesh(path: Path, n: int, methods: list[str]) -> list[dict]:
    """The rows of one mesh: one per method."""
    from surfwbn.exchange import load_surface

    surface = load_surface(path)
    rows = []
    for method in methods:
        seconds, points = run_method(method, surface, n)
        row = {"mesh": path.name, "faces": int(len(surface.faces)), "method": method, "n": n}
        row.update(seconds=seconds, achieved_n=int(len(points)), **measure(points, surface))
        rows.append(row)
    return rows


def worst_first(rows: list[dict]) -> dict:
    """Per method and metric: the mesh where the metric is worst, its value and the median."""
    out: dict = {}
    for method in dict.fromkeys(r["method"] for r in rows):
        mine = [r for r in rows if r["method"] == method]
        out[method] = {}
        for key, (_, larger_better) in METRICS.items():
            values = np.array([r[key] for r in mine])
            worst = int(np.argmin(values) if larger_better else np.argmax(values))
            out[method][key] = {
                "mesh": mine[worst]["mesh"],
                "value": float(values[worst]),
                "median": float(np.median(values)),
            }
    return out


def markdown(rows: list[dict], worst: dict, skipped: list[str]) -> str:
    """The worst-mesh table, then every row (worst delta_min first) per method."""
    lines = ["## Worst mesh on each metric", "", "| method | metric | worst mesh | value | median |"]
    lines.append("|---|---|---|---:|---:|")
    for method, metrics in worst.items():
        for key, entry in metrics.items():
            label = METRICS[key][0]
            lines.append(
                f"| {method} | {label} | {entry['mesh']} | {entry['value']:.3f} | {entry['median']:.3f} |"
            )
    labels = " | ".join(label for label, _ in METRICS.values())
    for method in worst:
        lines += ["", f"## {method}, worst δ_min first", ""]
        lines.append(f"| mesh | faces | time (s) | N | {labels} |")
        lines.append("|---|---:|---:|---:|" + "---:|" * len(METRICS))
        mine = sorted((r for r in rows if r["method"] == method), key=lambda r: r["delta_min"])
        for r in mine:
            cells = " | ".join(f"{r[key]:.3f}" for key in METRICS)
            lines.append(f"| {r['mesh']} | {r['faces']} | {r['seconds']:.2f} | {r['achieved_n']} | {cells} |")
    if skipped:
        lines += ["", f"Not installed, skipped: {', '.join(skipped)}."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"three small meshes at n = {QUICK_N}")
    parser.add_argument("--n", type=int, default=None, help="samples per mesh (default 5000; quick 300)")
    parser.add_argument("--meshes", nargs="+", default=None, help="mesh file names or stems (default: all)")
    parser.add_argument(
        "--peers", nargs="*", default=None, help=f"of {', '.join(PEERS)} (default: installed)"
    )
    parser.add_argument("--out-dir", type=Path, default=_common.RESULTS)
    args = parser.parse_args(argv)
    n = args.n if args.n is not None else (QUICK_N if args.quick else 5000)
    try:
        if n < 3:
            raise ValueError(f"--n must be at least 3, got {n}")
        paths = mesh_paths(args.meshes, quick=args.quick)
        peers, skipped = available_peers(args.peers)
    except ValueError as error:
        print(f"corpus.py: error: {error}", file=sys.stderr)
        return 1
    if not paths:
        print("corpus.py: no shared meshes or corpus found: nothing to run", file=sys.stderr)
        return 0
    for peer in skipped:
        print(f"corpus.py: {peer} is not installed: skipped", file=sys.stderr)
    methods = ["surfwbn", *peers]
    info = _common.machine()
    _warm_up()
    rows = []
    for path in paths:
        for row in run_mesh(path, n, methods):
            rows.append(row)
            print(
                f"  {row['mesh']:<24} {row['method']:<8} {row['seconds']:7.2f} s  "
                f"δ_min {row['delta_min']:.3f}  δ_avg {row['delta_avg']:.3f}  cv {row['capacity_cv']:.3f}",
                file=sys.stderr,
            )
    worst = worst_first(rows)
    table = markdown(rows, worst, skipped)
    print(table)
    stem = "corpus_quick" if args.quick else "corpus"
    title = __doc__.splitlines()[0].rstrip(".") + (" (quick)" if args.quick else "")
    data = {"n": n, "methods": methods, "skipped": skipped, "worst": worst, "rows": rows}
    _common.write_results(args.out_dir / f"{stem}.json", title, data, table, info)
    return 0


if __name__ == "__main__":
    sys.exit(main())
