"""Poisson reconstruction of noisy scans: raw scan, voxel-downsampled scan, WBN samples.

For the bunny and spot, scans of 40,000 points with Gaussian noise of 0.5 % and 1 % of the
bounding-box diagonal (``data_gen.scans``, seed 0) are reconstructed three ways with the
same screened Poisson reconstruction and trimming (:func:`surfwbn.apps.reconstruction.
poisson_reconstruct`): from the raw scan (open3d normals), from an open3d voxel
downsampling of about n points (normals estimated on it), and from n WBN samples (normals
of the MLS surface). Against the ground-truth mesh, with 100,000 area-uniform points on
each surface: two-sided Chamfer distance (mean of the two mean nearest distances) and
Hausdorff distance, both over the diagonal, and normal consistency (mean |n . n_true| at
the nearest true point). Prints a table and writes it with the JSON to
``benchmarks/results/bench_reconstruct.json`` and ``.md`` (``--out``).

    python benchmarks/bench_reconstruct.py [--meshes DIR] [-n 4000] [--points 40000] [--out FILE]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import _common
import numpy as np


def _compare(vertices, faces, truth, diagonal: float) -> dict:
    import trimesh

    rec = trimesh.Trimesh(vertices, faces, process=False)
    true = trimesh.Trimesh(truth.vertices, truth.faces, process=False)
    rec_points, rec_face = trimesh.sample.sample_surface(rec, 100_000, seed=1)
    true_points, _ = trimesh.sample.sample_surface(true, 100_000, seed=2)
    _, to_true, true_face = trimesh.proximity.closest_point(true, rec_points)
    _, to_rec, _ = trimesh.proximity.closest_point(rec, true_points)
    consistency = np.abs(np.einsum("ij,ij->i", rec.face_normals[rec_face], true.face_normals[true_face]))
    return {
        "chamfer": float(0.5 * (to_true.mean() + to_rec.mean()) / diagonal),
        "hausdorff": float(max(to_true.max(), to_rec.max()) / diagonal),
        "normal_consistency": float(consistency.mean()),
    }


def _voxel_cloud(points: np.ndarray, n: int) -> np.ndarray:
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    low, high = 1e-6, float(np.linalg.norm(np.ptp(points, axis=0)))
    for _ in range(40):  # bisection on the voxel size for about n points
        size = np.sqrt(low * high)
        count = len(cloud.voxel_down_sample(size).points)
        if abs(count - n) <= 0.02 * n:
            break
        low, high = (size, high) if count > n else (low, size)
    return np.asarray(cloud.voxel_down_sample(size).points)


def main() -> int:
    from data_gen.scans import make_scan
    from surfwbn.apps.reconstruction import poisson_reconstruct
    from surfwbn.exchange import bundled_mesh_path, load_surface
    from surfwbn.pointcloud import estimate_normals, make_point_surface
    from surfwbn.sampler import sample_surface

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=Path, default=_common.shared_meshes_dir())
    parser.add_argument("-n", type=int, default=4000)
    parser.add_argument("--points", type=int, default=40000)
    parser.add_argument("--out", type=Path, default=_common.RESULTS / "bench_reconstruct.json")
    args = parser.parse_args()
    info = _common.machine()
    meshes = {"spot": load_surface(bundled_mesh_path())}
    bunny = _common.find_mesh(args.meshes, "stanford-bunny.obj")
    if bunny is not None:
        meshes["bunny"] = load_surface(bunny)
    rows = []
    for name, truth in meshes.items():
        diagonal = float(np.linalg.norm(np.ptp(truth.vertices, axis=0)))
        for noise in (0.005, 0.01):
            scan = make_scan(truth.vertices, truth.faces, args.points, noise=noise, seed=0)
            start = time.perf_counter()
            cloud = make_point_surface(scan.points)
            normals_seconds = time.perf_counter() - start
            start = time.perf_counter()
            samples = sample_surface(cloud, args.n, seed=0)
            sampling_seconds = time.perf_counter() - start
            voxel = _voxel_cloud(cloud.points, args.n)
            inputs = {
                "raw scan": (cloud.points, cloud.normals),
                "voxel": (voxel, estimate_normals(voxel)),
                "wbn": (samples.points, samples.normals),
            }
            for method, (points, normals) in inputs.items():
                mesh = poisson_reconstruct(points, normals)
                row = dict(mesh=name, noise=noise, method=method, points=len(points))
                row.update(_compare(mesh.vertices, mesh.faces, truth, diagonal))
                row.update(
                    components=mesh.components,
                    raw_components=mesh.raw_components,
                    watertight=mesh.watertight,
                    poisson_seconds=mesh.seconds["poisson"],
                )
                if method == "wbn":
                    row.update(normals_seconds=normals_seconds, sampling_seconds=sampling_seconds)
                rows.append(row)
    lines = [
        "| mesh | σ | input | points | Chamfer | Hausdorff | normal cons. | pieces (raw) | watertight |",
        "|" + "---|" * 9,
    ]
    for row in rows:
        lines.append(
            f"| {row['mesh']} | {row['noise']:.3f} | {row['method']} | {row['points']} | "
            f"{row['chamfer']:.5f} | {row['hausdorff']:.4f} | {row['normal_consistency']:.4f} | "
            f"{row['components']} ({row['raw_components']}) | {row['watertight']} |"
        )
    table = "\n".join(lines)
    print(table)
    title = "Poisson reconstruction of noisy scans: raw scan, voxel cloud, WBN samples"
    _common.write_results(args.out, title, {"rows": rows}, table, info)
    return 0


if __name__ == "__main__":
    sys.exit(main())
