"""Poisson reconstruction of noisy scans: Open3D's own, raw scan, voxel-downsampled scan, WBN samples.

For the bunny and spot, scans of 40,000 points with Gaussian noise of 0.5 % and 1 % of the
bounding-box diagonal (``data_gen.scans``, seed 0) are reconstructed four ways. ``open3d``
is Open3D's pipeline on the raw scan as its documentation gives it: normals from 30
neighbours oriented over their tangent planes, screened Poisson at the same depth, and the
vertices below the 1 % quantile of the Poisson density removed. The three others share
surfwbn's screened Poisson and trimming (:func:`surfwbn.apps.reconstruction.
poisson_reconstruct`): from the raw scan (the point surface's normals), from an open3d
voxel downsampling of about n points (normals estimated on it), and from n WBN samples
(normals of the MLS surface) with the settings of ``surfwbn reconstruct`` (``--quality
fast``). Against the ground-truth
mesh, with 100,000 area-uniform points on each surface: two-sided Chamfer distance (mean
of the two mean nearest distances), Hausdorff distance and the 99th percentile of the
distance from the truth to the reconstruction (where a tear leaves the truth uncovered),
all over the diagonal; normal consistency (mean |n . n_true| at the nearest true point);
the input normals that point into the shape (against the nearest true face's); the
boundary loops and, of those, the tears: loops farther than 2 % of the diagonal from
every border of the truth (the bunny's base has holes, spot none). The time is the whole
path from the scan's points, normals included; the ratio is to Open3D's in the same
process. Prints a table and writes it with the JSON to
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
from scipy.spatial import cKDTree


def _compare(vertices, faces, truth, diagonal: float) -> dict:
    import trimesh

    rec = trimesh.Trimesh(vertices, faces, process=False)
    true = trimesh.Trimesh(truth.vertices, truth.faces, process=False)
    rec_points, rec_face = trimesh.sample.sample_surface(rec, 100_000, seed=1)
    true_points, _ = trimesh.sample.sample_surface(true, 100_000, seed=2)
    _, to_true, true_face = trimesh.proximity.closest_point(true, rec_points)
    _, to_rec, _ = trimesh.proximity.closest_point(rec, true_points)
    consistency = np.abs(np.einsum("ij,ij->i", rec.face_normals[rec_face], true.face_normals[true_face]))
    loops = _boundary_loops(rec)
    border = _border_points(true)
    tears = [
        loop
        for loop in loops
        if border is None or cKDTree(border).query(loop)[0].min() > _TEAR_DISTANCE * diagonal
    ]
    return {
        "chamfer": float(0.5 * (to_true.mean() + to_rec.mean()) / diagonal),
        "hausdorff": float(max(to_true.max(), to_rec.max()) / diagonal),
        "uncovered_p99": float(np.percentile(to_rec, 99) / diagonal),
        "normal_consistency": float(consistency.mean()),
        "loops": len(loops),
        "tears": len(tears),
    }


#: A boundary loop of a reconstruction farther than this share of the diagonal from every
#: border of the truth is a tear, not one of the truth's own holes.
_TEAR_DISTANCE = 0.02


def _boundary_loops(mesh) -> list[np.ndarray]:
    # the vertices of each connected set of boundary edges (edges of one face)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    edges, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    border = edges[counts == 1]
    if not len(border):
        return []
    n = len(mesh.vertices)
    graph = coo_matrix((np.ones(len(border)), (border[:, 0], border[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    on = np.unique(border)
    return [mesh.vertices[on[label[on] == value]] for value in np.unique(label[on])]


def _border_points(mesh) -> np.ndarray | None:
    loops = _boundary_loops(mesh)
    return np.vstack(loops) if loops else None


def _inward_normals(points: np.ndarray, normals: np.ndarray, truth) -> int:
    # input normals that point into the shape: against the nearest true face's normal
    import trimesh

    true = trimesh.Trimesh(truth.vertices, truth.faces, process=False)
    _, _, face = trimesh.proximity.closest_point(true, points)
    return int((np.einsum("ij,ij->i", normals, true.face_normals[face]) < 0).sum())


def _open3d_pipeline(points: np.ndarray, depth: int):
    # Open3D's documented reconstruction: normals, orientation, Poisson, density quantile
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=30))
    cloud.orient_normals_consistent_tangent_plane(30)
    normals = np.asarray(cloud.normals).copy()
    mesh, density = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(cloud, depth=depth)
    density = np.asarray(density)
    mesh.remove_vertices_by_mask(density < np.quantile(density, 0.01))
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles), normals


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
    from surfwbn.apps.presets import RECONSTRUCTION_QUALITY
    from surfwbn.apps.reconstruction import poisson_reconstruct
    from surfwbn.exchange import bundled_mesh_path, load_surface
    from surfwbn.pointcloud import estimate_normals, make_point_surface
    from surfwbn.sampler import QUALITIES, sample_surface

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=Path, default=_common.shared_meshes_dir())
    parser.add_argument("-n", type=int, default=4000)
    parser.add_argument("--points", type=int, default=40000)
    parser.add_argument("--noise", default="0.005,0.01", help="noise levels, comma-separated")
    parser.add_argument("--depth", type=int, default=8)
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
        for noise in (float(value) for value in args.noise.split(",")):
            scan = make_scan(truth.vertices, truth.faces, args.points, noise=noise, seed=0)
            start = time.perf_counter()
            vertices, faces, open3d_normals = _open3d_pipeline(scan.points, args.depth)
            open3d_seconds = time.perf_counter() - start
            row = dict(
                mesh=name, noise=noise, method="open3d", points=len(scan.points), seconds=open3d_seconds
            )
            row.update(_compare(vertices, faces, truth, diagonal))
            row.update(inward_normals=_inward_normals(scan.points, open3d_normals, truth))
            rows.append(row)
            start = time.perf_counter()
            cloud = make_point_surface(scan.points)
            cloud_seconds = time.perf_counter() - start
            start = time.perf_counter()
            samples = sample_surface(cloud, args.n, QUALITIES[RECONSTRUCTION_QUALITY], seed=0)
            sampling_seconds = time.perf_counter() - start
            start = time.perf_counter()
            voxel = _voxel_cloud(cloud.points, args.n)
            voxel = (voxel, estimate_normals(voxel))
            voxel_seconds = time.perf_counter() - start
            inputs = {
                "raw scan": ((cloud.points, cloud.normals), cloud_seconds),
                "voxel": (voxel, voxel_seconds),
                "wbn": ((samples.points, samples.normals), cloud_seconds + sampling_seconds),
            }
            for method, ((points, normals), before) in inputs.items():
                mesh = poisson_reconstruct(points, normals, depth=args.depth)
                row = dict(mesh=name, noise=noise, method=method, points=len(points))
                row.update(_compare(mesh.vertices, mesh.faces, truth, diagonal))
                row.update(
                    inward_normals=_inward_normals(points, normals, truth),
                    components=mesh.components,
                    raw_components=mesh.raw_components,
                    watertight=mesh.watertight,
                    poisson_seconds=mesh.seconds["poisson"],
                    seconds=before + mesh.seconds["poisson"] + mesh.seconds["trim"],
                )
                if method == "wbn":
                    row.update(cloud_seconds=cloud_seconds, sampling_seconds=sampling_seconds)
                rows.append(row)
            for row in rows[-4:]:
                row["x_open3d"] = row["seconds"] / open3d_seconds
            print(_table(rows[-4:]), flush=True)
    table = _table(rows)
    print(table)
    title = "Poisson reconstruction of noisy scans: Open3D's pipeline, raw scan, voxel cloud, WBN samples"
    _common.write_results(args.out, title, {"rows": rows}, table, info)
    return 0


def _table(rows: list[dict]) -> str:
    lines = [
        "| mesh | σ | input | points | inward normals | Chamfer | Hausdorff | uncovered p99 | normal cons. "
        "| loops (tears) | time (s) | × open3d |",
        "|" + "---|" * 12,
    ]
    for row in rows:
        lines.append(
            f"| {row['mesh']} | {row['noise']:.3f} | {row['method']} | {row['points']} | "
            f"{row['inward_normals']} | {row['chamfer']:.5f} | {row['hausdorff']:.4f} | "
            f"{row['uncovered_p99']:.4f} | {row['normal_consistency']:.4f} | "
            f"{row['loops']} ({row['tears']}) | "
            f"{row['seconds']:.1f} | {row['x_open3d']:.2f} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
