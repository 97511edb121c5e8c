import re
import subprocess
import sys

import numpy as np
import pytest

from surfwbn.cli import main
from surfwbn.exchange import load_samples


def test_sample_square_writes_exact_count_and_picture(tmp_path, capsys):
    out = tmp_path / "pts.npz"
    png = tmp_path / "pts.png"
    status = main(["sample", "--square", "-n", "300", "-o", str(out), "--png", str(png), "--seed", "4"])
    assert status == 0
    samples = load_samples(out)
    assert samples.points.shape == (300, 3)
    assert samples.settings["n"] == 300 and samples.settings["seed"] == 4
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    captured = capsys.readouterr()
    assert "300 samples on unit square" in captured.out
    assert "sampling" in captured.err  # the progress bar


def test_sample_bundled_mesh_quietly(tmp_path, capsys):
    out = tmp_path / "spot.ply"
    assert main(["sample", "-n", "500", "-o", str(out), "--quiet", "--max-iter", "5"]) == 0
    samples = load_samples(out)
    assert samples.points.shape == (500, 3)
    assert np.allclose(np.linalg.norm(samples.normals, axis=1), 1, atol=1e-6)
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_settings_reach_the_sampler(tmp_path):
    out = tmp_path / "pts.npz"
    args = ["sample", "--square", "-n", "100", "-o", str(out), "-q", "--eps", "0.4", "--quad-ratio", "1/16"]
    assert (
        main(args + ["--max-iter", "3", "--theta", "0.5", "--min-distance", "0", "--feature-angle", "45"])
        == 0
    )
    settings = load_samples(out).settings
    assert settings["min_distance"] is None and settings["separated"] == 0 and settings["feature_angle"] == 45
    assert settings["eps"] == 0.4 and settings["quad_ratio"] == 1 / 16
    assert settings["max_iter"] == 3 and settings["theta"] == 0.5 and settings["iterations"] == 3


@pytest.fixture()
def bad_inputs(tmp_path):
    garbage = tmp_path / "garbage.obj"
    garbage.write_text("nothing here\n")
    points_only = tmp_path / "points.obj"
    points_only.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    return {"garbage": garbage, "points": points_only, "flat": flat, "nan": nan}


@pytest.mark.parametrize(
    ("args", "status", "message"),
    [
        (["{tmp}/missing.obj", "-n", "10"], 1, "not found"),
        (["{garbage}", "-n", "10"], 1, "neither faces nor points|could not read"),
        (["{points}", "-n", "10"], 1, "3 distinct points, fewer than the 16"),
        (["{flat}", "-n", "10"], 1, "zero area"),
        (["{nan}", "-n", "10"], 1, "NaN or infinite"),
        (["--square", "-n", "0"], 1, "n must be a positive integer"),
        (["--square", "-n", "-3"], 1, "n must be a positive integer"),
        (["--square", "-n", "2.5"], 2, "expected an integer"),
        (["--square", "-n", "many"], 2, "expected an integer"),
        (["--square", "-n", "10", "--eps", "0"], 1, "eps must be a positive"),
        (["--square", "-n", "10", "--eps", "-0.1"], 1, "eps must be a positive"),
        (["--square", "-n", "10", "--quad-ratio", "1/0"], 2, "fraction"),
        (["--square", "-n", "100000000000"], 1, "too many samples"),
        (["--square", "-n", "10", "--png", "{tmp}/pic.jpg"], 1, "must end in .png"),
        (["--square", "{garbage}", "-n", "10"], 1, "not both"),
        (["--square", "-n", "10", "--feature-angle", "200"], 1, r"feature_angle must lie in \(0, 180\)"),
        (["--square", "-n", "10", "--feature-angle", "-1"], 1, r"feature_angle must lie in \(0, 180\)"),
        (["--square", "-n", "10", "--min-distance", "1.2"], 1, r"min_distance must lie in \(0, 1\)"),
    ],
)
def test_bad_input_gives_one_line_and_no_output(tmp_path, bad_inputs, capsys, args, status, message):
    out = tmp_path / "out.npz"
    filled = [a.format(tmp=tmp_path, **bad_inputs) for a in args]
    if status == 2:  # usage errors: argparse exits
        with pytest.raises(SystemExit) as exit_info:
            main(["sample", *filled, "-o", str(out)])
        assert exit_info.value.code == 2
    else:
        assert main(["sample", *filled, "-o", str(out)]) == status
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and err.count("\n") == 0
    assert re.search(message, err)
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


