"""Batch sampling on Dask: exact counts, the manifest, resuming, a killed run, a remote cluster."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

from surfwbn.analysis import spacing_stats  # noqa: E402
from surfwbn.batch import (  # noqa: E402
    BATCH_CONFIG,
    BatchSettings,
    check_settings,
    find_inputs,
    find_shapes,
    normalize_unit_sphere,
    output_folder,
    plan_batch,
    read_manifest,
    sample_shape,
    write_manifest,
)
from surfwbn.cli import main  # noqa: E402
from surfwbn.exchange import load_samples, load_surface  # noqa: E402

from .conftest import SHARED_MESHES, distance_to_mesh  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
N = 128


def _args(pattern, out, *extra: str, n: int = N, max_iter: int = 15, quiet: bool = True) -> list[str]:
    """Command line of a small, fast batch."""
    argv = ["batch", str(pattern), "-o", str(out), "-n", str(n), "--max-iter", str(max_iter), *extra]
    return argv + ["-q"] if quiet else argv


def _write_meshes(folder: Path, shared: tuple[str, ...] = ("suzanne.obj",)) -> dict[str, Path]:
    """Small primitives in two subfolders, shared meshes where present, and two corrupt files."""
    import trimesh

    meshes = {
        "solids/sphere.obj": trimesh.creation.icosphere(subdivisions=2, radius=1.5),
        "solids/box.obj": trimesh.creation.box(extents=(1.0, 2.0, 3.0)),
        "round/cylinder.obj": trimesh.creation.cylinder(radius=0.5, height=2.0, sections=24),
        "round/capsule.obj": trimesh.creation.capsule(height=1.0, radius=0.5, count=(12, 12)),
    }
    paths = {}
    for name, mesh in meshes.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        mesh.export(path)
        paths[name] = path
    for name in shared:
        if SHARED_MESHES is not None and (SHARED_MESHES / name).is_file():
            paths[f"shared/{name}"] = folder / "shared" / name
            paths[f"shared/{name}"].parent.mkdir(exist_ok=True)
            shutil.copy(SHARED_MESHES / name, paths[f"shared/{name}"])
    (folder / "broken").mkdir()
    (folder / "broken" / "corrupt.obj").write_bytes(b"\x00\x13 this is no mesh \xff\xfe\n" * 20)
    return paths


def _manifest_lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]


def _run_quietly(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def first_batch(tmp_path_factory):
    """One batch on a local cluster of two workers, the meshes and what it printed."""
    root = tmp_path_factory.mktemp("batch")
    meshes = _write_meshes(root / "meshes")
    out = root / "out"
    pattern = str(root / "meshes" / "**" / "*.obj")
    status, stdout, stderr = _run_quietly(_args(pattern, out, "--workers", "2", quiet=False))
    return {
        "root": root,
        "meshes": meshes,
        "out": out,
        "pattern": pattern,
        "status": status,
        "stdout": stdout,
        "stderr": stderr,
    }


def test_every_good_shape_has_exactly_n_points_on_its_surface(first_batch):
    out, meshes = first_batch["out"], first_batch["meshes"]
    records = {record["output"]: record for record in _manifest_lines(out)}
    assert len(records) == len(meshes) + 1 == len(_manifest_lines(out))  # one line per shape
    for name, source in meshes.items():
        output = name.replace(".obj", ".npz")  # subfolders kept
        record = records[output]
        assert record["status"] == "done" and record["error"] is None
        assert record["input"] == os.path.abspath(source)
        assert record["sha256"] == hashlib.sha256(source.read_bytes()).hexdigest()
        assert record["settings"] == {
            "n": N,
            "format": "npz",
            "normalize": "none",
            "seed": 0,
            "eps": 0.22,
            "max_iter": 15,
        }
        samples = load_samples(out / output)
        assert samples.points.shape == (N, 3) and record["points"] == N
        assert len(np.unique(samples.points, axis=0)) == N
        surface = load_surface(source)
        size = np.ptp(surface.vertices, axis=0).max()
        assert distance_to_mesh(surface, samples.points).max() < 1e-9 * size
        # the quality figures are those of the written samples
        stats = spacing_stats(samples.points, surface.area)
        assert record["quality"]["delta_avg"] == pytest.approx(stats.delta_avg, rel=1e-9)
        assert record["quality"]["delta_min"] == pytest.approx(stats.delta_min, rel=1e-9)
        assert 0.6 < stats.delta_avg < 1.0  # evenly spread, not random (random ≈ 0.5)
        assert record["seconds"] > 0 and record["worker"].startswith("tcp://127.0.0.1:")
        assert samples.settings["n"] == N and samples.settings["source"] == os.path.abspath(source)
    workers = {record["worker"] for record in records.values()}
    assert len(workers) == 2  # both workers of the local cluster took shapes


def test_corrupt_mesh_is_recorded_failed_and_the_batch_goes_on(first_batch):
    out = first_batch["out"]
    record = {r["output"]: r for r in _manifest_lines(out)}["broken/corrupt.npz"]
    assert record["status"] == "failed" and record["points"] == 0 and record["quality"] is None
    message = (
        r"corrupt\.obj: (the file has no faces|the file has neither faces nor points|could not read a mesh)"
    )
    assert re.search(message, record["error"])
    assert not (out / "broken" / "corrupt.npz").exists()
    assert first_batch["status"] == 1  # some shape failed
    n_good = len(first_batch["meshes"])
    assert f"{n_good + 1} shapes: {n_good} done, 0 skipped, 1 failed" in first_batch["stdout"]
    assert re.search(r"failed: .*corrupt\.obj: ", first_batch["stderr"])
    assert "batch" in first_batch["stderr"]  # the progress bar
    assert not list(out.rglob("*.part"))


def test_second_run_skips_everything(first_batch):
    out = first_batch["out"]
    before = {path: path.stat().st_mtime_ns for path in out.rglob("*.npz")}
    lines = (out / "manifest.jsonl").read_text()
    start = time.perf_counter()
    status, stdout, _ = _run_quietly(_args(first_batch["pattern"], out, quiet=False))
    assert time.perf_counter() - start < 5  # no cluster is started when nothing is left
    total = len(first_batch["meshes"]) + 1
    assert (
        f"{total} shapes: 0 done, {total} skipped (1 had failed before; --retry-failed), 0 failed" in stdout
    )
    assert status == 1
    assert {path: path.stat().st_mtime_ns for path in out.rglob("*.npz")} == before
    assert (out / "manifest.jsonl").read_text() == lines


@pytest.mark.parametrize(
    ("extra", "options", "message"),
    [
        ((), {"n": 64}, "n=128, this run asks for n=64"),
        ((), {"max_iter": 9}, "max_iter=15, this run asks for max_iter=9"),
        (("--format", "ply"), {}, "format='npz', this run asks for format='ply'"),
        (("--seed", "3"), {}, "seed=0, this run asks for seed=3"),
        (("--normalize", "unit-sphere"), {}, "normalize='none', this run asks for normalize='unit-sphere'"),
        (("--eps", "0.3"), {}, "eps=0.22, this run asks for eps=0.3"),
    ],
)
def test_conflicting_settings_are_refused_naming_the_setting(first_batch, capsys, extra, options, message):
    out = first_batch["out"]
    lines = (out / "manifest.jsonl").read_text()
    files = sorted(out.rglob("*"))
    assert main(_args(first_batch["pattern"], out, *extra, **options)) == 1
    err = capsys.readouterr().err
    assert re.fullmatch(
        rf"surfwbn batch: error: \S*manifest\.jsonl was written with {re.escape(message)}: .*\n", err
    )
    assert (out / "manifest.jsonl").read_text() == lines and sorted(out.rglob("*")) == files


def test_changed_input_is_sampled_again_and_only_it(first_batch, tmp_path, capsys):
    meshes, out = tmp_path / "meshes", tmp_path / "out"
    shutil.copytree(first_batch["root"] / "meshes", meshes)
    shutil.copytree(first_batch["out"], out)
    import trimesh

    trimesh.creation.box(extents=(3.0, 1.0, 1.0)).export(meshes / "solids" / "box.obj")
    before = {path: path.stat().st_mtime_ns for path in out.rglob("*.npz")}
    assert main(_args(meshes / "**" / "*.obj", out, "--workers", "1", quiet=False)) == 1
    total = len(first_batch["meshes"]) + 1
    assert f"{total} shapes: 1 done, {total - 1} skipped" in capsys.readouterr().out
    changed = [path.relative_to(out).as_posix() for path in before if path.stat().st_mtime_ns != before[path]]
    assert changed == ["solids/box.npz"]
    records = {r["output"]: r for r in _manifest_lines(out)}
    assert len(records) == len(_manifest_lines(out)) == total
    box = load_samples(out / "solids" / "box.npz").points
    assert box.shape == (N, 3) and np.ptp(box[:, 0]) > 2.5  # the new, longer box
    assert (
        records["solids/box.npz"]["sha256"]
        == hashlib.sha256((meshes / "solids/box.obj").read_bytes()).hexdigest()
    )


def test_retry_failed_samples_the_failed_shape_again(first_batch, tmp_path, capsys):
    out = tmp_path / "out"
    shutil.copytree(first_batch["out"], out)
    plan = plan_batch(
        find_shapes(first_batch["pattern"], out),
        out,
        read_manifest(out / "manifest.jsonl"),
        retry_failed=True,
    )
    assert [task.output for task in plan.todo] == ["broken/corrupt.npz"]
    assert plan.skipped_failed == 0 and len(plan.skipped) == len(first_batch["meshes"])


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


K_SHAPES, K_POINTS = 8, 160


def test_killed_batch_leaves_no_partial_output_and_the_rerun_completes(tmp_path):
    import trimesh

    meshes, out = tmp_path / "meshes", tmp_path / "out"
    meshes.mkdir()
    for k in range(K_SHAPES):
        trimesh.creation.icosphere(subdivisions=2, radius=1.0 + k).export(meshes / f"sphere{k}.obj")
    argv = [
        sys.executable,
        "-m",
        "surfwbn.cli",
        *_args(meshes / "*.obj", out, "--workers", "2", n=K_POINTS, max_iter=20),
    ]
    process = subprocess.Popen(
        argv, env=_environment(), preexec_fn=os.setsid, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    manifest = out / "manifest.jsonl"
    try:
        deadline = time.monotonic() + 120
        while not (manifest.exists() and manifest.read_text().count("\n") >= 2):
            assert process.poll() is None, process.stderr.read().decode()
            assert time.monotonic() < deadline, "the batch wrote no manifest line in 120 s"
            time.sleep(0.02)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the batch and its worker processes, at once
        process.wait()
        process.stderr.close()
    done_before = [r["output"] for r in read_manifest(manifest).values() if r["status"] == "done"]
    assert 2 <= len(done_before) < K_SHAPES, "the kill came after the end: nothing to resume"
    for path in out.glob("*.npz"):  # whatever was renamed into place is complete
        assert load_samples(path).points.shape == (K_POINTS, 3)

    status, stdout, _ = _run_quietly(
        _args(meshes / "*.obj", out, "--workers", "2", n=K_POINTS, max_iter=20, quiet=False)
    )
    assert status == 0
    skipped = int(re.search(r"(\d+) skipped", stdout).group(1))
    assert skipped >= len(done_before)
    records = _manifest_lines(out)
    names = [f"sphere{k}.npz" for k in range(K_SHAPES)]
    assert sorted(r["output"] for r in records) == names  # one line per shape, no duplicates
    assert all(r["status"] == "done" for r in records)
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["manifest.jsonl", *names]
    assert not list(out.rglob("*.part"))  # temporary files of the killed run are gone
    for k in range(K_SHAPES):
        points = load_samples(out / f"sphere{k}.npz").points
        assert points.shape == (K_POINTS, 3)
        assert np.allclose(np.linalg.norm(points, axis=1), 1.0 + k, rtol=0.05)


def test_external_scheduler_and_worker_on_loopback(tmp_path, capsys):
    meshes, out = tmp_path / "meshes", tmp_path / "out"
    paths = _write_meshes(meshes, shared=())
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "dask"]
    common = dict(env=_environment(), cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    scheduler = subprocess.Popen(
        [*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], **common
    )
    worker = subprocess.Popen(
        [
            *dask,
            "worker",
            address,
            "--nworkers",
            "1",
            "--nthreads",
            "1",
            "--no-dashboard",
            "--local-directory",
            str(tmp_path / "dask"),
            "--death-timeout",
            "60",
        ],
        **common,
    )
    try:
        argv = _args(
            meshes / "**" / "*.obj",
            out,
            "--scheduler",
            address,
            "--connect-timeout",
            "60",
            "--format",
            "ply",
            "--normalize",
            "unit-sphere",
            quiet=False,
        )
        status = main(argv)
        stdout = capsys.readouterr().out
    finally:
        for process in (worker, scheduler):
            process.terminate()
        for process in (worker, scheduler):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
    assert status == 1 and f"{len(paths) + 1} shapes: {len(paths)} done, 0 skipped, 1 failed" in stdout
    records = {r["output"]: r for r in _manifest_lines(out)}
    for name in paths:
        record = records[name.replace(".obj", ".ply")]
        assert record["status"] == "done"
        assert record["worker"].startswith("tcp://127.0.0.1:") and record["worker"] != address
        points = load_samples(out / record["output"]).points
        assert points.shape == (N, 3)
        assert np.linalg.norm(points, axis=1).max() <= 1 + 1e-9  # inside the unit sphere
        assert record["normalization"]["scale"] > 0
    sphere = load_samples(out / "solids" / "sphere.ply").points
    assert np.linalg.norm(sphere, axis=1).min() > 0.95  # an icosphere fills the sphere
    assert records["solids/sphere.ply"]["normalization"]["scale"] == pytest.approx(1 / 1.5)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["{tmp}/nothing/*.obj", "-n", "16", "-o", "{out}"], "no file matches '.*nothing/\\*\\.obj'"),
        (
            ["{tmp}/m/*.obj", "-n", "16", "-o", "{tmp}/m/a.obj/out"],
            "cannot create output folder .*a.obj/out: .* is not a folder",
        ),
        (
            ["{tmp}/m/*.obj", "-n", "16", "-o", "{tmp}/m/notes.txt"],
            "cannot create output folder .*notes.txt: a file of that name exists",
        ),
        (
            [
                "{tmp}/m/*.obj",
                "-n",
                "16",
                "-o",
                "{out}",
                "--scheduler",
                "tcp://127.0.0.1:{port}",
                "--connect-timeout",
                "1",
            ],
            "no Dask scheduler answered at tcp://127.0.0.1:\\d+ within 1 s",
        ),
        (
            ["{tmp}/m/*.obj", "-n", "16", "-o", "{out}", "--scheduler", "nowhere"],
            "bad scheduler address 'nowhere'",
        ),
        (
            [
                "{tmp}/m/*.obj",
                "-n",
                "16",
                "-o",
                "{out}",
                "--scheduler",
                "tcp://127.0.0.1:1",
                "--workers",
                "2",
            ],
            "--workers sets up a local cluster; it cannot be combined with --scheduler",
        ),
        (
            ["{tmp}/m/*.obj", "-n", "16", "-o", "{out}", "--workers", "0"],
            "--workers must be a positive integer, got 0",
        ),
        (["{tmp}/m/*.obj", "-n", "0", "-o", "{out}"], "n must be a positive integer, got 0"),
        (
            ["{tmp}/m/*.obj", "-n", "16", "-o", "{out}", "--max-iter", "0"],
            "max_iter must be a positive integer",
        ),
        (["{tmp}/m/*.obj", "-n", "16", "-o", "{out}", "--eps", "-1"], "eps must be a positive finite number"),
        (
            ["{tmp}/m/*.obj", "-n", "16", "-o", "{out}", "--connect-timeout", "0"],
            "--connect-timeout must be positive",
        ),
    ],
)
def test_bad_input_gives_one_line_and_writes_nothing(tmp_path, capsys, argv, message):
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "a.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "m" / "notes.txt").write_text("")
    filled = [a.format(tmp=tmp_path, out=tmp_path / "out", port=_free_port()) for a in argv]
    start = time.perf_counter()
    assert main(["batch", *filled]) == 1
    assert time.perf_counter() - start < 15
    err = capsys.readouterr().err
    assert re.fullmatch(rf"surfwbn batch: error: {message}.*\n", err), err
    assert not (tmp_path / "out").exists()
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a.obj", "m", "notes.txt"]


def test_unknown_format_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["batch", str(tmp_path / "*.obj"), "-n", "16", "-o", str(tmp_path / "out"), "--format", "xyz"])
    assert exit_info.value.code == 2
    assert re.fullmatch(
        r"surfwbn batch: error: argument --format: invalid choice: 'xyz'.*\n", capsys.readouterr().err
    )


# -- the library pieces, without a cluster ------------------------------------------------------


def test_find_shapes_keeps_subfolders_apart_and_refuses_collisions(tmp_path):
    for folder in ("x", "y"):
        (tmp_path / "in" / folder).mkdir(parents=True)
        (tmp_path / "in" / folder / "model.obj").write_text("")
    (tmp_path / "in" / "z").symlink_to(tmp_path / "in" / "x")  # a linked folder keeps its name
    shapes = find_shapes(str(tmp_path / "in" / "**" / "*.obj"), tmp_path / "out")
    assert [output for _, output in shapes] == ["x/model.npz", "y/model.npz", "z/model.npz"]
    (tmp_path / "in" / "z").unlink()
    assert all(source.is_absolute() for source, _ in shapes)
    assert [o for _, o in find_shapes(str(tmp_path / "in" / "*" / "model.obj"), tmp_path / "o", "ply")] == [
        "x/model.ply",
        "y/model.ply",
    ]
    (tmp_path / "in" / "x" / "model.stl").write_text("")
    with pytest.raises(
        ValueError, match=r"model\.obj and .*model\.stl would both be written to x/model\.npz"
    ):
        find_shapes(str(tmp_path / "in" / "**" / "model.*"), tmp_path / "out")
    # outputs inside the pattern's reach are not inputs
    (tmp_path / "in" / "x" / "model.stl").unlink()
    (tmp_path / "in" / "out").mkdir()
    (tmp_path / "in" / "out" / "old.obj").write_text("")
    assert len(find_shapes(str(tmp_path / "in" / "**" / "*.obj"), tmp_path / "in" / "out")) == 2


def _folder_of_shapes(root: Path) -> Path:
    # two meshes, one below a subfolder, a cloud, and files that are none (a note, an OBJ's
    # material and texture, a hidden file, a hidden folder's mesh)
    for name in ("a.obj", "sub/b.ply", "sub/deeper/c.xyz", "notes.txt", "a.mtl", "sub/a.png", ".DS_Store"):
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text("")
    (root / ".git").mkdir()
    (root / ".git" / "d.obj").write_text("")
    return root


def test_find_inputs_takes_folders_files_and_patterns_alike(tmp_path, monkeypatch):
    folder = _folder_of_shapes(tmp_path / "six")
    outputs = ["a.npz", "sub/b.npz", "sub/deeper/c.npz"]
    ignored = {"notes.txt", "a.mtl", "a.png"}
    monkeypatch.chdir(tmp_path)
    expanded = sorted(str(p) for p in Path("six").iterdir() if not p.name.startswith("."))  # six/*
    for inputs in ("six", str(folder), expanded, "six/*", "six/**/*"):
        found = find_inputs(inputs, tmp_path / "out")
        assert sorted(output for _, output in found.shapes) == outputs, inputs
        assert {path.name for path in found.ignored} == ignored, inputs
        assert all(path.is_absolute() for path, _ in found.shapes)
    # a pattern of one kind, a file named twice, and several folders: outputs below the
    # folder they share
    assert [o for _, o in find_shapes("six/**/*.obj", "out")] == ["a.npz"]
    assert [o for _, o in find_shapes(["six/a.obj", "six/./a.obj", str(folder / "a.obj")], "out")] == [
        "a.npz"
    ]
    (tmp_path / "seven").mkdir()
    (tmp_path / "seven" / "e.stl").write_text("")
    both = find_inputs(["six/sub", "seven"], "out", "ply")
    assert [o for _, o in both.shapes] == ["six/sub/b.ply", "six/sub/deeper/c.ply", "seven/e.ply"]
    assert [p.name for p in both.ignored] == ["a.png"]
    # the output folder inside an input is not searched
    assert len(find_inputs("six", folder / "sub").shapes) == 1


def test_find_inputs_errors_name_the_input(tmp_path, monkeypatch):
    monkeypatch.chdir(_folder_of_shapes(tmp_path))
    with pytest.raises(ValueError, match=r"^no such file or folder: six$"):
        find_inputs(["sub", "six"], "out")
    with pytest.raises(ValueError, match=r"^no file matches 'sub/\*\.obj'$"):
        find_inputs("sub/*.obj", "out")
    with pytest.raises(
        ValueError, match=r"^no mesh or point cloud in 'notes\.txt', 'a\.mtl' \(2 other files\)$"
    ):
        find_inputs(["notes.txt", "a.mtl"], "out")
    with pytest.raises(ValueError, match=r"no input given"):
        find_inputs([], "out")


def test_a_batch_of_a_folder_resumes_the_batch_of_its_pattern(first_batch, tmp_path):
    # the folder, a shell's expansion of folder/* and the quoted pattern give the same
    # outputs: a rerun under any of them finds every shape done (no cluster is started), and
    # names the file that is no shape on one line
    meshes, out = tmp_path / "meshes", tmp_path / "out"
    shutil.copytree(first_batch["root"] / "meshes", meshes)
    shutil.copytree(first_batch["out"], out)
    (meshes / "notes.txt").write_text("not a mesh\n")
    shapes = len(first_batch["meshes"]) + 1  # and the corrupt one, recorded as failed
    for inputs in ([str(meshes)], sorted(str(p) for p in meshes.iterdir()), [str(meshes / "**" / "*")]):
        argv = ["batch", *inputs, "-o", str(out), "-n", str(N), "--max-iter", "15"]  # first_batch's
        status, stdout, stderr = _run_quietly(argv)
        assert status == 1  # the corrupt mesh failed before and is not retried
        assert f"{shapes} shapes: 0 done, {shapes} skipped" in stdout, stdout
        left_out = [line for line in stderr.splitlines() if "left out" in line]
        assert left_out == [
            f"surfwbn batch: left out 1 file that is not a mesh or point cloud: {meshes / 'notes.txt'}"
        ]
    assert "Traceback" not in stderr


def test_manifest_drops_a_torn_last_line_and_keeps_the_last_record(tmp_path):
    path = tmp_path / "manifest.jsonl"
    write_manifest(path, [{"output": "a.npz", "status": "failed"}, {"output": "b.npz", "status": "done"}])
    with open(path, "a") as handle:
        handle.write(json.dumps({"output": "a.npz", "status": "done"}) + "\n")
        handle.write('{"output": "c.npz", "sta')  # killed while writing
    records = read_manifest(path)
    assert sorted(records) == ["a.npz", "b.npz"] and records["a.npz"]["status"] == "done"
    path.write_text('{"output": "a.npz"}\nnot json\n{"output": "b.npz"}\n')
    with pytest.raises(ValueError, match=r"manifest\.jsonl: line 2 is not a manifest record"):
        read_manifest(path)
    assert read_manifest(tmp_path / "missing.jsonl") == {}


def test_check_settings_names_the_first_differing_setting():
    records = {"a.npz": {"settings": BatchSettings(n=100).as_dict()}}
    check_settings(records, BatchSettings(n=100), "m.jsonl")
    with pytest.raises(ValueError, match=r"m\.jsonl was written with n=100, this run asks for n=200"):
        check_settings(records, BatchSettings(n=200), "m.jsonl")
    with pytest.raises(
        ValueError, match=r"written with normalize='none', this run asks for normalize='unit-sphere'"
    ):
        check_settings(records, BatchSettings(n=100, normalize="unit-sphere"), "m.jsonl")


def test_plan_skips_only_unchanged_inputs_with_their_output(tmp_path):
    (tmp_path / "a.obj").write_text("a")
    (tmp_path / "b.obj").write_text("b")
    (tmp_path / "c.obj").write_text("c")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "a.npz").write_text("")
    digest = {name: hashlib.sha256(name.encode()).hexdigest() for name in "abc"}
    kept = {"output_bytes": 0, "output_sha256": hashlib.sha256(b"").hexdigest()}  # of the empty a.npz
    records = {
        "a.npz": {"output": "a.npz", "sha256": digest["a"], "status": "done", **kept},
        "b.npz": {"output": "b.npz", "sha256": digest["b"], "status": "done"},  # output gone
        "c.npz": {"output": "c.npz", "sha256": digest["a"], "status": "done"},  # input changed
    }
    shapes = find_shapes(str(tmp_path / "*.obj"), tmp_path / "out")
    plan = plan_batch(shapes, tmp_path / "out", records)
    assert [task.output for task in plan.todo] == ["b.npz", "c.npz"]
    assert [task.sha256 for task in plan.todo] == [digest["b"], digest["c"]]
    assert [record["output"] for record in plan.skipped] == ["a.npz"] and plan.total == 3


def test_sample_shape_reports_a_bad_mesh_instead_of_raising(tmp_path):
    bad = tmp_path / "flat.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    samples = sample_shape(bad, BatchSettings(n=16))
    assert samples.points is None and re.fullmatch(r".*flat\.obj: .*zero area.*", samples.error)
    missing = sample_shape(tmp_path / "missing.obj", BatchSettings(n=16))
    assert re.fullmatch(r"mesh file not found: .*missing\.obj", missing.error)


def test_unit_sphere_normalization_is_exact_and_reversible(tmp_path):
    import trimesh

    mesh = trimesh.creation.box(extents=(2.0, 4.0, 6.0))
    mesh.apply_translation([10.0, -5.0, 3.0])
    path = tmp_path / "box.obj"
    mesh.export(path)
    surface = load_surface(path)
    moved, center, scale = normalize_unit_sphere(surface)
    assert np.allclose(center, [10.0, -5.0, 3.0]) and scale == pytest.approx(1 / np.sqrt(1 + 4 + 9))
    assert np.linalg.norm(moved.vertices, axis=1).max() == pytest.approx(1.0)
    assert moved.area == pytest.approx(surface.area * scale**2) and moved.area == pytest.approx(88 / 14)
    config = dataclasses.replace(BATCH_CONFIG, max_iter=10)
    unit = sample_shape(path, BatchSettings(n=64, normalize="unit-sphere", config=config))
    assert unit.points.shape == (64, 3) and np.linalg.norm(unit.points, axis=1).max() <= 1 + 1e-12
    assert distance_to_mesh(moved, unit.points).max() < 1e-12
    # the recorded centre and scale take the samples back onto the input mesh
    back = np.asarray(unit.points) / unit.normalization["scale"] + np.asarray(unit.normalization["center"])
    assert distance_to_mesh(surface, back).max() < 1e-9
    assert np.allclose(unit.normals, surface.face_normals[unit.face_index])
    assert unit.file_settings["normalize_scale"] == pytest.approx(scale)


def test_output_folder_is_locked_and_cleans_temporary_files(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".a.npz.x1.part").write_text("half")
    (out / "sub").mkdir()
    (out / "sub" / ".b.npz.x2.part").write_text("half")
    (out / "keep.npz").write_text("")
    with output_folder(out):
        assert sorted(p.name for p in out.rglob("*") if p.suffix == ".part") == []
        assert (out / "keep.npz").exists()
        with pytest.raises(OSError, match=r"another batch is writing to .*out"):
            with output_folder(out):
                pass
    with pytest.raises(RuntimeError):
        with output_folder(tmp_path / "new" / "deep"):
            raise RuntimeError
    assert not (tmp_path / "new" / "deep").exists()  # a folder made for a failed run is removed


@pytest.mark.slow
def test_terminated_batch_stops_its_cluster_and_says_so(tmp_path):
    import trimesh

    meshes, out = tmp_path / "meshes", tmp_path / "out"
    meshes.mkdir()
    for k in range(6):
        trimesh.creation.icosphere(subdivisions=3, radius=1.0 + k).export(meshes / f"sphere{k}.obj")
    argv = [sys.executable, "-m", "surfwbn.cli", *_args(meshes / "*.obj", out, "--workers", "2", n=2000)]
    process = subprocess.Popen(argv, env=_environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    manifest = out / "manifest.jsonl"
    deadline = time.monotonic() + 120
    while not (manifest.exists() and manifest.read_text().count("\n") >= 1):
        assert process.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    found = subprocess.run(["pgrep", "-P", str(process.pid)], capture_output=True, text=True)
    children = found.stdout.split()
    workers = [pid for pid in children if "spawn_main" in Path(f"/proc/{pid}/cmdline").read_text()]
    assert len(workers) == 2
    process.send_signal(signal.SIGTERM)  # the batch only, not its workers: it must stop them
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130 and stderr.decode() == "surfwbn: interrupted\n"
    deadline = time.monotonic() + 10
    while [pid for pid in workers if Path(f"/proc/{pid}").exists()] and time.monotonic() < deadline:
        time.sleep(0.1)
    assert [pid for pid in workers if Path(f"/proc/{pid}").exists()] == []  # stopped with the batch
    records = _manifest_lines(out)
    assert 1 <= len(records) < 6
    assert all(load_samples(out / r["output"]).points.shape == (2000, 3) for r in records)


def test_lock_file_is_gone_after_a_batch(first_batch, tmp_path):
    assert not (first_batch["out"] / ".surfwbn-batch.lock").exists()
    with output_folder(tmp_path / "out") as out:
        assert (out / ".surfwbn-batch.lock").exists()
    assert [p.name for p in (tmp_path / "out").iterdir()] == []


def test_truncated_output_is_sampled_again_to_the_same_bytes(first_batch, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(first_batch["out"], out)
    box = out / "solids" / "box.npz"
    complete = box.read_bytes()
    box.write_bytes(complete[:100])
    status, stdout, _ = _run_quietly(_args(first_batch["pattern"], out, "--workers", "1", quiet=False))
    total = len(first_batch["meshes"]) + 1
    assert f"{total} shapes: 1 done, {total - 1} skipped" in stdout and status == 1
    assert box.read_bytes() == complete  # resampled, to the bytes of the first run
    record = read_manifest(out / "manifest.jsonl")["solids/box.npz"]
    assert record["output_bytes"] == len(complete)
    assert record["output_sha256"] == hashlib.sha256(complete).hexdigest()


def test_an_output_name_too_long_fails_alone_and_long_legal_names_work(tmp_path, monkeypatch):
    import trimesh

    import surfwbn.exchange.atomic

    meshes, out = tmp_path / "meshes", tmp_path / "out"
    meshes.mkdir()
    sphere = trimesh.creation.icosphere(subdivisions=2)
    long_legal = "a" * 240 + ".obj"  # its output name is 244 characters, legal
    too_long = "b" * 248 + ".obj"  # 252 characters, as its output name: too long for the output's
    for name in ("sphere.obj", long_legal, too_long):
        (meshes / name).write_text(sphere.export(file_type="obj"))
    # the output folder on a file system of shorter names than the inputs' (an output's name
    # is its input's, its extension replaced by one as long)
    monkeypatch.setattr(surfwbn.exchange.atomic, "_name_max", lambda folder: 250)
    status, stdout, stderr = _run_quietly(_args(meshes / "*", out, "--workers", "1", quiet=False))
    assert status == 1 and "3 shapes: 2 done, 0 skipped, 1 failed" in stdout
    records = read_manifest(out / "manifest.jsonl")
    failed = records["b" * 248 + ".npz"]
    assert failed["status"] == "failed" and "file name is 252 bytes long" in failed["error"]
    assert load_samples(out / "sphere.npz").points.shape == (N, 3)
    assert load_samples(out / long_legal.replace(".obj", ".npz")).points.shape == (N, 3)
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # no lock, no temporaries
    # the rerun skips the done ones and the failed one, and aborts nothing
    status, stdout, _ = _run_quietly(_args(meshes / "*", out, "--workers", "1", quiet=False))
    assert "3 shapes: 0 done, 3 skipped" in stdout


def test_two_classes_and_geodesic_metric_reach_every_shape(tmp_path):
    import trimesh

    (tmp_path / "in").mkdir()
    trimesh.creation.icosphere(subdivisions=2).export(tmp_path / "in" / "ball.obj")
    out = tmp_path / "out"
    argv = _args(tmp_path / "in" / "*.obj", out, "--workers", "1", "--metric", "geodesic", n=0, max_iter=4)
    argv[argv.index("-n") + 1] = "30,20"
    status, _, stderr = _run_quietly(argv)
    assert status == 0, stderr
    (record,) = _manifest_lines(out)
    assert record["status"] == "done" and record["points"] == 50
    assert record["settings"]["n"] == [30, 20] and record["settings"]["metric"] == "geodesic"
    samples = load_samples(out / "ball.npz")
    assert np.bincount(samples.classes).tolist() == [30, 20]
    assert samples.settings["metric"] == "geodesic"
    assert distance_to_mesh(load_surface(tmp_path / "in" / "ball.obj"), samples.points).max() < 1e-9
    # resuming with one class, or the other metric, is refused by the manifest's settings
    assert main(_args(tmp_path / "in" / "*.obj", out, "--workers", "1", n=50, max_iter=4)) == 1


def test_batch_settings_take_classes_and_record_the_iteration_cap():
    from surfwbn.sampler import SamplerConfig

    one, two = BatchSettings(n=100), BatchSettings(n=[60, 40])
    assert (one.total, one.n_classes, two.total, two.n_classes, two.n) == (100, 1, 100, 2, (60, 40))
    assert one.as_dict()["max_iter"] == SamplerConfig().iteration_cap(1)
    assert two.as_dict()["max_iter"] == SamplerConfig().iteration_cap(2) and two.as_dict()["n"] == [60, 40]
    with pytest.raises(ValueError, match=r"^n must be a positive integer, got 0$"):
        BatchSettings(n=(60, 0))
    with pytest.raises(ValueError, match=r"^n must be a positive integer or one per class, got none$"):
        BatchSettings(n=())


# -- a target density per mesh ------------------------------------------------------------------


def _plane_ply(path: Path, weight: bool = True, cells: int = 12) -> None:
    """The unit square as a PLY grid; with ``weight``, a vertex property 4 on x < 0.5 and 1 beyond."""
    import trimesh
    from trimesh.exchange.ply import export_ply

    ticks = np.linspace(0.0, 1.0, cells + 1)
    x, y = np.meshgrid(ticks, ticks, indexing="ij")
    vertices = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    corner = (np.arange(cells)[:, None] * (cells + 1) + np.arange(cells)[None, :]).ravel()
    faces = np.vstack(
        [
            np.column_stack([corner, corner + cells + 1, corner + cells + 2]),
            np.column_stack([corner, corner + cells + 2, corner + 1]),
        ]
    )
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    if weight:
        mesh.vertex_attributes["weight"] = np.where(vertices[:, 0] < 0.5, 4.0, 1.0)
    path.write_bytes(export_ply(mesh, vertex_normal=False, include_attributes=weight))


def test_density_from_ply_properties_moves_samples_and_a_mesh_without_them_fails_alone(tmp_path):
    (tmp_path / "in").mkdir()
    for name in ("p", "q"):
        _plane_ply(tmp_path / "in" / f"{name}.ply")
    _plane_ply(tmp_path / "in" / "bare.ply", weight=False)
    out = tmp_path / "out"
    status, _, stderr = _run_quietly(
        _args(tmp_path / "in" / "*.ply", out, "--workers", "1", "--density", "weight")
    )
    assert status == 1  # the mesh without the property failed
    records = {r["output"]: r for r in _manifest_lines(out)}
    bare = records["bare.npz"]
    assert bare["status"] == "failed" and not (out / "bare.npz").exists()
    assert re.fullmatch(r".*bare\.ply: no vertex property 'weight' \(it has: none\)", bare["error"])
    for name in ("p", "q"):
        assert records[f"{name}.npz"]["status"] == "done"
        assert records[f"{name}.npz"]["settings"]["density"] == "weight"
        samples = load_samples(out / f"{name}.npz")
        assert samples.points.shape == (N, 3) and samples.settings["density"] == "weight"
        # 4 against 1 on equal halves: 80 % of the mass on x < 0.5; uniform would give 50 %
        assert np.mean(samples.points[:, 0] < 0.5) > 0.7
    # a rerun without the density is refused: it is one of the settings
    assert main(_args(tmp_path / "in" / "*.ply", out)) == 1


def test_density_pattern_per_mesh_a_missing_file_and_a_changed_file(tmp_path, monkeypatch):
    import trimesh

    monkeypatch.chdir(tmp_path)
    (tmp_path / "in").mkdir()
    (tmp_path / "densities").mkdir()
    for name in ("a", "b", "c"):
        sphere = trimesh.creation.icosphere(subdivisions=2)
        sphere.export(tmp_path / "in" / f"{name}.obj")
        if name != "c":  # c has no density file
            np.save(tmp_path / "densities" / f"{name}.npy", np.ones(len(sphere.vertices)))
    out = tmp_path / "out"
    argv = _args("in/*.obj", out, "--workers", "1", "--density", "densities/{stem}.npy", quiet=False)
    status, stdout, stderr = _run_quietly(argv)
    assert status == 1 and "3 shapes: 2 done, 0 skipped, 1 failed" in stdout
    records = {r["output"]: r for r in _manifest_lines(out)}
    missing = tmp_path / "densities" / "c.npy"
    assert records["c.npz"]["status"] == "failed"
    assert records["c.npz"]["error"] == f"density file not found: {missing}"
    assert records["c.npz"]["density_sha256"] is None
    for name in ("a", "b"):
        density = tmp_path / "densities" / f"{name}.npy"
        assert records[f"{name}.npz"]["density_file"] == str(density)
        assert records[f"{name}.npz"]["density_sha256"] == hashlib.sha256(density.read_bytes()).hexdigest()
        assert load_samples(out / f"{name}.npz").settings["density"] == str(density)
    # b's density changes (denser on the upper half) and c's appears: those two are sampled again
    vertices = trimesh.creation.icosphere(subdivisions=2).vertices
    np.save(tmp_path / "densities" / "b.npy", np.where(vertices[:, 2] > 0, 9.0, 1.0))
    np.save(missing, np.ones(len(vertices)))
    before = {path.name: path.stat().st_mtime_ns for path in out.glob("*.npz")}
    status, stdout, _ = _run_quietly(argv)
    assert status == 0 and "3 shapes: 2 done, 1 skipped, 0 failed" in stdout
    assert (out / "a.npz").stat().st_mtime_ns == before["a.npz"]
    assert (out / "b.npz").stat().st_mtime_ns != before["b.npz"]
    assert np.mean(load_samples(out / "b.npz").points[:, 2] > 0) > 0.75  # 90 % of the mass above
    assert load_samples(out / "c.npz").points.shape == (N, 3)
    # nothing changed: everything is skipped, no cluster started
    status, stdout, _ = _run_quietly(argv)
    assert status == 0 and "3 shapes: 0 done, 3 skipped, 0 failed" in stdout


def test_a_density_file_of_the_wrong_length_fails_naming_the_file(tmp_path):
    import trimesh

    trimesh.creation.icosphere(subdivisions=1).export(tmp_path / "ball.obj")
    np.save(tmp_path / "ball.npy", np.ones(5))
    settings = BatchSettings(n=16, density=str(tmp_path / "{stem}.npy"))
    assert settings.density_file(tmp_path / "ball.obj") == tmp_path / "ball.npy"
    samples = sample_shape(tmp_path / "ball.obj", settings)
    assert samples.points is None
    assert re.fullmatch(r".*ball\.npy: density must have one value per vertex \(42\), got 5", samples.error)
    np.save(tmp_path / "ball.npy", np.ones((2, 42)))
    assert re.fullmatch(
        r".*ball\.npy: 2 density rows for 1 classes", sample_shape(tmp_path / "ball.obj", settings).error
    )
    # property names with a mesh that is not a PLY
    samples = sample_shape(tmp_path / "ball.obj", BatchSettings(n=16, density="weight"))
    assert re.fullmatch(r".*ball\.obj: density 'weight': a vertex property needs a PLY mesh.*", samples.error)


@pytest.mark.parametrize(
    ("rule", "message"),
    [
        (
            "densities/bunny.npy",
            r"density 'densities/bunny\.npy': a file per mesh needs \{stem\} in its path",
        ),
        ("densities/{stem}.txt", r"density 'densities/\{stem\}\.txt': a path pattern must name \.npy files"),
        ("a,,b", r"density 'a,,b': a vertex property name is empty"),
        ("a,b,c", r"density names 3 vertex properties; give 1 or 2 \(one per class\)"),
    ],
)
def test_bad_density_rule_gives_one_line_and_writes_nothing(tmp_path, capsys, rule, message):
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "a.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    argv = [
        "batch",
        str(tmp_path / "m" / "*.obj"),
        "-n",
        "8,8",
        "-o",
        str(tmp_path / "out"),
        "--density",
        rule,
    ]
    assert main(argv) == 1
    assert re.fullmatch(rf"surfwbn batch: error: {message}.*\n", capsys.readouterr().err)
    assert not (tmp_path / "out").exists()
    with pytest.raises(ValueError, match=message):
        BatchSettings(n=(8, 8), density=rule)


def test_batch_settings_density_is_a_string_and_joins_the_settings():
    with pytest.raises(TypeError, match=r"^density must be a string \(vertex property names or a path"):
        BatchSettings(n=10, density=3)
    assert BatchSettings(n=(5, 5), density="u, v").density_names == ("u", "v")
    assert BatchSettings(n=10, density="d/{stem}.npy").density_names is None
    assert BatchSettings(n=10, density="w").as_dict()["density"] == "w"
    assert "density" not in BatchSettings(n=10).as_dict()
    assert BatchSettings(n=10, density="w").density_file("x.ply") is None
