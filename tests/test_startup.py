"""Start-up: what ``import surfwbn`` and ``surfwbn --help`` load, the kernel cache, the fast setting."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import surfwbn
from surfwbn.analysis import interior_mask_square, spacing_stats
from tests.conftest import dense_capacity

# modules a new user should not wait for before the first sampling call
HEAVY = ("open3d", "pyvista", "matplotlib", "dask", "numba", "surfwbn.kernels", "scipy.sparse")


def _loaded_after(code: str, env: dict | None = None) -> list[str]:
    # the heavy modules in sys.modules after ``code`` runs in a fresh interpreter
    script = f"import json, sys\n{code}\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, env=env)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_import_loads_no_heavy_module():
    assert _loaded_after("import surfwbn") == []


def test_config_and_cli_parser_load_no_heavy_module():
    code = (
        "import contextlib, io\n"
        "from surfwbn import SamplerConfig, FAST_CONFIG\n"
        "from surfwbn.cli import _build_parser, main\n"
        "_build_parser()\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        "        main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass"
    )
    assert _loaded_after(code) == []


def test_lazy_names_resolve_to_their_definitions():
    from surfwbn import api, sampler
    from surfwbn.mesh import surface
    from surfwbn.transport import classes

    assert surfwbn.sample is api.sample
    assert surfwbn.image_density is api.image_density
    assert surfwbn.class_spec is classes.class_spec
    assert surfwbn.SamplerConfig is sampler.config.SamplerConfig
    assert surfwbn.SampleResult is sampler.problem.SampleResult
    assert surfwbn.unit_square is surface.unit_square
    assert set(surfwbn.__all__) <= set(dir(surfwbn))
    namespace: dict = {}
    exec("from surfwbn import *", namespace)
    assert set(surfwbn.__all__) <= set(namespace)
    assert surfwbn.exchange.load_surface is surfwbn.exchange.meshes.load_surface  # imported on first use
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        surfwbn.no_such_name  # noqa: B018


@pytest.mark.parametrize(
    "package",
    [
        "surfwbn",
        "surfwbn.sampler",
        "surfwbn.apps",
        "surfwbn.batch",
        "surfwbn.mesh",
        "surfwbn.transport",
        "surfwbn.exchange",
        "surfwbn.render",
    ],
)
def test_every_exported_name_of_a_lazy_package_resolves(package):
    import importlib

    module = importlib.import_module(package)
    assert [name for name in module.__all__ if getattr(module, name, None) is None] == []
    assert len(set(module.__all__)) == len(module.__all__)


def test_each_metric_of_the_settings_is_a_cost_the_sampler_builds():
    from surfwbn.sampler import prepare
    from surfwbn.sampler.config import METRICS

    cube = surfwbn.make_surface(
        np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)]),
        np.array(
            [
                [0, 2, 1],
                [1, 2, 3],
                [4, 5, 6],
                [5, 7, 6],
                [0, 1, 4],
                [1, 5, 4],
                [2, 6, 3],
                [3, 6, 7],
                [0, 4, 2],
                [2, 4, 6],
                [1, 3, 5],
                [3, 7, 5],
            ]
        ),
    )
    assert METRICS == ("euclidean", "geodesic")
    for metric in METRICS:
        problem = prepare(cube, 60, surfwbn.SamplerConfig(metric=metric))
        assert (problem.geodesic is not None) == (metric == "geodesic")
    with pytest.raises(ValueError, match="metric must be one of euclidean, geodesic"):
        surfwbn.SamplerConfig(metric="manhattan")


def _numba_available() -> bool:
    from surfwbn import kernels

    return kernels.AVAILABLE


needs_numba = pytest.mark.skipif(not _numba_available(), reason="numba not installed")


@needs_numba
def test_kernels_cached_is_false_for_an_empty_cache_and_compiles_nothing(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    code = "import surfwbn.kernels as k\nprint(k.kernels_cached(), sum(k.compiled_kernels().values()))"
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["False", "0"]
    assert not [path for path in tmp_path.rglob("*") if path.is_file()]


@needs_numba
@pytest.mark.slow
def test_warm_up_fills_the_cache_that_a_run_then_uses(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    warm = "import json, surfwbn.kernels as k\nprint(json.dumps(k.warm_up()))"
    compiled = json.loads(
        subprocess.run([sys.executable, "-c", warm], env=env, capture_output=True, text=True, check=True)
        .stdout.strip()
        .splitlines()[-1]
    )
    assert compiled and all(count >= 1 for count in compiled.values())
    run = (
        "import json, surfwbn, surfwbn.kernels as k\n"
        "cached = k.kernels_cached()\n"
        "surfwbn.sample(surfwbn.unit_square(), 300, seed=0)\n"
        "misses = {n: len(d.stats.cache_misses) for n, d in k._dispatchers().items()}\n"
        "print(json.dumps([cached, misses]))"
    )
    done = subprocess.run([sys.executable, "-c", run], env=env, capture_output=True, text=True, check=True)
    cached, misses = json.loads(done.stdout.strip().splitlines()[-1])
    assert cached is True
    assert not any(misses.values()), misses


@pytest.mark.parametrize(
    ("cached", "quiet", "expected"), [(False, False, 1), (True, False, 0), (False, True, 0)]
)
def test_cli_notes_a_compile_once_on_stderr(monkeypatch, capsys, cached, quiet, expected):
    from surfwbn import kernels
    from surfwbn.cli._common import note_compile

    monkeypatch.setattr(kernels, "kernels_cached", lambda: cached)
    note_compile(quiet=quiet)
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == expected
    if expected:
        assert lines[0].startswith("surfwbn: compiling surfwbn's kernels once")


def test_cli_quality_fast_starts_from_the_fast_settings():
    import dataclasses

    from surfwbn.cli import _build_parser
    from surfwbn.cli._common import config_from_args

    parser = _build_parser()
    fast = parser.parse_args(["sample", "-n", "10", "-o", "x.npz", "--quality", "fast"])
    assert config_from_args(fast) == surfwbn.FAST_CONFIG
    tuned = parser.parse_args(["sample", "-n", "10", "-o", "x.npz", "--quality", "fast", "--max-iter", "3"])
    assert config_from_args(tuned) == dataclasses.replace(surfwbn.FAST_CONFIG, max_iter=3)
    plain = parser.parse_args(["sample", "-n", "10", "-o", "x.npz"])
    assert config_from_args(plain) == surfwbn.SamplerConfig()
    with pytest.raises(SystemExit):
        parser.parse_args(["sample", "-n", "10", "-o", "x.npz", "--quality", "best"])
    # 0 switches a setting off; any other value is the setting's own, checked by SamplerConfig
    off = parser.parse_args(
        ["sample", "-n", "10", "-o", "x.npz", "--feature-angle", "0", "--min-distance", "0"]
    )
    assert (config_from_args(off).feature_angle, config_from_args(off).min_distance) == (None, None)
    sharp = parser.parse_args(
        ["sample", "-n", "10", "-o", "x.npz", "--feature-angle", "30", "--theta", "1.5"]
    )
    assert (config_from_args(sharp).feature_angle, config_from_args(sharp).theta) == (30.0, 1.5)


def test_fast_setting_on_the_unit_square():
    result = surfwbn.sample(surfwbn.unit_square(), 1024, seed=0, config=surfwbn.FAST_CONFIG)
    assert len(result.points) == 1024
    assert result.iterations <= surfwbn.FAST_CONFIG.max_iter
    stats = spacing_stats(result.points, 1.0, mask=interior_mask_square(result.points))
    assert stats.delta_avg >= 0.85
    assert dense_capacity(result.points, surfwbn.unit_square()).cv <= 0.06


def test_fast_setting_on_spot(spot):
    result = surfwbn.sample(spot, 2000, seed=0, config=surfwbn.FAST_CONFIG)
    assert len(result.points) == 2000
    assert np.isfinite(result.points).all()
    stats = spacing_stats(result.points, spot.area)
    assert stats.delta_avg >= 0.85
    assert stats.delta_min >= 0.68
    assert dense_capacity(result.points, spot).cv <= 0.06


def test_quality_names_the_preset_in_the_api():
    square = surfwbn.unit_square()
    named = surfwbn.sample(square, 128, seed=0, quality="fast")
    given = surfwbn.sample(square, 128, seed=0, config=surfwbn.FAST_CONFIG)
    np.testing.assert_array_equal(named.points, given.points)
    assert named.iterations <= surfwbn.FAST_CONFIG.max_iter
    with pytest.raises(ValueError, match="quality must be one of 'default', 'fast', got 'best'"):
        surfwbn.sample(square, 16, quality="best")
    with pytest.raises(TypeError, match="either config or quality"):
        surfwbn.sample(square, 16, quality="fast", config=surfwbn.SamplerConfig())
