import dataclasses

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

import surfwbn
from data_gen.meshes import folded_sheet, ramp_square, sphere
from surfwbn.analysis import hex_spacing, spacing_stats
from surfwbn.cli import main
from surfwbn.exchange import load_samples
from surfwbn.mesh.surface import make_surface
from surfwbn.sampler import SamplerConfig, prepare
from surfwbn.transport.cost import euclidean_cost, neighbour_table
from surfwbn.transport.geodesic import geodesic_table, surface_graph
from surfwbn.transport.geodesic_cost import geodesic_cost
from surfwbn.transport.quadrature import surface_quadrature


def _graph_distances(surface, m, sources, limit):
    quadrature = surface_quadrature(surface, m)
    graph = surface_graph(surface, quadrature)
    return quadrature, dijkstra(graph.adjacency, indices=sources, limit=limit)


def test_sphere_graph_distances_match_great_circles():
    surface = make_surface(*sphere(1.0, 4))
    quadrature, along = _graph_distances(surface, 3000, np.arange(0, 3000, 300), 0.6)
    unit = quadrature.points / np.linalg.norm(quadrature.points, axis=1, keepdims=True)
    sources = np.arange(0, 3000, 300)[: len(along)]
    arc = np.arccos(np.clip(unit[sources] @ unit.T, -1, 1))
    near = (arc > 2 * quadrature.spacing) & (arc < 0.5)
    ratio = along[near] / arc[near]
    # graph paths run along chords of the inscribed mesh: never much shorter, a few % longer
    assert ratio.min() > 0.995
    assert np.median(ratio) < 1.02 and ratio.max() < 1.08
    assert np.isfinite(along[near]).all()


def test_plane_geodesic_costs_equal_euclidean_costs():
    vertices, faces, _ = ramp_square(resolution=6)
    surface = make_surface(vertices, faces)
    problem = prepare(surface, 300, SamplerConfig(metric="geodesic"))
    table, measure = problem.geodesic, problem.measures[0]
    samples = np.random.default_rng(0).random((300, 3)) * [1, 1, 0]
    pairs = neighbour_table(samples, problem.quadrature.points, measure.radius)
    chord = euclidean_cost(pairs, samples, problem.quadrature.points, measure.radius)
    normals = np.tile([0.0, 0.0, 1.0], (300, 1))
    along = geodesic_cost(table, chord, samples, normals)
    np.testing.assert_array_equal(along.cost.cost, chord.cost)
    assert not along.stretched.any()


def test_folded_sheet_distances_go_round_the_fold():
    gap = 0.05
    surface = make_surface(*folded_sheet(gap=gap, resolution=24))
    quadrature = surface_quadrature(surface, 4000)
    points = quadrature.points
    search = 0.15
    table = geodesic_table(surface, quadrature, search)
    lower = np.flatnonzero((points[:, 2] < 1e-9) & (points[:, 0] < 1) & (np.abs(points[:, 1] - 0.5) < 0.2))
    upper = np.flatnonzero((points[:, 2] > gap - 1e-9) & (points[:, 0] < 1))
    a, j = np.meshgrid(lower, upper, indexing="ij")
    a, j = a.ravel(), j.ravel()
    chord = np.linalg.norm(points[a] - points[j], axis=1)
    within = chord <= table.reach
    a, j, chord = a[within], j[within], chord[within]
    hit, position = table.lookup(a, j)
    # every pair across the gap is an exception: its distance along the surface is longer
    assert hit.all()
    along = table.distance[position]
    exact = np.hypot((1 - points[a, 0]) + (1 - points[j, 0]) + np.pi * gap / 2, points[a, 1] - points[j, 1])
    reachable = exact < 0.8 * table.limit
    assert reachable.sum() > 100 and (~reachable).sum() > 100
    ratio = along[reachable] / exact[reachable]
    assert 0.97 < np.median(ratio) < 1.05 and ratio.min() > 0.9 and ratio.max() < 1.12
    # pairs facing each other far from the fold are not connected within reach
    np.testing.assert_allclose(along[exact > 1.2 * table.limit], table.limit)


def test_samples_on_two_close_components_stay_apart():
    # two parallel squares (areas 1 and 1/2) a third of the sample spacing apart: geodesic
    # costs never connect them, so each gets its share and is blue noise on its own
    v0, f0, _ = ramp_square(resolution=4)
    v1 = v0 * [1.0, 0.5, 1.0]
    n = 300
    gap = hex_spacing(1.5, n) / 3
    surface = make_surface(np.vstack([v0, v1 + [0, 0, gap]]), np.vstack([f0, f0 + len(v0)]))
    result = surfwbn.sample(surface, n, seed=0, metric="geodesic")
    upper = result.points[:, 2] > gap / 2
    assert abs(upper.sum() - n / 3) <= 2
    # nor does the final separation push samples of one square away from the other's
    assert spacing_stats(result.points, 1.5).delta_min < 0.5
    for part, area in ((upper, 0.5), (~upper, 1.0)):
        points = result.points[part]
        d_hex = hex_spacing(area, len(points))
        width = 0.5 if area == 0.5 else 1.0
        inner = (points[:, 0] > d_hex) & (points[:, 0] < 1 - d_hex) & (points[:, 1] > d_hex)
        inner &= points[:, 1] < width - d_hex
        stats = spacing_stats(points, area, mask=inner)
        assert stats.delta_min >= 0.7, stats
    # Euclidean costs let the two squares repel each other through the gap
    euclidean = surfwbn.sample(surface, n, seed=0, crease_correction=False, min_distance=None)
    upper = euclidean.points[:, 2] > gap / 2
    points = euclidean.points[upper]
    assert spacing_stats(points, 0.5).delta_min < 0.5


