"""Progress reports: stage lines and bars on stderr for every command, silence with --quiet and by default."""

from __future__ import annotations

import argparse
import logging

import pytest

import surfwbn
from surfwbn.cli import COMMANDS, _build_parser, main
from surfwbn.exchange import bundled_mesh_path
from surfwbn.progress import LOGGER, IterationBar, stage, stage_lines

# --- the stage records and their lines ---------------------------------------------------------


def test_a_stage_logs_its_start_and_its_end_with_the_elapsed_time(caplog):
    with caplog.at_level(logging.INFO, logger=LOGGER.name):
        with stage("outer"):
            with stage("inner"):
                pass
    records = [(r.stage, r.depth, r.seconds is None) for r in caplog.records if r.name == LOGGER.name]
    assert records == [("outer", 0, True), ("inner", 1, True), ("inner", 1, False), ("outer", 0, False)]
    assert all(r.seconds >= 0 for r in caplog.records if r.seconds is not None)


def test_no_handler_no_output(capsys):
    with stage("quiet stage"):
        pass
    assert capsys.readouterr() == ("", "")


def test_stage_lines_write_starts_ends_and_depth_on_stderr(capsys):
    with stage_lines("tool", live=True, delay=0):
        with stage("outer"):
            with stage("inner"):
                pass
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert out == "" and len(lines) == 4
    assert lines[0] == "tool: outer ..." and lines[1] == "tool:   inner ..."
    assert lines[2].startswith("tool:   inner done in ") and lines[3].startswith("tool: outer done in ")
    assert LOGGER.level == logging.NOTSET and not LOGGER.handlers  # left as it was


def test_a_quick_stage_is_one_line_and_a_parent_shows_its_start(capsys):
    # a start waits for its delay (here far longer than the block) unless a stage starts inside
    with stage_lines("tool", live=True, delay=60):
        with stage("quick"):
            pass
        with stage("outer"):
            with stage("inner"):
                pass
    lines = capsys.readouterr().err.splitlines()
    assert [line.split(" done")[0] for line in lines] == [
        "tool: quick",
        "tool: outer ...",
        "tool:   inner",
        "tool: outer",
    ]


def test_a_failed_stage_writes_no_end_line(capsys):
    with pytest.raises(ValueError, match="bad input"):
        with stage_lines("tool", live=True, delay=0), stage("failing"):
            raise ValueError("bad input")
    assert capsys.readouterr().err.splitlines() == ["tool: failing ..."]


def test_disabled_stage_lines_and_a_quiet_bar_write_nothing(capsys):
    class State:
        energy_history = [1.0]
        marginal_error = 0.1

    with stage_lines("tool", enabled=False), IterationBar(3, quiet=True) as bar:
        with stage("hidden"):
            bar.update(State())
    assert capsys.readouterr() == ("", "")


# --- the Python API ----------------------------------------------------------------------------


def test_sample_with_progress_shows_stages_and_a_bar_and_keeps_the_callback(capsys):
    seen = []
    result = surfwbn.sample(
        surfwbn.unit_square(),
        64,
        seed=0,
        max_iter=4,
        progress=True,
        callback=lambda s: seen.append(s.iteration),
    )
    out, err = capsys.readouterr()
    assert out == "" and "surfwbn: quadrature" in err and "sampling" in err and "it/s" in err
    assert seen == list(range(1, result.iterations + 1))


def test_sample_without_progress_writes_nothing(capsys):
    surfwbn.sample(bundled_mesh_path(), 64, seed=0, max_iter=3)
    assert capsys.readouterr() == ("", "")


def test_sample_of_a_file_with_progress_reports_the_reading(capsys):
    surfwbn.sample(bundled_mesh_path(), 64, seed=0, max_iter=2, progress=True)
    err = capsys.readouterr().err
    assert "surfwbn: reading " in err and "spot.obj" in err and "feature lines" in err


# --- every command -----------------------------------------------------------------------------


def test_every_command_has_quiet():
    parser = _build_parser()
    table = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    for name in COMMANDS:
        assert "--quiet" in table[name]._option_string_actions and "-q" in table[name]._option_string_actions


# each case writes its inputs under tmp_path and returns the command line for an output
# folder (the quiet run writes to a fresh one) and the stages its stderr names


def _sample_case(tmp_path):
    return lambda out: ["sample", "-n", "100", "-o", str(out / "s.npz")], (
        "reading",
        "quadrature",
        "sampling",
    )


def _analyze_case(tmp_path):
    samples = tmp_path / "square.npz"
    assert main(["sample", "--square", "-n", "100", "-o", str(samples), "-q"]) == 0
    argv = ["analyze", str(samples), "--square"]
    return lambda out: [*argv, "--json", str(out / "a.json")], ("analysis set-up", "analysis of", "spectrum")


def _reconstruct_case(tmp_path):
    pytest.importorskip("open3d")
    from data_gen.scans import make_scan, write_scan
    from surfwbn.exchange import load_surface

    spot = load_surface(bundled_mesh_path())
    scan = write_scan(tmp_path / "scan.ply", make_scan(spot.vertices, spot.faces, 2000, noise=0.005, seed=0))
    argv = ["reconstruct", str(scan), "-n", "100", "--depth", "5", "-o"]
    stages = ("reading", "normals", "area elements", "quadrature", "poisson reconstruction", "sampling")
    return lambda out: [*argv, str(out / "m.ply")], stages


