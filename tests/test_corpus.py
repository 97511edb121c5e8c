"""Quality on a handful of corpus models at n = 3000 (slow: ``make test-slow``).

The corpus (``data_gen.shared.corpus_dir``) holds public geometry-processing models,
to judge the sampler on rather than tune it to; the tests skip where it is absent.
Known failures are marked with what was measured (seed 0, default settings).
"""

import numpy as np
import pytest

import surfwbn
from data_gen.shared import corpus_dir
from surfwbn.analysis import capacity_stats, spacing_stats
from surfwbn.exchange import load_surface
from surfwbn.mesh.surface import refine

N = 3000
# the bars of a uniform run
BARS = {"delta_min": 0.60, "delta_avg": 0.85, "capacity_cv": 0.06}
KNOWN_FAILURES = {
    "truck.obj": "66 parts, many smaller than a few spacings: delta_avg 0.772, capacity cv 0.111 "
    "(delta_min 0.618 since lines share rows and line samples slide apart)",
}
MESHES = ["screwdriver.off", "bumpy-cube.obj", "fertility.off", "elephant.obj", "lilium.obj", "truck.obj"]


def _case(name: str):
    reason = KNOWN_FAILURES.get(name)
    marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
    return pytest.param(name, marks=marks, id=name)


@pytest.mark.slow
# the truck's parts are not all oriented alike, which the sampler notes
@pytest.mark.filterwarnings("ignore:the mesh looks inconsistently oriented")
@pytest.mark.parametrize("name", [_case(name) for name in MESHES])
def test_corpus_model_meets_the_bars(name):
    folder = corpus_dir()
    if folder is None or not (folder / name).is_file():
        pytest.skip(f"the corpus model {name} is not available")
    surface = load_surface(folder / name)
    result = surfwbn.sample(surface, N, seed=0)
    assert result.points.shape == (N, 3)
    stats = spacing_stats(result.points, surface.area)
    pieces = refine(surface, np.sqrt(surface.area / (150 * N)))
    cv = capacity_stats(result.points, pieces.centroids, pieces.areas).cv
    assert stats.delta_min >= BARS["delta_min"]
    assert stats.delta_avg >= BARS["delta_avg"]
    assert cv <= BARS["capacity_cv"]
