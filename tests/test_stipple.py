import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from data_gen.images import PATCH_COLOURS, gradient_patch_image
from surfwbn.analysis import nearest_distances
from surfwbn.apps.stipple import decompose, ink_counts, stipple_image
from surfwbn.cli import main
from surfwbn.sampler import SamplerConfig

ROWS, COLS = 80, 120


def _cmyk_reference(rgb):
    # independent of the library: the textbook CMYK with grey removal, as absolute coverage
    black = 1 - rgb.max(axis=2)
    return {
        "cyan": 1 - rgb[..., 0] - black,
        "magenta": 1 - rgb[..., 1] - black,
        "yellow": 1 - rgb[..., 2] - black,
        "black": black,
    }


def test_pure_colours_print_one_ink_each():
    patches = PATCH_COLOURS[None, :, :]
    channels = decompose(patches, "rgb-cmyk-k")
    # patch i is exactly the colour of channel i, alone, at full coverage
    np.testing.assert_allclose(channels.coverage[:, 0, :], np.eye(7), atol=1e-12)
    np.testing.assert_allclose(channels.colours, PATCH_COLOURS)


def test_models_cover_the_darkness():
    rgb = gradient_patch_image(COLS, ROWS, seed=3)
    seven = decompose(rgb, "rgb-cmyk-k")
    np.testing.assert_allclose(seven.coverage.sum(axis=0), 1 - rgb.min(axis=2), atol=1e-12)
    assert seven.coverage.min() >= 0
    # at most three inks on any pixel: one primary, one secondary, black
    assert (seven.coverage > 1e-12).sum(axis=0).max() <= 3
    four = decompose(rgb, "cmyk")
    reference = _cmyk_reference(rgb)
    for name, coverage in zip(four.names, four.coverage, strict=True):
        np.testing.assert_allclose(coverage, reference[name], atol=1e-12)


def test_ink_counts_sum_and_follow_shares():
    ink = np.array([3.3, 0.0, 1.2, 7.5])
    counts = ink_counts(ink, 997)
    assert counts.sum() == 997 and counts[1] == 0
    assert np.abs(counts - 997 * ink / ink.sum()).max() < 1


def test_bad_model_and_white_image():
    with pytest.raises(ValueError, match="unknown colour model 'rgb'"):
        decompose(np.ones((2, 2, 3)), "rgb")
    with pytest.raises(ValueError, match="no ink: it is white everywhere"):
        stipple_image(np.ones((4, 4, 3)), 10)


def _random_like(coverage, count, width, height, rng):
    # points drawn from the channel's coverage: a pixel by its ink, uniform inside it
    weights = coverage.ravel() / coverage.sum()
    index = rng.choice(weights.size, count, p=weights)
    row, col = np.divmod(index, coverage.shape[1])
    x = (col + rng.random(count)) / coverage.shape[1] * width
    y = height - (row + rng.random(count)) / coverage.shape[0] * height
    return np.column_stack([x, y])


def _smoothed_counts(points, width, height, cells):
    grid, _, _ = np.histogram2d(points[:, 1], points[:, 0], bins=cells, range=[[0, height], [0, width]])
    return gaussian_filter(grid[::-1], 1.0)  # row 0 at the top, as the image


def _check_stippling(dots, rgb, model, cell=10):
    channels = decompose(rgb, model)
    ink = channels.ink()
    n = len(dots.points)
    rng = np.random.default_rng(7)
    cells = (rgb.shape[0] // cell, rgb.shape[1] // cell)
    randoms = []
    for index, name in enumerate(dots.names):
        c = channels.names.index(name)
        mine = dots.points[dots.classes == index]
        # dots per class follow the ink share within 1 % of all dots
        assert abs(len(mine) / n - ink[c] / ink.sum()) < 0.01
        coverage = channels.coverage[c]
        mean_cover = coverage.reshape(cells[0], cell, cells[1], cell).mean(axis=(1, 3))
        if len(mine) >= 100:
            density = _smoothed_counts(mine, dots.width, dots.height, cells)
            corr = np.corrcoef(density.ravel(), gaussian_filter(mean_cover, 1.0).ravel())[0, 1]
            assert corr > 0.9, (name, corr)
        random = _random_like(coverage, len(mine), dots.width, dots.height, rng)
        randoms.append(random)
        if len(mine) >= 20:
            assert nearest_distances(mine).min() > 3 * nearest_distances(random).min(), name
    # the union mixes dots of up to three inks on a pixel: less regular than a class
    assert nearest_distances(dots.points).min() > 2 * nearest_distances(np.vstack(randoms)).min()


@pytest.mark.parametrize("model", ["cmyk", "rgb-cmyk-k"])
def test_stippling_follows_the_inks(model):
    rgb = gradient_patch_image(COLS, ROWS, seed=0)
    dots = stipple_image(rgb, 800, model=model, seed=0, config=SamplerConfig(max_iter=60))
    assert (dots.width, dots.height) == (1.0, ROWS / COLS)
    assert np.all((dots.points >= 0) & (dots.points <= [dots.width, dots.height]))
    _check_stippling(dots, rgb, model)


@pytest.mark.slow
def test_stippling_at_twenty_thousand_dots():
    rgb = gradient_patch_image(240, 160, seed=0)
    dots = stipple_image(rgb, 20000, model="rgb-cmyk-k", seed=0)
    _check_stippling(dots, rgb, "rgb-cmyk-k", cell=10)


def _save_png(path, rgb):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image

    matplotlib.image.imsave(path, rgb)


def test_stipple_command_writes_svg_points_and_picture(tmp_path):
    import matplotlib.image

    image = tmp_path / "test.png"
    _save_png(image, gradient_patch_image(COLS, ROWS, seed=0))
    svg, png = tmp_path / "dots.svg", tmp_path / "dots.png"
    args = ["stipple", str(image), "-n", "300", "-o", str(svg), "--png", str(png), "-q", "--max-iter", "10"]
    assert main(args + ["--model", "cmyk"]) == 0
    text = svg.read_text()
    assert text.count("<circle ") == 300 and 'viewBox="0 0 120 80"' in text
    with np.load(tmp_path / "dots.npz") as data:
        assert data["points"].shape == (300, 2)
        assert list(data["channels"]) == ["cyan", "magenta", "yellow", "black"]
        assert np.bincount(data["classes"]).sum() == 300
    picture = matplotlib.image.imread(png)[..., :3]
    # not blank: a good share of the picture is inked, in several colours
    inked = picture.min(axis=2) < 0.9
    assert 0.05 < inked.mean() < 0.95
    assert len(np.unique(np.round(picture[inked], 1), axis=0)) >= 4


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p, "image not found"),
        (lambda p: (p.write_bytes(b"not an image"), p)[1], "could not read an image"),
    ],
)
def test_stipple_bad_image(tmp_path, capsys, make, message):
    image = make(tmp_path / "broken.png")
    svg = tmp_path / "dots.svg"
    assert main(["stipple", str(image), "-n", "100", "-o", str(svg), "--png", str(tmp_path / "d.png")]) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("surfwbn stipple: error:")
    assert sorted(p.name for p in tmp_path.iterdir()) == (["broken.png"] if image.exists() else [])


def test_stipple_bad_output_is_refused_before_work(tmp_path, capsys):
    image = tmp_path / "test.png"
    _save_png(image, gradient_patch_image(COLS, ROWS, seed=0))
    assert main(["stipple", str(image), "-n", "100", "-o", str(tmp_path / "dots.pdf")]) == 1
    assert "must end in .svg" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["test.png"]
