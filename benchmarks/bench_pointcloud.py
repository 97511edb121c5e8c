"""Point-cloud sampling against mesh sampling of the same surface.

For each mesh, a scan is drawn with ``data_gen.scans`` (ten times denser on one half, or
with Gaussian noise; the bunny's uneven scan also at four times the points), sampled in
point-cloud mode, and compared with mesh-mode sampling at the same n: capacity cv against
the true mesh (nearest-sample assignment of a dense exact-area refinement), over the whole
surface and away from the mesh's open borders, the holes found in the scan, the samples'
distance to the true mesh over d_hex, delta_min / delta_avg, the share of the sparse
half's true area its cells' pieces cover (by the nearest face), and the times of reading
the cloud (normals, outliers, areas) and of sampling. ``--density subsample`` draws the
step as a random subsample of a uniform scan, ``--corpus NAME`` adds a corpus mesh (its file name) and
``--uneven-only`` leaves out the noisy and the denser scans. Prints a table and writes it
with the JSON to ``benchmarks/results/bench_pointcloud.json`` and ``.md`` (``--out``).

    python benchmarks/bench_pointcloud.py [--meshes DIR] [-n 2000] [--points 40000]
        [--density step|subsample] [--corpus NAME] [--uneven-only] [--out FILE]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import _common
import numpy as np


def _border_points(surface) -> np.ndarray:
    import trimesh

    mesh = trimesh.Trimesh(surface.vertices, surface.faces, process=False)
    edges, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    ends = mesh.vertices[edges[counts == 1]]
    along = np.linspace(0, 1, 10)[:, None, None]
    return (ends[None, :, 0] * (1 - along) + ends[None, :, 1] * along).reshape(-1, 3)


def _quality(points: np.ndarray, surface) -> dict:
    import trimesh
    from scipy.spatial import cKDTree

    from surfwbn.analysis import hex_spacing, spacing_stats
    from surfwbn.mesh.surface import refine

    n = len(points)
    d_hex = hex_spacing(surface.area, n)
    pieces = refine(surface, np.sqrt(surface.area / (150 * n)))
    _, owner = cKDTree(points).query(pieces.centroids)
    captured = np.bincount(owner, weights=pieces.areas, minlength=n)
    border = _border_points(surface)
    inner = cKDTree(border).query(points)[0] > 1.5 * d_hex if len(border) else np.ones(n, dtype=bool)
    mesh = trimesh.Trimesh(surface.vertices, surface.faces, process=False)
    _, distance, _ = trimesh.proximity.closest_point(mesh, points)
    stats = spacing_stats(points, surface.area)
    return {
        "capacity_cv": float(captured.std() / captured.mean()),
        "capacity_cv_inner": float(captured[inner].std() / captured[inner].mean()),
        "distance_mean": float(distance.mean() / d_hex),
        "distance_p99": float(np.percentile(distance, 99) / d_hex),
        "distance_raw_mean": float(distance.mean()),
        "delta_min": stats.delta_min,
        "delta_avg": stats.delta_avg,
    }


def _sparse_share(cloud, surface) -> float:
    # the area of the cloud's cells' pieces on the sparse half (by the face of the nearest
    # piece of a fine exact partition of the mesh) over that half's true area
    from scipy.spatial import cKDTree

    from data_gen.scans import dense_faces
    from surfwbn.mesh.surface import refine
    from surfwbn.pointcloud import voronoi_pieces

    dense = dense_faces(surface.vertices, surface.faces)
    pieces = voronoi_pieces(
        cloud.points, cloud.normals, cloud.tree, noise=cloud.noise_ratio, holes=cloud.holes
    )
    fine = refine(surface, np.sqrt(surface.area / 200000))
    on_dense = dense[fine.parent_face[cKDTree(fine.centroids).query(pieces.centroids)[1]]]
    return float(pieces.areas[~on_dense].sum() / surface.face_areas[~dense].sum())


def _cases(meshes: dict, points: int, density: str, uneven_only: bool) -> list:
    cases = [
        (name, f"10x denser half ({density})", points, {"density_ratio": 10.0, "density": density})
        for name in meshes
    ]
    if "bunny" in meshes and not uneven_only:
        # four times the points: the sparse half resolves the rims of the bunny's holes
        cases.append(("bunny", "10x denser half", 4 * points, {"density_ratio": 10.0}))
        cases.append(("bunny", "noise 0.5 %", points, {"noise": 0.005}))
    return cases


def main() -> int:
    import trimesh

    from data_gen.scans import make_scan
    from data_gen.shared import corpus_dir
    from surfwbn.exchange import bundled_mesh_path, load_surface
    from surfwbn.mesh.surface import make_surface
    from surfwbn.pointcloud import make_point_surface
    from surfwbn.sampler import sample_surface

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=Path, default=_common.shared_meshes_dir())
    parser.add_argument("-n", type=int, default=2000)
    parser.add_argument("--points", type=int, default=40000)
    parser.add_argument("--density", choices=("step", "subsample"), default="step")
    parser.add_argument("--corpus", action="append", default=[], help="a corpus mesh to add (repeatable)")
    parser.add_argument("--uneven-only", action="store_true")
    parser.add_argument("--out", type=Path, default=_common.RESULTS / "bench_pointcloud.json")
    args = parser.parse_args()
    info = _common.machine()
    sphere = trimesh.creation.icosphere(subdivisions=6)
    meshes = {
        "sphere": make_surface(sphere.vertices, sphere.faces),
        "spot": load_surface(bundled_mesh_path()),
    }
    bunny = _common.find_mesh(args.meshes, "stanford-bunny.obj")
    if bunny is not None:
        meshes["bunny"] = load_surface(bunny)
    for name in args.corpus:
        path = _common.find_mesh(corpus_dir(), name)
        if path is None:
            have = sorted(p.name for p in corpus_dir().iterdir()) if corpus_dir() is not None else []
            parser.error(f"--corpus {name}: no such corpus mesh (have: {', '.join(have) or 'no corpus'})")
        meshes[Path(name).stem] = load_surface(path)
    cases = _cases(meshes, args.points, args.density, args.uneven_only)
    rows = []
    mesh_quality = {}
    for name, kind, points, options in cases:
        surface = meshes[name]
        if name not in mesh_quality:
            start = time.perf_counter()
            result = sample_surface(surface, args.n, seed=0)
            mesh_quality[name] = dict(_quality(result.points, surface), seconds=time.perf_counter() - start)
        scan = make_scan(surface.vertices, surface.faces, points, seed=1, **options)
        start = time.perf_counter()
        cloud = make_point_surface(scan.points)
        read_seconds = time.perf_counter() - start
        start = time.perf_counter()
        result = sample_surface(cloud, args.n, seed=0)
        seconds = time.perf_counter() - start
        row = dict(mesh=name, scan=kind, n=args.n, points=points, neighbours=cloud.neighbours)
        row.update(holes=cloud.holes.holes, sparse_share=_sparse_share(cloud, surface))
        row.update(cloud=_quality(result.points, surface), mesh_mode=mesh_quality[name])
        row.update(read_seconds=read_seconds, sample_seconds=seconds, iterations=result.iterations)
        if options.get("noise"):
            row["scan_distance_mean"] = float(
                trimesh.proximity.closest_point(
                    trimesh.Trimesh(surface.vertices, surface.faces, process=False), scan.points
                )[1].mean()
            )
        rows.append(row)
    lines = [
        "| mesh | scan | points | holes | sparse half's area | cloud cap cv (inner) | mesh cap cv (inner) "
        "| dist / d_hex mean, p99 | cloud δmin / δavg | read s | sample s |",
        "|" + "---|" * 11,
    ]
    for row in rows:
        c, m = row["cloud"], row["mesh_mode"]
        extra = ""
        if "scan_distance_mean" in row:
            extra = f" ({c['distance_raw_mean'] / row['scan_distance_mean']:.2f} × the scan's)"
        lines.append(
            f"| {row['mesh']} | {row['scan']} | {row['points']} | {row['holes']} | "
            f"{row['sparse_share']:.3f} | "
            f"{c['capacity_cv']:.3f} ({c['capacity_cv_inner']:.3f}) | "
            f"{m['capacity_cv']:.3f} ({m['capacity_cv_inner']:.3f}) | "
            f"{c['distance_mean']:.3f}, {c['distance_p99']:.3f}{extra} | "
            f"{c['delta_min']:.3f} / {c['delta_avg']:.3f} | "
            f"{row['read_seconds']:.1f} | {row['sample_seconds']:.1f} |"
        )
    table = "\n".join(lines)
    print(table)
    title = "Point clouds: scans sampled as clouds against their meshes"
    _common.write_results(args.out, title, {"rows": rows}, table, info)
    return 0


if __name__ == "__main__":
    sys.exit(main())