@pytest.mark.parametrize(
    ("output", "message"),
    [("out.txt", "unknown output extension"), ("nowhere/out.npz", "output folder does not exist")],
)
def test_bad_output_is_refused_before_sampling(tmp_path, capsys, output, message):
    assert main(["sample", "--square", "-n", "10", "-o", str(tmp_path / output)]) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_console_script_prints_no_traceback(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "surfwbn.cli",
            "sample",
            str(tmp_path / "none.obj"),
            "-n",
            "5",
            "-o",
            str(tmp_path / "o.npz"),
        ],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 1
    assert result.stderr.strip().count("\n") == 0 and "not found" in result.stderr


def test_two_classes_write_class_labels(tmp_path):
    out = tmp_path / "two.ply"
    assert main(["sample", "--square", "-n", "60,40", "-o", str(out), "-q", "--max-iter", "4"]) == 0
    samples = load_samples(out)
    assert samples.points.shape == (100, 3)
    np.testing.assert_array_equal(np.bincount(samples.classes), [60, 40])
    assert samples.settings["counts"] == [60, 40] and samples.settings["weights"] == [0.25, 0.25, 0.5]


def test_combos_and_weights_reach_the_sampler(tmp_path):
    out = tmp_path / "three.npz"
    args = ["sample", "--square", "-n", "30,30,30", "--combos", "all", "--weights", "1,1,1,2,2,2,9"]
    assert main(args + ["-o", str(out), "-q", "--max-iter", "3"]) == 0
    settings = load_samples(out).settings
    assert settings["combos"] == ["0+1", "0+2", "1+2", "0+1+2"]
    np.testing.assert_allclose(settings["weights"], np.array([1, 1, 1, 2, 2, 2, 9]) / 18)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["-n", "10,abc"], "expected an integer, or one per class separated by commas like 1000,1000"),
        (["-n", "1,000"], "commas separate classes: '1,000' would be classes of 1 and 0 samples; write 1000"),
        (["-n", "2,048,1000"], "would be classes of 2, 48 and 1000 samples; write 20481000"),
        (["-n", "10,0"], "count of class 1 must be a positive integer"),
        (["-n", "10,10", "--combos", "0+3"], "names class 3"),
        (["-n", "10,10", "--weights", "1,1"], "one value per measure"),
        (["-n", "10,10", "--weights", "1,-1,1"], "non-negative"),
        (["-n", "10,10", "--weights", "0,0,0"], "not all be zero"),
        (["-n", "10,10", "--weights", "1,x,1"], "expected numbers like 1,1,2"),
    ],
)
def test_bad_class_arguments(tmp_path, capsys, args, message):
    out = tmp_path / "out.npz"
    try:
        status = main(["sample", "--square", *args, "-o", str(out)])
    except SystemExit as exit_info:
        status = exit_info.code
    assert status in (1, 2)
    err = capsys.readouterr().err.strip()
    assert message in err and err.count("\n") == 0
    assert not out.exists()


@pytest.fixture(scope="module")
def cloud_file(tmp_path_factory):
    from data_gen.scans import make_scan, write_scan
    from surfwbn.exchange import bundled_mesh_path, load_surface

    spot = load_surface(bundled_mesh_path())
    path = tmp_path_factory.mktemp("cloud") / "scan.ply"
    return write_scan(path, make_scan(spot.vertices, spot.faces, 3000, density_ratio=5, seed=0))


