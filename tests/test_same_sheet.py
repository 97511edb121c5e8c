"""Same-sheet spacing: the nearest neighbour among the samples whose normals agree."""

import numpy as np
import pytest

from surfwbn.analysis import analyze_points, make_domain, same_sheet_stats, spacing_stats


def _hex_patch(rows: int = 24, cols: int = 24, spacing: float = 0.04) -> np.ndarray:
    # a hexagonal lattice patch in the plane z = 0 inside [0, 1]^2, shape (rows * cols, 3)
    i, j = np.meshgrid(np.arange(cols), np.arange(rows))
    x = 0.02 + spacing * (i + 0.5 * (j % 2))
    y = 0.02 + spacing * np.sqrt(3) / 2 * j
    return np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])


def test_two_close_sheets_keep_the_one_sheet_spacing():
    # one lattice at z = 0 facing down and the same at z = 0.002 facing up: the two sides
    # of a sheet far thinner than the spacing
    sheet = _hex_patch()
    points = np.vstack([sheet, sheet + [0.0, 0.0, 0.002]])
    normals = np.vstack(
        [np.tile([0.0, 0.0, -1.0], (len(sheet), 1)), np.tile([0.0, 0.0, 1.0], (len(sheet), 1))]
    )
    one = spacing_stats(sheet, 1.0)
    across = spacing_stats(points, 2.0)
    same = same_sheet_stats(points, normals, 2.0)
    # through space every point's neighbour is its twin across the gap
    assert across.delta_avg < 0.1
    # within each side, the spacing of the one sheet on its own
    np.testing.assert_allclose(same.delta_avg, one.delta_avg, rtol=1e-12)
    np.testing.assert_allclose(same.delta_min, one.delta_min, rtol=1e-12)
    assert same.count == len(points) and same.d_hex == across.d_hex


def test_one_sheet_is_the_plain_spacing_and_bad_inputs_are_named():
    sheet = _hex_patch(10, 10)
    rng = np.random.default_rng(0)
    sheet = sheet + rng.normal(0, 0.004, sheet.shape) * [1, 1, 0]
    up = np.tile([0.0, 0.0, 1.0], (len(sheet), 1))
    plain, same = spacing_stats(sheet, 0.2), same_sheet_stats(sheet, up, 0.2)
    assert same == plain
    # a point whose normal no other shares (here far from the others, so that it is no
    # one's neighbour) keeps its 3D neighbour
    points = np.vstack([sheet, [[3.0, 3.0, 0.0]]])
    normals = np.vstack([up, [[0.0, 0.0, -1.0]]])
    np.testing.assert_allclose(
        same_sheet_stats(points, normals, 0.2).delta_avg, spacing_stats(points, 0.2).delta_avg, rtol=1e-12
    )
    with pytest.raises(ValueError, match="normals must have the shape of points"):
        same_sheet_stats(sheet, up[:5], 0.2)
    with pytest.raises(ValueError, match="at least 2 points"):
        same_sheet_stats(sheet[:1], up[:1], 0.2)


def test_analysis_reports_the_same_sheet_spacing_of_a_folded_sheet():
    from data_gen.meshes import folded_sheet

    domain = make_domain(folded_sheet(gap=0.005, resolution=24), 1200)
    sheet = _hex_patch()
    points = np.vstack([sheet, sheet + [0.0, 0.0, 0.005]])
    summary = analyze_points(points, domain).summary()
    assert summary["delta_avg"] < 0.2
    assert summary["same_sheet_delta_avg"] > 0.8
    assert summary["same_sheet_delta_min"] <= summary["same_sheet_delta_avg"]


def test_same_sheet_capacity_follows_each_side_of_a_thin_sheet():
    # the two sides of a unit square sheet 1e-3 thick: a 10 x 10 grid of samples at the
    # centres of its cells above, a 5 x 5 grid below where the surface weighs a quarter as
    # much per area, so that on its own side every sample holds the same mass exactly;
    # through space the upper samples take most of the lower side's mass
    from surfwbn.analysis import capacity_stats

    def grid(count: int, z: float) -> np.ndarray:
        x, y = np.meshgrid((np.arange(count) + 0.5) / count, (np.arange(count) + 0.5) / count)
        return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])

    upper, lower, pieces = grid(10, 1e-3), grid(5, 0.0), grid(80, 0.0)
    points = np.vstack([upper, lower])
    quad = np.vstack([pieces + [0, 0, 1e-3], pieces])
    masses = np.concatenate([np.ones(len(pieces)), np.full(len(pieces), 0.25)])
    up, down = np.array([0.0, 0, 1]), np.array([0.0, 0, -1])
    normals = np.vstack([np.tile(up, (len(upper), 1)), np.tile(down, (len(lower), 1))])
    quad_normals = np.repeat([up, down], len(pieces), axis=0)
    sheet = capacity_stats(points, quad, masses, normals=normals, quad_normals=quad_normals)
    assert sheet.cv < 1e-12
    through = capacity_stats(points, quad, masses)
    assert through.cv > 0.2
    with pytest.raises(ValueError, match="both normals and quad_normals"):
        capacity_stats(points, quad, masses, normals=normals)
