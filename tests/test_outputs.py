"""All-or-nothing outputs: every destination checked before the work, none written unless all are."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import numpy as np
import pytest

from surfwbn.cli import main
from surfwbn.exchange import load_samples
from surfwbn.exchange.atomic import TEMP_PREFIX, OutputSet, atomic_write, check_destination, outputs

# tests may run as root, whom a read-only folder does not stop: these paths stop anyone
BLOCKED = {
    "under a file": lambda tmp: tmp / "FILE" / "x",
    "missing folder": lambda tmp: tmp / "missing" / "x",
    "/proc": lambda tmp: Path("/proc") / "x",
}


@pytest.fixture
def tmp(tmp_path, monkeypatch):
    """A working folder holding a regular file FILE, as the current folder."""
    (tmp_path / "FILE").write_text("a regular file\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name != "FILE")


def _fails_with_one_line(capsys, argv, *names) -> str:
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and ".part" not in err, err
    for name in names:
        assert str(name) in err, err
    return err


# --- the helper -------------------------------------------------------------------------------


def test_outputs_appear_together_and_only_at_the_end(tmp):
    first, second = tmp / "a.bin", tmp / "b.bin"
    with outputs({"-o": first, "--png": second}) as out:
        temporaries = [p for p in tmp.iterdir() if p.name.startswith(TEMP_PREFIX)]
        assert len(temporaries) == 2 and all(len(p.name) < 32 for p in temporaries)
        with atomic_write(first) as handle:
            handle.write(b"one")
        assert not first.exists()  # written, not yet renamed
        out.temporary(second).write_bytes(b"two")
    assert first.read_bytes() == b"one" and second.read_bytes() == b"two"
    assert _entries(tmp) == ["a.bin", "b.bin"]
    assert oct(first.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_a_failure_after_the_first_output_leaves_nothing(tmp):
    first, second = tmp / "a.bin", tmp / "b.bin"
    second.write_bytes(b"old")
    with pytest.raises(OSError, match=r"No space left on device: '.*b\.bin'") as caught:
        with outputs([first, second]):
            with atomic_write(first) as handle:
                handle.write(b"one")
            with atomic_write(second) as handle:
                handle.write(b"half")
                raise OSError(errno.ENOSPC, "No space left on device")
    assert caught.value.errno == errno.ENOSPC
    assert _entries(tmp) == ["b.bin"] and second.read_bytes() == b"old"  # the old file untouched


@pytest.mark.parametrize("where", sorted(BLOCKED))
def test_a_blocked_destination_fails_on_entry_and_reserves_nothing(tmp, where):
    good, blocked = tmp / "good.bin", BLOCKED[where](tmp)
    with pytest.raises(OSError, match=r"^--png picture folder .*" + str(blocked.parent)):
        with outputs({"output": good, "--png picture": blocked}):
            pytest.fail("the block must not run")
    assert _entries(tmp) == []


def test_a_legal_long_name_works_and_an_illegal_one_is_named(tmp):
    name = "n" * 241 + ".ply"  # 245 characters: longer temporary names would pass 255
    with atomic_write(tmp / name) as handle:
        handle.write(b"ok")
    assert (tmp / name).read_bytes() == b"ok" and _entries(tmp) == [name]
    with pytest.raises(OSError, match=r"-o file name is 260 bytes long, .* at most 255") as caught:
        check_destination(tmp / ("m" * 256 + ".ply"), "-o")
    assert caught.value.errno == errno.ENAMETOOLONG


def test_a_folder_and_a_repeated_path_are_refused(tmp):
    with pytest.raises(IsADirectoryError, match="output path is a folder"):
        check_destination(tmp)
    with pytest.raises(ValueError, match=r"--png .*x\.png is also -o"):
        OutputSet({"-o": tmp / "x.png", "--png": Path("x.png")})


def test_an_exception_inside_leaves_no_temporary(tmp):
    with pytest.raises(RuntimeError), outputs([tmp / "a.bin"]):
        with atomic_write(tmp / "a.bin") as handle:
            handle.write(b"one")
        raise RuntimeError
    assert _entries(tmp) == []


# --- every command --------------------------------------------------------------------------------


def _forbid(monkeypatch, *targets: str) -> None:
    """Make the loaders and samplers named fail the test if a command reaches them."""

    def reached(*args, **kwargs):
        pytest.fail("the command read or sampled before checking its outputs")

    for target in targets:
        monkeypatch.setattr(target, reached)


COMMANDS = {
    "sample": (["sample", "--square", "-n", "20", "-o", "out.ply"], "--png", "x.png", ["surfwbn.api.sample"]),
    "sample output": (
        ["sample", "--square", "-n", "20", "--png", "pic.png"],
        "-o",
        "x.ply",
        ["surfwbn.api.sample"],
    ),
    "stipple png": (
        ["stipple", "image.png", "-n", "20", "-o", "dots.svg"],
        "--png",
        "x.png",
        ["surfwbn.exchange.images.read_image"],
    ),
    "stipple points": (
        ["stipple", "image.png", "-n", "20", "-o", "dots.svg"],
        "--points",
        "x.npz",
        ["surfwbn.exchange.images.read_image"],
    ),
    "stipple output": (
        ["stipple", "image.png", "-n", "20"],
        "-o",
        "x.svg",
        ["surfwbn.exchange.images.read_image"],
    ),
    "reconstruct": (
        ["reconstruct", "scan.xyz", "-n", "20", "-o", "mesh.ply"],
        "--keep-samples",
        "x.npz",
        ["surfwbn.exchange.meshes.load_surface"],
    ),
    "place png": (
        ["place", "mesh.obj", "--classes", "5,5", "-o", "place.npz"],
        "--png",
        "x.png",
        ["surfwbn.exchange.meshes.load_surface"],
    ),
    "place scene": (
        ["place", "mesh.obj", "--classes", "5", "-o", "place.npz", "--instances", "mesh.obj"],
        "--out-scene",
        "x.ply",
        ["surfwbn.exchange.meshes.load_surface"],
    ),
    "abstract": (
        ["abstract", "points.csv", "--label-column", "c", "-o", "reps.csv"],
        "--png",
        "x.png",
        ["surfwbn.exchange.scatter.load_scatter_csv"],
    ),
    "analyze plot": (
        ["analyze", "samples.npz", "--square", "--json", "stats.json"],
        "--plot",
        "x.png",
        ["surfwbn.exchange.samples.load_samples"],
    ),
    "analyze json": (
        ["analyze", "samples.npz", "--square"],
        "--json",
        "x.json",
        ["surfwbn.exchange.samples.load_samples"],
    ),
}


@pytest.mark.parametrize("where", sorted(BLOCKED))
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_an_unwritable_output_stops_the_command_before_any_work(tmp, capsys, monkeypatch, command, where):
    argv, flag, name, loaders = COMMANDS[command]
    _forbid(monkeypatch, *loaders)
    blocked = BLOCKED[where](tmp).with_name(name)
    err = _fails_with_one_line(capsys, [*argv, flag, str(blocked)], blocked.parent)
    assert f"surfwbn {argv[0]}: error: " in err
    assert _entries(tmp) == []  # no first output, no temporary file


def test_view_screenshot_into_a_blocked_folder_fails_before_sampling(tmp, capsys, monkeypatch):
    pytest.importorskip("pyvista")
    pytest.importorskip("surfwbn_viewer")
    _forbid(monkeypatch, "surfwbn.exchange.meshes.load_surface")
    for blocked in (Path("/proc/x.png"), tmp / "FILE" / "x.png"):
        _fails_with_one_line(capsys, ["view", "--square", "--screenshot", str(blocked)], blocked.parent)
    assert _entries(tmp) == []


def test_a_second_write_that_fails_after_the_work_leaves_no_first_output(tmp, capsys, monkeypatch):
    import surfwbn.render.figures

    def full_disk(path, *args, **kwargs):
        with atomic_write(path) as handle:
            handle.write(b"\x89PNG half")
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(surfwbn.render.figures, "render_samples_png", full_disk)
    argv = ["sample", "--square", "-n", "12", "--max-iter", "2", "-q", "-o", "out.ply", "--png", "pic.png"]
    err = _fails_with_one_line(capsys, argv, "pic.png")
    assert "No space left on device" in err
    assert _entries(tmp) == []


def test_a_245_character_output_name_is_written(tmp, capsys):
    name = "s" * 241 + ".ply"
    assert main(["sample", "--square", "-n", "12", "--max-iter", "2", "-q", "-o", name]) == 0
    assert load_samples(tmp / name).points.shape == (12, 3)
    assert _entries(tmp) == [name]


def test_a_name_too_long_fails_before_sampling(tmp, capsys, monkeypatch):
    _forbid(monkeypatch, "surfwbn.api.sample")
    name = "s" * 252 + ".ply"
    _fails_with_one_line(capsys, ["sample", "--square", "-n", "12", "-o", name], "256 bytes long")
    assert _entries(tmp) == []


def test_outputs_all_appear_after_a_successful_run(tmp, capsys):
    argv = ["sample", "--square", "-n", "12", "--max-iter", "2", "-q", "-o", "out.npz", "--png", "pic.png"]
    assert main(argv) == 0
    assert _entries(tmp) == ["out.npz", "pic.png"]
    assert np.asarray(load_samples(tmp / "out.npz").points).shape == (12, 3)