def test_sample_a_point_cloud_end_to_end(tmp_path, cloud_file, capsys):
    out = tmp_path / "out.npz"
    assert main(["sample", str(cloud_file), "-n", "300", "-o", str(out), "--max-iter", "10"]) == 0
    samples = load_samples(out)
    assert samples.points.shape == (300, 3) and np.all(samples.face_index == -1)
    np.testing.assert_allclose(np.linalg.norm(samples.normals, axis=1), 1.0, atol=1e-6)
    err = capsys.readouterr().err
    assert "point cloud of 3000 points, normals estimated" in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["{cloud}", "-n", "751"], r"3000 points, fewer than 4 N = 3004"),
        (["{cloud}", "-n", "10", "--projection", "closest"], "closest-point projection needs a mesh"),
        (["--square", "--points", "-n", "10"], "--points reads a file"),
        (["{nan}", "-n", "10"], "NaN or infinite"),
        (["{line}", "-n", "2"], "collinear"),
        (["{empty}", "-n", "10"], "neither faces nor points"),
    ],
)
def test_bad_point_clouds_give_one_line_and_no_output(tmp_path, cloud_file, capsys, args, message):
    nan = tmp_path / "nan.xyz"
    nan.write_text("0 0 nan\n" + "".join(f"{i} {i % 7} {i % 3}\n" for i in range(60)))
    line = tmp_path / "line.xyz"
    line.write_text("".join(f"{i} {2 * i} {3 * i}\n" for i in range(60)))
    empty = tmp_path / "empty.xyz"
    empty.write_text("")
    out = tmp_path / "out.npz"
    filled = [a.format(cloud=cloud_file, nan=nan, line=line, empty=empty) for a in args]
    assert main(["sample", *filled, "-o", str(out), "-q"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and re.search(message, err), err
    assert not out.exists()


def _one_line_error(capsys, argv, status=1) -> str:
    assert main(argv) == status
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "Warning" not in err, err
    return err


@pytest.mark.parametrize("command", ["sample", "reconstruct"])
def test_a_negative_seed_is_refused_naming_the_option_and_the_range(tmp_path, capsys, command):
    with pytest.raises(SystemExit) as caught:
        main([command, "x.xyz", "-n", "10", "-o", str(tmp_path / "o.ply"), "--seed", "-1"])
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert re.fullmatch(r".*argument --seed: expected an integer >= 0, got -1\n", err)


@pytest.mark.parametrize(("face", "vertex"), [("1 2 -5", "-5"), ("1 2 9", "9")])
def test_an_obj_face_index_out_of_range_names_the_file_and_the_range(tmp_path, capsys, face, vertex):
    mesh = tmp_path / "bad.obj"
    mesh.write_text(f"v 0 0 0\nv 1 0 0\nv 0 1 0\nf {face}\n")
    err = _one_line_error(capsys, ["sample", str(mesh), "-n", "10", "-o", str(tmp_path / "o.npz")])
    assert f"bad.obj: a face refers to vertex {vertex}, but the file has 3 vertices" in err
    assert "1..3, or -3..-1" in err


def test_huge_coordinates_are_one_line_and_no_overflow_warning(tmp_path, capsys):
    mesh = tmp_path / "huge.obj"
    corners = "v 0 0 0\nv 1e200 0 0\nv 0 1e200 0\nv 0 0 1e200\n"
    mesh.write_text(corners + "f 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n")
    err = _one_line_error(capsys, ["sample", str(mesh), "-n", "10", "-o", str(tmp_path / "o.npz")])
    assert "within ±1e+150" in err and "1e+200" in err


def test_a_four_column_xyz_is_refused_with_the_accepted_column_counts(tmp_path, capsys):
    table = tmp_path / "four.xyz"
    rng = np.random.default_rng(0)
    np.savetxt(table, np.column_stack([rng.random((30, 2)), np.zeros(30), np.ones(30)]))
    err = _one_line_error(capsys, ["analyze", str(table), "--square"])
    assert "four.xyz" in err and "3 (x y z), 6 (and nx ny nz)" in err and "got 4" in err


def test_one_point_per_class_prints_no_warning(tmp_path, capsys):
    points = tmp_path / "two.csv"
    points.write_text("x,y,c\n0.1,0.2,a\n0.5,0.5,b\n")
    err = _one_line_error(
        capsys, ["abstract", str(points), "--label-column", "c", "-n", "1", "-o", str(tmp_path / "r.csv")]
    )
    assert "need at least" in err and not (tmp_path / "r.csv").exists()


def test_a_warning_in_a_command_is_one_line(tmp_path, capsys, monkeypatch):
    import warnings

    import surfwbn.cli.sample

    def warns(args):
        np.ones(1) / np.zeros(1)
        warnings.warn("first line\nsecond line", UserWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(surfwbn.cli.sample, "run", warns)
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        assert main(["sample", "--square", "-n", "5", "-o", str(tmp_path / "o.npz")]) == 0
    err = capsys.readouterr().err
    assert err == (
        "surfwbn sample: warning: divide by zero encountered in divide\nsurfwbn sample: warning: first line\n"
    )


def _parsed(argv: list[str]):
    from surfwbn.cli import _build_parser

    return _build_parser().parse_args(argv)


@pytest.mark.parametrize("counts", ["100", "100,100"])
def test_batch_and_sample_share_their_sampler_defaults(counts):
    # the same iteration cap (16, or 80 with several classes), seed and metric unless told otherwise
    pytest.importorskip("distributed")
    from surfwbn.batch import BATCH_CONFIG, BatchSettings
    from surfwbn.cli._common import config_from_args
    from surfwbn.sampler import SamplerConfig

    n_classes = len(counts.split(","))
    sample = _parsed(["sample", "-n", counts, "-o", "x.npz"])
    batch = _parsed(["batch", "*.obj", "-n", counts, "-o", "out"])
    sample_config, batch_config = config_from_args(sample), config_from_args(batch, base=BATCH_CONFIG)
    assert batch_config.iteration_cap(n_classes) == sample_config.iteration_cap(n_classes)
    assert batch_config.iteration_cap(n_classes) == SamplerConfig().iteration_cap(n_classes)
    assert batch_config.metric == sample_config.metric and batch.seed == sample.seed == 0
    settings = BatchSettings(n=batch.count[0] if n_classes == 1 else tuple(batch.count), config=batch_config)
    assert settings.as_dict()["max_iter"] == SamplerConfig().iteration_cap(
        n_classes
    )  # what the manifest says
    explicit = _parsed(
        ["batch", "*.obj", "-n", counts, "-o", "out", "--max-iter", "7", "--metric", "geodesic"]
    )
    config = config_from_args(explicit, base=BATCH_CONFIG)
    assert config.iteration_cap(n_classes) == 7 and config.metric == "geodesic"


def test_api_default_seed_gives_the_same_samples_twice():
    import surfwbn

    first, second = (surfwbn.sample(surfwbn.unit_square(), 40, max_iter=3) for _ in range(2))
    np.testing.assert_array_equal(first.points, second.points)
    assert first.seed == 0  # the command line's default too
    fresh = surfwbn.sample(surfwbn.unit_square(), 40, max_iter=3, seed=None)
    assert fresh.seed is None and not np.array_equal(fresh.points, first.points)


@pytest.mark.parametrize(
    ("seed", "error"), [(-1, ValueError), (1.5, TypeError), ("0", TypeError), (True, ValueError)]
)
def test_api_bad_seed_is_one_line_naming_the_seed(seed, error):
    import surfwbn

    message = (
        rf"^seed must be None, a non-negative integer or a numpy Generator, got {re.escape(repr(seed))}$"
    )
    with pytest.raises(error, match=message):
        surfwbn.sample(surfwbn.unit_square(), 40, max_iter=3, seed=seed)


def test_every_public_seed_defaults_to_zero():
    # the package's rule: the same call gives the same output; None asks for a fresh seed
    import inspect

    from surfwbn.analysis import reference
    from surfwbn.api import sample
    from surfwbn.apps import abstract, placement, stipple
    from surfwbn.sampler import initial_state, sample_surface

    functions = [
        sample,
        sample_surface,
        initial_state,
        placement.place_objects,
        placement.random_tangent_frames,
    ]
    functions += [stipple.stipple_image, abstract.abstract_scatter]
    functions += [reference.random_square, reference.jittered_grid, reference.dart_throwing]
    functions += [reference.random_on_surface]
    for function in functions:
        assert inspect.signature(function).parameters["seed"].default == 0, function.__qualname__


# -- scripting: --json, .npy samples, stop reasons, counts, live progress lines ---------------------


def test_sample_json_holds_the_summary_and_the_files_settings(tmp_path, capsys):
    import json

    out, summary = tmp_path / "two.npz", tmp_path / "run.json"
    argv = ["sample", "--square", "-n", "60,40", "--max-iter", "3", "-o", str(out), "--json", str(summary)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    document = json.loads(summary.read_text())
    assert document["n"] == 100 and document["counts"] == [60, 40] and document["iterations"] == 3
    assert document["stop_reason"] == "stopped at the 3-iteration budget" and document["converged"] is False
    assert document["outputs"] == {"samples": str(out)} and document["colors"] == "classes"
    assert len(document["energy_history"]) == 3 and document["energy"] == document["energy_history"][-1]
    assert document["settings"] == load_samples(out).settings  # the same settings as the file's
    # the summary line says the same, in words
    assert "100 samples in 2 classes of 60, 40 on unit square" in printed
    assert "stopped at the 3-iteration budget" in printed and "converged=" not in printed


def test_sample_json_is_an_output_like_the_others(tmp_path, capsys, monkeypatch):
    out = tmp_path / "s.npz"
    for bad, message in (
        (tmp_path / "run.txt", "--json path must end in .json"),
        (tmp_path / "missing" / "run.json", "--json folder does not exist"),
    ):
        assert main(["sample", "--square", "-n", "20", "-o", str(out), "--json", str(bad)]) == 1
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1
        assert not out.exists()
    # a run that fails after the work (its picture) leaves neither samples nor JSON
    import surfwbn.cli.sample

    def no_picture(*args, **kwargs):
        raise OSError("no room for the picture")

    monkeypatch.setattr(surfwbn.cli.sample, "samples_picture", no_picture)
    argv = ["sample", "--square", "-n", "20", "-o", str(out), "--json", str(tmp_path / "r.json")]
    assert main([*argv, "--png", str(tmp_path / "pic.png")]) == 1
    assert "no room for the picture" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_default_run_reports_its_iteration_budget(tmp_path, capsys):
    out = tmp_path / "spot.npz"
    assert main(["sample", "-n", "300", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    settings = load_samples(out).settings
    assert settings["iterations"] == 16 and not settings["converged"]
    assert settings["stop_reason"] == "stopped at the 16-iteration budget"
    assert ", stopped at the 16-iteration budget, energy " in printed


def test_analyze_takes_npy_points(tmp_path, capsys):
    import json

    samples = tmp_path / "s.npz"
    assert main(["sample", "--square", "-n", "200", "-o", str(samples), "-q"]) == 0
    points = load_samples(samples).points
    np.save(tmp_path / "xy.npy", points[:, :2])
    np.save(tmp_path / "xyz.npy", points)
    stats = tmp_path / "stats.json"
    files = [str(samples), str(tmp_path / "xy.npy"), str(tmp_path / "xyz.npy")]
    assert main(["analyze", *files, "--square", "--json", str(stats), "-q"]) == 0
    rows = [entry["sets"][0] for entry in json.loads(stats.read_text())["files"]]
    assert rows[0]["n"] == 200 and rows[0]["delta_min"] > 0.5
    for row in rows[1:]:
        assert row["delta_min"] == rows[0]["delta_min"] and row["delta_avg"] == rows[0]["delta_avg"]
    np.save(tmp_path / "flat.npy", np.zeros(6))
    assert main(["analyze", str(tmp_path / "flat.npy"), "--square"]) == 1
    err = capsys.readouterr().err
    assert "flat.npy: could not read samples (a .npy of samples holds an (n, 2), (n, 3) or (n, 6)" in err
    assert err.count("\n") == 1


@pytest.mark.parametrize("command", ["sample", "batch", "place"])
def test_every_count_option_refuses_a_thousands_separator(tmp_path, capsys, command):
    with pytest.raises(SystemExit) as stop:
        main([command, str(tmp_path / "m.obj"), "-n", "10,000", "-o", str(tmp_path / "o.npz")])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "commas separate classes: '10,000' would be classes of 10 and 0 samples" in err
    assert err.count("\n") == 1


def test_stage_lines_off_a_terminal_come_while_the_command_runs(tmp_path, capsys, monkeypatch):
    # a run that fails after reading the mesh: within the hold its stderr is the error alone,
    # with no hold the reading's line came out before the failure
    import surfwbn.progress

    np.save(tmp_path / "short.npy", np.ones(3))
    argv = ["sample", "-n", "50", "-o", str(tmp_path / "o.npz"), "--density", str(tmp_path / "short.npy")]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("surfwbn sample: error: ") and err.count("\n") == 1
    monkeypatch.setattr(surfwbn.progress, "HOLD", 0.0)
    assert main(argv) == 1
    lines = capsys.readouterr().err.splitlines()
    assert re.fullmatch(r"surfwbn sample: reading .*spot\.obj done in \d+\.\d s", lines[0])
    assert lines[-1].startswith("surfwbn sample: error: ")
