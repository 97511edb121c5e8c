import numpy as np
import pytest

from data_gen.scatter import CLASS_NAMES, three_class_scatter
from surfwbn.analysis import nearest_distances
from surfwbn.apps.abstract import abstract_scatter, point_effective_area, representative_counts
from surfwbn.cli import main
from surfwbn.transport.classes import point_measures


def test_point_measures_put_equal_mass_on_each_class_point():
    labels = np.array([2, 0, 2, 2, 1])
    measures = point_measures(np.arange(10.0).reshape(5, 2), labels)
    assert measures.points.shape == (5, 3) and np.all(measures.points[:, 2] == 0)
    np.testing.assert_allclose(measures.masses.sum(axis=1), 1.0)
    np.testing.assert_allclose(measures.masses[2], [1 / 3, 0, 1 / 3, 1 / 3, 0])
    np.testing.assert_array_equal(measures.support_sizes(), [1, 1, 3])
    with pytest.raises(ValueError, match="class 1 has no points"):
        point_measures(np.zeros((2, 2)), [0, 2])


def test_representative_counts():
    assert representative_counts([14880, 14130, 12600], fraction=1 / 30) == (496, 471, 420)
    assert representative_counts([10, 20], 5) == (5, 5)
    with pytest.raises(ValueError, match="class 'b' has 20 points, fewer than the 25"):
        representative_counts([30, 20], [25, 25], names=("a", "b"))
    with pytest.raises(ValueError, match="either counts or a fraction"):
        representative_counts([10], 2, 0.5)


def test_effective_area_of_even_points():
    rng = np.random.default_rng(0)
    points = rng.random((20000, 2)) * [2.0, 0.5]
    assert point_effective_area(points, np.full(20000, 1 / 20000)) == pytest.approx(1.0, rel=0.05)
    # the same points on half the box (the other half empty) cover half the area
    half = points[points[:, 0] < 1.0]
    assert point_effective_area(half, np.full(len(half), 1 / len(half))) == pytest.approx(0.5, rel=0.05)


def _binned_error(sample, reference, low, high, bins):
    # total variation distance between the binned distributions, in [0, 1]
    edges = [np.linspace(low[a], high[a], bins + 1) for a in range(2)]
    p = np.histogram2d(*sample.T, bins=edges)[0]
    q = np.histogram2d(*reference.T, bins=edges)[0]
    return 0.5 * np.abs(p / p.sum() - q / q.sum()).sum()


def _check_abstraction(points, labels, abstraction, bins, bound):
    low, high = points.min(axis=0), points.max(axis=0)
    rng = np.random.default_rng(5)
    random_union = []
    for c, count in enumerate(abstraction.counts):
        own = points[labels == c]
        mine = abstraction.points[abstraction.classes == c]
        error = _binned_error(mine, own, low, high, bins)
        randoms = [own[rng.choice(len(own), count, replace=False)] for _ in range(20)]
        random_error = np.mean([_binned_error(r, own, low, high, bins) for r in randoms])
        # each class follows its own distribution, better than a random subset does
        assert error < bound and error < random_error, (c, error, random_error)
        random_union.append(randoms[0])
    spacing, random_spacing = (
        nearest_distances(abstraction.points),
        nearest_distances(np.vstack(random_union)),
    )
    assert spacing.mean() > 1.4 * random_spacing.mean()
    assert np.percentile(spacing, 1) > 3 * np.percentile(random_spacing, 1)


def test_abstraction_keeps_each_class_and_spreads_the_union():
    points, labels = three_class_scatter((1500, 1400, 1200), seed=0)
    abstraction = abstract_scatter(points, labels, fraction=1 / 30, seed=0)
    assert abstraction.counts == (50, 47, 40)
    assert np.bincount(abstraction.classes).tolist() == [50, 47, 40]
    assert np.all(
        (abstraction.points >= points.min(axis=0) - 0.05) & (abstraction.points <= points.max(axis=0) + 0.05)
    )
    _check_abstraction(points, labels, abstraction, bins=5, bound=0.15)


@pytest.mark.slow
def test_abstraction_at_the_figure_seventeen_counts():
    points, labels = three_class_scatter(seed=0)
    abstraction = abstract_scatter(points, labels, fraction=1 / 30, seed=0)
    assert abstraction.counts == (496, 471, 420)
    _check_abstraction(points, labels, abstraction, bins=10, bound=0.06)


@pytest.fixture()
def scatter_csv(tmp_path):
    from data_gen.scatter import main as write_scatter

    path = tmp_path / "scatter.csv"
    assert write_scatter([str(path), "--counts", "600,500,400", "--seed", "2"]) == 0
    return path


def test_abstract_command_writes_csv_and_picture(tmp_path, scatter_csv, capsys):
    import matplotlib.image

    out, png = tmp_path / "reps.csv", tmp_path / "reps.png"
    args = ["abstract", str(scatter_csv), "--label-column", "c", "-o", str(out), "--png", str(png)]
    assert main(args + ["-n", "30,25,20", "--max-iter", "20"]) == 0
    assert "75 representatives of 1500 points" in capsys.readouterr().out
    lines = out.read_text().splitlines()
    assert lines[0] == "x,y,c" and len(lines) == 76
    names = [line.split(",")[2] for line in lines[1:]]
    assert [names.count(n) for n in CLASS_NAMES] == [30, 25, 20]
    picture = matplotlib.image.imread(png)[..., :3]
    inked = picture.min(axis=2) < 0.9
    assert 0.01 < inked.mean() < 0.9 and len(np.unique(np.round(picture[inked], 1), axis=0)) >= 3


@pytest.mark.parametrize(
    ("content", "extra", "message"),
    [
        (b"\xff\xfe\x00garbage\x00\x81", [], "could not read a CSV file"),
        (None, ["--label-column", "label"], "no column 'label' (it has: x, y, c)"),
        (None, ["-n", "601"], "class 'a' has 600 points, fewer than the 601"),
        (b"x,y,c\n1,2,a\nfoo,3,b\n", [], "must hold numbers"),
        (b"", [], "the file is empty"),
    ],
)
def test_abstract_bad_input_writes_nothing(tmp_path, scatter_csv, capsys, content, extra, message):
    source = scatter_csv
    if content is not None:
        source = tmp_path / "bad.csv"
        source.write_bytes(content)
    out, png = tmp_path / "reps.csv", tmp_path / "reps.png"
    args = ["abstract", str(source), "-o", str(out), "--png", str(png), "-q"]
    if "--label-column" not in extra:
        args += ["--label-column", "c"]
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(args + extra) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("surfwbn abstract: error:")
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_abstract_missing_file(tmp_path, capsys):
    assert (
        main(["abstract", str(tmp_path / "none.csv"), "--label-column", "c", "-o", str(tmp_path / "o.csv")])
        == 1
    )
    assert "CSV file not found" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
