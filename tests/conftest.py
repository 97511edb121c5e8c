"""Shared fixtures: the meshes of the shared data folder (skipped where it is absent)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from data_gen.shared import shared_meshes_dir

# the shared test meshes' folder, None where the checkout has no shared data beside it
SHARED_MESHES = shared_meshes_dir()


def shared_mesh(name: str) -> Path:
    """Path of a mesh in the shared data folder; skips the test when it is not there."""
    if SHARED_MESHES is None or not (SHARED_MESHES / name).is_file():
        pytest.skip(f"shared mesh {name} not available")
    return SHARED_MESHES / name


@pytest.fixture(scope="session")
def bunny():
    from surfwbn.exchange import load_surface

    return load_surface(shared_mesh("stanford-bunny.obj"))


@pytest.fixture(scope="session")
def spot():
    from surfwbn.exchange import bundled_mesh_path, load_surface

    return load_surface(bundled_mesh_path())


def dense_capacity(result_points: np.ndarray, surface, per_sample: int = 150):
    """Capacity statistics of samples against a dense exact-area refinement of the surface."""
    from surfwbn.analysis import capacity_stats
    from surfwbn.mesh.surface import refine

    pieces = refine(surface, np.sqrt(surface.area / (per_sample * len(result_points))))
    return capacity_stats(result_points, pieces.centroids, pieces.areas)


def distance_to_mesh(surface, points: np.ndarray) -> np.ndarray:
    """Exact distance of points to the surface (trimesh's closest point, independent of ours)."""
    import trimesh

    mesh = trimesh.Trimesh(surface.vertices, surface.faces, process=False)
    _, distance, _ = trimesh.proximity.closest_point(mesh, points)
    return distance


def pixels_near(image: np.ndarray, colour: np.ndarray, tolerance: int) -> int:
    """Pixels of an RGB image within ``tolerance`` of ``colour`` in every channel."""
    return int((np.abs(image.astype(int) - colour.astype(int)).max(axis=-1) <= tolerance).sum())
