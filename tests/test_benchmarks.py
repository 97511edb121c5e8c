"""The quality part of ``benchmarks/run_all.py --quick``: its figures, never its times."""

import importlib.util
from pathlib import Path

import pytest

from .conftest import shared_mesh

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def run_all():
    # loaded as ``python benchmarks/run_all.py`` runs it: its own folder leads the import
    # path, for its sibling _common
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(BENCHMARKS))
        spec = importlib.util.spec_from_file_location("run_all", BENCHMARKS / "run_all.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return module


def _surfwbn_quick_cases(run_all, bunny):
    return [case for case in run_all.core_cases(True, bunny) if case["method"] == "surfwbn"]


def test_quick_core_cases_are_the_square_and_the_bunny(run_all):
    bunny = shared_mesh("stanford-bunny.obj")
    cases = _surfwbn_quick_cases(run_all, bunny)
    assert [(case["mesh"], case["n"]) for case in cases] == [(None, 1024), (str(bunny), 5000)]


@pytest.mark.parametrize("which", [0, 1], ids=["square-1024", "bunny-5000"])
def test_quick_quality_meets_the_bars(run_all, which):
    bunny = shared_mesh("stanford-bunny.obj")
    row = run_all.run_case(_surfwbn_quick_cases(run_all, bunny)[which])
    bars = run_all.QUALITY_BARS
    assert row["achieved_n"] == row["n"]
    assert row["delta_min"] >= bars["delta_min"]
    assert row["delta_p01"] >= bars["delta_p01"]
    assert row["delta_avg"] >= bars["delta_avg"]
    assert row["capacity_cv"] <= bars["capacity_cv"]


def test_quick_quality_is_the_same_on_every_run(run_all):
    case = _surfwbn_quick_cases(run_all, None)[0]
    first, second = run_all.run_case(case), run_all.run_case(case)
    for name in ("delta_min", "delta_p01", "delta_avg", "capacity_cv"):
        assert first[name] == second[name]
