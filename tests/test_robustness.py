"""Meshes far from the origin, at any scale, with degenerate, needle or flipped faces; runs
that end far from their tolerance; requests beyond the memory available.

The property test feeds random small meshes to ``surfwbn.sample``: each run gives exactly n
finite samples on the surface or fails with one of the package's input errors, a
``ValueError`` or ``TypeError`` with a message (the two the command line turns into one line);
any other exception is a bug.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import surfwbn
from surfwbn.exchange import bundled_mesh_path, load_surface
from surfwbn.mesh.surface import DEGENERATE_AREA, flipped_edges, make_surface, piece_count, refine
from surfwbn.sampler import SamplerConfig, SamplingWarning, memory_estimate, preparation, prepare
from surfwbn.sampler import memory as memory_module

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def spot():
    return load_surface(bundled_mesh_path())


def _quality(points, surface) -> dict:
    # the spacing statistics of benchmarks/run_all.py, in the input's coordinates
    sys.path.insert(0, str(BENCHMARKS))
    try:
        from run_all import quality
    finally:
        sys.path.remove(str(BENCHMARKS))
    return quality(points, surface)


def _moved(surface, *, offset: float = 0.0, scale: float = 1.0):
    return make_surface(surface.vertices * scale + offset, surface.faces)


def _distance_to_mesh(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    # (n,) distance of each point to the nearest triangle, all computed about the mesh's centre
    import trimesh

    centre = 0.5 * (vertices[faces].min(axis=(0, 1)) + vertices[faces].max(axis=(0, 1)))
    triangles = (vertices - centre)[faces]
    local = points - centre
    pairs = np.repeat(local, len(triangles), axis=0)
    closest = trimesh.triangles.closest_point(np.tile(triangles, (len(local), 1, 1)), pairs)
    return np.linalg.norm(closest - pairs, axis=1).reshape(len(local), len(triangles)).min(axis=1)


def _tolerance(vertices: np.ndarray, faces: np.ndarray) -> float:
    # a millionth of the mesh's diagonal, plus the rounding of coordinates this far out
    used = vertices[faces]
    diagonal = float(np.linalg.norm(used.max(axis=(0, 1)) - used.min(axis=(0, 1))))
    return 1e-6 * diagonal + 8 * float(np.spacing(np.abs(used).max()))


# far from the origin and at any scale: the same surface, the same samples' quality


def test_a_mesh_far_from_the_origin_keeps_all_its_faces(spot):
    for offset in (1e6, 1e7, 1e8):
        moved = _moved(spot, offset=offset)
        assert len(moved.faces) == len(spot.faces) and moved.dropped_faces == 0
        assert moved.area == pytest.approx(spot.area, rel=1e-6)
    tiny, huge = _moved(spot, scale=1e-9), _moved(spot, scale=1e9)
    assert len(tiny.faces) == len(huge.faces) == len(spot.faces)
    assert tiny.area == pytest.approx(spot.area * 1e-18, rel=1e-9)


def _same_quality(spot, n: int, max_iter: int | None) -> None:
    reference = _quality(surfwbn.sample(spot, n, seed=0, max_iter=max_iter).points, spot)
    for moved in (
        _moved(spot, offset=1e6),
        _moved(spot, offset=1e8),
        _moved(spot, scale=1e-9),
        _moved(spot, scale=1e9),
    ):
        result = surfwbn.sample(moved, n, seed=0, max_iter=max_iter)
        # samples and normals in the input's coordinates: on the moved mesh, unit normals
        distance = _distance_to_mesh(result.points, moved.vertices, moved.faces)
        assert distance.max() <= _tolerance(moved.vertices, moved.faces)
        np.testing.assert_allclose(np.linalg.norm(result.normals, axis=1), 1, atol=1e-9)
        stats = _quality(result.points, moved)
        for name in ("delta_min", "delta_avg", "capacity_cv"):
            assert stats[name] == pytest.approx(reference[name], abs=0.01), name


def test_translation_and_scale_leave_the_spacing_unchanged(spot):
    _same_quality(spot, 300, 4)


@pytest.mark.slow
def test_translation_and_scale_leave_the_spacing_unchanged_at_2000(spot):
    _same_quality(spot, 2000, None)


def test_a_callable_density_sees_the_input_coordinates(spot):
    moved = _moved(spot, offset=1e6)
    seen = []

    def density(points):
        seen.append(points.copy())
        return np.ones(len(points))

    states = []
    result = surfwbn.sample(moved, 64, seed=0, max_iter=2, density=density, callback=states.append)
    low, high = moved.vertices.min(axis=0), moved.vertices.max(axis=0)
    margin = 0.01 * np.linalg.norm(high - low)
    for points in [*seen, result.points, *(state.points for state in states)]:
        assert np.all(points >= low - margin) and np.all(points <= high + margin)


def test_degenerate_faces_are_counted_and_too_many_refused(spot):
    # two faces of zero area (a repeated vertex, three collinear ones) are dropped and reported
    vertices = np.vstack([spot.vertices, [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]]]) + 1e6
    extra = len(spot.vertices)
    faces = np.vstack([spot.faces, [[0, 0, 1], [extra, extra + 1, extra + 2]]])
    surface = make_surface(vertices, faces)
    assert surface.dropped_faces == 2 and len(surface.faces) == len(spot.faces)
    result = surfwbn.sample(surface, 32, seed=0, max_iter=1)
    assert result.settings()["dropped_faces"] == 2
    # needles thinner than DEGENERATE_AREA of the diagonal hold a fifth of the area: refused
    height = 0.2 * DEGENERATE_AREA
    needles = [[[0, 0, 0], [1, 0, 0], [0.5, height * k, 0]] for k in range(1, 11)]
    small = [[[0, 0, 1], [1e-6, 0, 1], [0, 4e-7, 1]]]
    corners = np.array(needles + small, dtype=np.float64).reshape(-1, 3)
    with pytest.raises(ValueError, match=r"10 degenerate faces hold [0-9.]+ % of the mesh's area"):
        make_surface(corners, np.arange(len(corners)).reshape(-1, 3))


# needles: pieces that follow their length, a memory guard that counts them


def _needle(length: float):
    vertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [length, 0, 1], [length / 2, 1e-9, 1]]
    return make_surface(np.array(vertices, dtype=np.float64), [[0, 1, 2], [0, 2, 3], [4, 5, 6]])


def test_a_needle_is_refined_along_its_length():
    for length in (10.0, 1000.0):
        surface = _needle(length)
        pieces = refine(surface, 0.02)
        assert piece_count(surface, 0.02) == len(pieces.areas)
        on_needle = pieces.parent_face == 2
        # about 2 l / max_edge strips rather than (l / max_edge)^2 lattice triangles
        assert on_needle.sum() <= 3 * length / 0.02
        assert pieces.areas[on_needle].sum() == pytest.approx(surface.face_areas[2], rel=1e-9)
        centroid = pieces.areas[on_needle] @ pieces.centroids[on_needle] / pieces.areas[on_needle].sum()
        np.testing.assert_allclose(centroid, surface.vertices[surface.faces[2]].mean(axis=0), atol=1e-9)
    # an ordinary mesh keeps its lattice
    square = surfwbn.unit_square()
    assert piece_count(square, 0.25) == len(refine(square, 0.25).areas) == 72


def test_a_needle_costs_memory_by_its_length_and_the_guard_counts_it(monkeypatch):
    estimates = [memory_estimate(_needle(length), 1000, SamplerConfig()) for length in (10, 1000, 1e4)]
    assert estimates[1] < 2**30 and estimates[2] < 2 * 2**30
    # the pieces are counted from the faces: a long needle needs more than a short one
    assert estimates[0] < estimates[1] < estimates[2]
    monkeypatch.setattr(memory_module, "_available_memory", lambda: estimates[1] // 2)
    monkeypatch.setattr(preparation, "refine", lambda *args, **kwargs: pytest.fail("refined"))
    with pytest.raises(ValueError, match=r"too many samples for the memory available: n = 1000"):
        prepare(_needle(1000), 1000)


def test_samples_stay_off_a_needle_of_no_area():
    result = surfwbn.sample(_needle(1000), 200, seed=0, max_iter=4)
    assert result.n == 200 and np.all(result.points[:, 2] < 0.5)
    assert result.quadrature_size < 2 * 200 / SamplerConfig().quad_ratio


# doubtful runs warn, requests beyond the memory name their cause


def test_a_run_far_from_its_tolerance_warns():
    with pytest.warns(
        SamplingWarning, match=r"miss their marginals by [0-9.e+-]+ \(tolerance 0.01\): raise eps"
    ):
        result = surfwbn.sample(surfwbn.unit_square(), 200, seed=0, max_iter=3, eps=1e-6)
    assert "marginals" in result.settings()["warnings"][0]


def test_flipped_faces_warn_and_an_oriented_mesh_does_not(spot):
    assert flipped_edges(spot)[0] == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", SamplingWarning)
        assert surfwbn.sample(spot, 64, seed=0, max_iter=2).settings()["warnings"] == []
    faces = spot.faces.copy()
    faces[::2] = faces[::2, ::-1]
    flipped = make_surface(spot.vertices, faces)
    with pytest.warns(SamplingWarning, match=r"inconsistently oriented: \d+ of its \d+ interior edges"):
        result = surfwbn.sample(flipped, 64, seed=0, max_iter=2)
    assert len(result.settings()["warnings"]) == 1


def test_the_command_line_warns_in_one_line(tmp_path, capsys):
    from surfwbn.cli import main

    output = tmp_path / "out.npz"
    assert (
        main(["sample", "--square", "-n", "200", "--eps", "1e-6", "--max-iter", "3", "-q", "-o", str(output)])
        == 0
    )
    lines = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert len(lines) == 1 and lines[0].startswith("surfwbn sample: warning: the last transport plans")


def test_a_huge_eps_is_named_as_the_cause(monkeypatch):
    monkeypatch.setattr(memory_module, "_available_memory", lambda: 2**30)
    with pytest.raises(ValueError, match=r"eps = 1e\+06 is too large for the memory available"):
        prepare(surfwbn.unit_square(), 1000, SamplerConfig(eps=1e6))


def test_reconstruct_refuses_a_huge_n_in_one_line(tmp_path, capsys):
    from surfwbn.cli import main

    output = tmp_path / "big.ply"
    status = main(["reconstruct", str(bundled_mesh_path()), "-n", "1000000000000", "-o", str(output)])
    error = capsys.readouterr().err.strip().splitlines()
    assert status == 1 and not output.exists()
    assert error[-1].startswith("surfwbn reconstruct: error: too many samples for the memory available")


# random small meshes: exactly n samples on the surface, or a ValueError / TypeError


@st.composite
def _meshes(draw):
    # a few vertices on a coarse grid (so duplicates and collinear corners happen), random
    # faces in either orientation, maybe a needle, then moved far out and scaled
    count = draw(st.integers(3, 7))
    grid = st.integers(-2, 2)
    vertices = np.array([[draw(grid), draw(grid), draw(grid)] for _ in range(count)], dtype=np.float64)
    index = st.integers(0, count - 1)
    faces = [[draw(index), draw(index), draw(index)] for _ in range(draw(st.integers(1, 8)))]
    if draw(st.booleans()):
        start = len(vertices)
        length = draw(st.sampled_from([1.0, 30.0, 1000.0]))
        vertices = np.vstack([vertices, [[0, 0, 3], [length, 0, 3], [length / 2, 1e-9, 3]]])
        faces.append([start, start + 1, start + 2])
    scale = draw(st.sampled_from([1e-9, 1e-3, 1.0, 1e3, 1e9]))
    offset = draw(st.sampled_from([0.0, 1e3, 1e6, 1e8]))
    return vertices * scale + offset, np.array(faces)


@pytest.mark.filterwarnings("ignore::surfwbn.sampler.SamplingWarning")
@settings(
    max_examples=60, deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck)
)
@given(mesh=_meshes(), n=st.integers(1, 6))
def test_random_meshes_give_n_samples_on_the_surface_or_an_input_error(mesh, n):
    vertices, faces = mesh
    try:
        surface = make_surface(vertices, faces)
        result = surfwbn.sample(surface, n, seed=0, max_iter=3)
    except (ValueError, TypeError) as error:
        assert str(error)
        event(f"refused: {str(error)[:40]}")
        return
    event("sampled")
    assert result.points.shape == (n, 3) and np.isfinite(result.points).all()
    assert np.isfinite(result.normals).all()
    distance = _distance_to_mesh(result.points, surface.vertices, surface.faces)
    assert distance.max() <= _tolerance(surface.vertices, surface.faces)


def test_the_summary_line_counts_the_dropped_faces(tmp_path, capsys):
    from surfwbn.cli import main

    # a square of two faces and one face of a repeated vertex, a million units out
    mesh = tmp_path / "square.obj"
    corners = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    lines = [f"v {x + 1e6} {y + 1e6} {z + 1e6}" for x, y, z in corners] + ["f 1 2 3", "f 1 3 4", "f 1 1 2"]
    mesh.write_text("\n".join(lines) + "\n")
    output = tmp_path / "out.npz"
    assert main(["sample", str(mesh), "-n", "50", "--max-iter", "2", "-o", str(output)]) == 0
    summary = capsys.readouterr().out.strip().splitlines()[-1]
    assert "1 degenerate faces dropped (0 of the area)" in summary
    samples = np.load(output)
    assert np.all(np.abs(samples["points"][:, :2] - 1e6 - 0.5) <= 0.5 + 1e-6)