def test_geodesic_metric_from_the_command_line(tmp_path, capsys):
    mesh = tmp_path / "sheet.obj"
    from data_gen.meshes import write_mesh

    write_mesh(mesh, *folded_sheet(gap=0.05, resolution=8))
    out = tmp_path / "out.npz"
    assert (
        main(
            [
                "sample",
                str(mesh),
                "-n",
                "100",
                "-o",
                str(out),
                "-q",
                "--metric",
                "geodesic",
                "--max-iter",
                "5",
            ]
        )
        == 0
    )
    samples = load_samples(out)
    assert samples.points.shape == (100, 3) and samples.settings["metric"] == "geodesic"


def test_unknown_metric_is_rejected(tmp_path, capsys):
    with pytest.raises(ValueError, match="metric must be one of euclidean, geodesic, got 'manhattan'"):
        SamplerConfig(metric="manhattan")
    with pytest.raises(ValueError, match="metric must be one of"):
        surfwbn.sample(surfwbn.unit_square(), 10, metric="cosine")
    out = tmp_path / "out.npz"
    with pytest.raises(SystemExit) as exit_info:
        main(["sample", "--square", "-n", "10", "-o", str(out), "--metric", "manhattan"])
    assert exit_info.value.code == 2
    assert "invalid choice: 'manhattan'" in capsys.readouterr().err
    assert not out.exists()


def test_geodesic_costs_need_faces():
    surface = make_surface(*sphere(1.0, 1))
    quadrature = surface_quadrature(surface, 200)
    points_only = dataclasses.replace(surface, faces=None)
    with pytest.raises(ValueError, match="geodesic costs need a triangle mesh"):
        geodesic_table(points_only, quadrature, 0.3)


def _side_stats(points, side, area=1.0):
    # spacing on one side of a unit sheet, neighbours on that side only, away from its
    # border by one spacing (the border of an open sheet is not blue noise either)
    side_points = points[side]
    d_hex = hex_spacing(area, len(side_points))
    inner = np.all((side_points[:, :2] > d_hex) & (side_points[:, :2] < 1 - d_hex), axis=1)
    return spacing_stats(side_points, area, mask=inner)


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["folded sheet", "thin shell"])
def test_two_sides_closer_than_the_spacing_are_blue_noise_each(shape):
    from data_gen.meshes import thin_shell

    n, gap = 1000, 0.02  # the gap is 0.41 of the spacing
    made = folded_sheet(gap=gap, resolution=64) if shape == "folded sheet" else thin_shell(thickness=gap)
    surface = make_surface(*made)
    assert gap < 0.5 * hex_spacing(surface.area, n)
    runs = {
        "geodesic": surfwbn.sample(surface, n, seed=0, metric="geodesic"),
        # the transport's own spacing: the final separation would push the two sides
        # apart through the gap, which is what these runs show the costs doing
        "euclidean": surfwbn.sample(surface, n, seed=0, min_distance=None),
        "straight": surfwbn.sample(surface, n, seed=0, crease_correction=False, min_distance=None),
    }
    stats = {}
    for name, result in runs.items():
        points = result.points
        flat = points[:, 0] <= 1
        sides = (flat & (points[:, 2] < 1e-9), flat & (points[:, 2] > gap - 1e-9))
        stats[name] = [(_side_stats(points, side), side.sum()) for side in sides]
    for side_stats, count in stats["geodesic"]:
        assert side_stats.delta_min >= 0.7 and side_stats.p01 >= 0.75 and side_stats.delta_avg >= 0.87
        # each side keeps its share of the samples (its area over the total)
        assert abs(count - n / surface.area) <= 0.02 * n
    for (geo, _), (straight, _) in zip(stats["geodesic"], stats["straight"], strict=True):
        # straight-line costs make the two sides repel each other through the gap
        assert straight.delta_min < geo.delta_min - 0.15 and straight.delta_avg < geo.delta_avg - 0.05
    # the crease correction (opposite normals: costs doubled) removes most of the
    # interference: each side's delta_avg within 0.02 of the geodesic one, far above the
    # straight line's (measured: 0.879-0.887 against 0.883-0.898 and 0.60-0.73)
    for (geo, _), (euclid, _), (straight, _) in zip(
        stats["geodesic"], stats["euclidean"], stats["straight"], strict=True
    ):
        assert euclid.delta_avg >= geo.delta_avg - 0.02 and euclid.delta_avg > straight.delta_avg + 0.1


@pytest.mark.slow
@pytest.mark.parametrize("name", ["bunny", "spot"])
def test_geodesic_and_euclidean_agree_on_smooth_meshes(name, request):
    # means over three seeds: delta_min is one pair's distance and scatters by 0.05 from
    # seed to seed within one metric, more than the metrics differ
    surface = request.getfixturevalue(name)
    fields = ("delta_min", "delta_avg", "p01", "p05")
    means = {}
    for metric in ("euclidean", "geodesic"):
        runs = [
            spacing_stats(surfwbn.sample(surface, 5000, seed=seed, metric=metric).points, surface.area)
            for seed in (0, 1, 2)
        ]
        means[metric] = {field: np.mean([getattr(run, field) for run in runs]) for field in fields}
    # delta_min too: the closest pairs (on the two sides of spot's thin parts, which the
    # crease correction only approximates) are pushed apart at the end under both metrics
    for field in fields:
        assert abs(means["geodesic"][field] - means["euclidean"][field]) <= 0.02, field
