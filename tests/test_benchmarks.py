"""The quality part of ``benchmarks/run_all.py --quick``: its figures, never its times."""

import importlib.util
from pathlib import Path

import pytest

from .conftest import shared_mesh

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _load_script(name: str):
    # benchmarks/<name>.py loaded as its command line runs it: its own folder leads the
    # import path, for its sibling _common
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(BENCHMARKS))
        spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def run_all():
    return _load_script("run_all")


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


@pytest.fixture(scope="module")
def corpus_script():
    return _load_script("corpus")


def test_quick_corpus_table_puts_the_worst_mesh_first(corpus_script, tmp_path):
    import json

    paths = corpus_script.mesh_paths(quick=True)
    if len(paths) < len(corpus_script.QUICK_MESHES):
        pytest.skip("the corpus is not available")
    assert corpus_script.main(["--quick", "--peers", "--out-dir", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "corpus_quick.json").read_text())
    rows = data["rows"]
    assert sorted(r["mesh"] for r in rows) == sorted(corpus_script.QUICK_MESHES)
    for row in rows:
        assert row["method"] == "surfwbn" and row["achieved_n"] == row["n"] == corpus_script.QUICK_N
        # the same-sheet neighbour is searched among fewer points: never nearer
        assert row["same_sheet_delta_avg"] >= row["delta_avg"] - 1e-12
        assert row["delta_min"] <= row["delta_p01"] <= row["delta_avg"]
    for key, (_, larger_better) in corpus_script.METRICS.items():
        values = [r[key] for r in rows]
        worst = data["worst"]["surfwbn"][key]
        assert worst["value"] == (min(values) if larger_better else max(values))
    table = (tmp_path / "corpus_quick.md").read_text()
    assert table.index("Worst mesh on each metric") < table.index("surfwbn, worst δ_min first")
    with pytest.raises(ValueError, match="--peers: unknown peer"):
        corpus_script.available_peers(["nope"])