def _stipple_case(tmp_path):
    import matplotlib.image

    from data_gen.images import gradient_patch_image

    image = tmp_path / "image.png"
    matplotlib.image.imsave(image, gradient_patch_image(120, 80, seed=0))
    argv = ["stipple", str(image), "-n", "300"]
    return lambda out: [*argv, "-o", str(out / "d.svg"), "--png", str(out / "d.png")], (
        "quadrature",
        "rendering",
        "sampling",
    )


def _abstract_case(tmp_path):
    from data_gen.scatter import main as write_scatter

    scatter = tmp_path / "scatter.csv"
    assert write_scatter([str(scatter), "--counts", "300,200,150", "--seed", "2"]) == 0
    argv = ["abstract", str(scatter), "--label-column", "c", "-n", "20", "-o"]
    return lambda out: [*argv, str(out / "r.csv")], ("quadrature", "trees", "sampling")


def _place_case(tmp_path):
    argv = ["place", str(bundled_mesh_path()), "--classes", "20,60", "-o"]
    return lambda out: [*argv, str(out / "p.npz")], ("reading", "quadrature", "sampling")


def _view_case(tmp_path):
    pytest.importorskip("pyvista")
    argv = ["view", "-n", "100", "--max-iter", "2", "--window-size", "160x120", "--screenshot"]
    return lambda out: [*argv, str(out / "v.png")], ("loading pyvista", "reading", "rendering", "sampling")


def _batch_case(tmp_path):
    pytest.importorskip("distributed")
    import trimesh

    (tmp_path / "meshes").mkdir()
    trimesh.creation.icosphere(subdivisions=2).export(tmp_path / "meshes" / "ball.obj")
    argv = [
        "batch",
        str(tmp_path / "meshes" / "*.obj"),
        "-n",
        "40",
        "--workers",
        "1",
        "--max-iter",
        "3",
        "-o",
    ]
    return lambda out: [*argv, str(out / "out")], ("starting a local Dask cluster", "batch")


CASES = {
    "sample": _sample_case,
    "analyze": _analyze_case,
    "reconstruct": _reconstruct_case,
    "stipple": _stipple_case,
    "abstract": _abstract_case,
    "place": _place_case,
    "view": _view_case,
    "batch": _batch_case,
}


def test_every_command_has_a_case():
    assert set(CASES) == set(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_a_command_reports_its_stages_and_is_silent_with_quiet(tmp_path, capsys, command):
    command_line, stages = CASES[command](tmp_path)
    loud, quiet = tmp_path / "loud", tmp_path / "quiet"
    loud.mkdir(), quiet.mkdir()
    capsys.readouterr()
    assert main(command_line(loud)) == 0
    out, err = capsys.readouterr()
    for name in stages:
        assert name in err, (name, err)
    assert f"surfwbn {command}: " in err and "done in" in err  # stage lines name the command
    assert out.strip() and "done in" not in out  # the summary; stage lines on stderr only
    # the same run with --quiet, into a fresh folder: nothing at all
    assert main([*command_line(quiet), "--quiet"]) == 0
    assert capsys.readouterr() == ("", "")


def test_a_failing_command_writes_only_its_error(tmp_path, capsys):
    assert main(["sample", str(tmp_path / "missing.obj"), "-n", "10", "-o", str(tmp_path / "o.npz")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("surfwbn sample: error: ") and err.count("\n") == 1


def test_off_a_terminal_a_quick_block_writes_its_end_lines_after_success_only(capsys):
    # pytest's stderr is no terminal: no start line, even for a parent, and within the hold
    # the end lines once the block is done; a failed block leaves stderr to its error
    with stage_lines("tool"):
        with stage("outer"), stage("inner"):
            assert capsys.readouterr().err == ""
    lines = capsys.readouterr().err.splitlines()
    assert [line.split(" done in ")[0] for line in lines] == ["tool:   inner", "tool: outer"]
    with pytest.raises(ValueError, match="bad input"):
        with stage_lines("tool"):
            with stage("outer"):
                pass
            with stage("failing"):
                raise ValueError("bad input")
    assert capsys.readouterr().err == ""


def test_off_a_terminal_the_end_lines_come_as_the_stages_end_after_the_hold(capsys):
    import time

    with stage_lines("tool", hold=0):
        with stage("first"):
            pass
        assert capsys.readouterr().err.startswith("tool: first done in ")  # at once
        with stage("second"):
            pass
        assert capsys.readouterr().err.startswith("tool: second done in ")
    assert capsys.readouterr().err == ""
    # a line held at the start comes out when the hold ends, the block still running
    with stage_lines("tool", hold=0.2):
        with stage("early"):
            pass
        assert capsys.readouterr().err == ""
        deadline = time.perf_counter() + 10
        while time.perf_counter() < deadline and "early" not in (err := capsys.readouterr().err):
            time.sleep(0.05)
        assert err.startswith("tool: early done in ")
    # a failure after the hold keeps the lines written before it, and writes no more
    with pytest.raises(ValueError, match="late"):
        with stage_lines("tool", hold=0):
            with stage("done"):
                pass
            with stage("failing"):
                raise ValueError("late")
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("tool: done done in ")
