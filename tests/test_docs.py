"""The README and docs/*.md, run: every Python block as written, every ``surfwbn`` command line parsed.

Each ```` ```python ```` block runs as a script of its own, as a reader who copies one block
would run it, in a fresh folder that holds the files the examples name (:func:`example_folder`):

- ``bunny.obj``: the bundled mesh (spot), under the name the examples use;
- ``meshes/``: the bundled mesh and a sphere in a subfolder, for the batch examples.

No block is changed before it runs. A block whose run takes more than a few seconds on two
cores is marked by the line ``<!-- slow -->`` just above it and runs with ``-m slow``.
Every line of a ```` ```sh ```` block that starts with ``surfwbn`` or ``python -m surfwbn``
must be accepted by the command line's parser (its files need not exist).
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
SLOW = "<!-- slow -->"


@dataclass(frozen=True)
class Block:
    """One fenced block of a page: its language, code, first line and whether it is marked slow."""

    page: Path
    language: str
    code: str
    line: int
    slow: bool

    @property
    def name(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of a Markdown page, in order."""
    text = page.read_text(encoding="utf-8")
    found = []
    for match in FENCE.finditer(text):
        before = text[: match.start()].rstrip("\n").rsplit("\n", 1)[-1].strip()
        line = text.count("\n", 0, match.start()) + 1
        found.append(Block(page, match.group(1), match.group(2), line, before == SLOW))
    return found


PYTHON = [block for page in PAGES for block in blocks(page) if block.language == "python"]
SHELL = [block for page in PAGES for block in blocks(page) if block.language in ("sh", "bash", "shell")]


def example_folder(folder: Path) -> Path:
    """Fill ``folder`` with the files the documentation's examples name; returns it."""
    from data_gen.meshes import sphere
    from surfwbn.exchange import bundled_mesh_path, save_mesh

    shutil.copyfile(bundled_mesh_path(), folder / "bunny.obj")
    (folder / "meshes" / "round").mkdir(parents=True)
    shutil.copyfile(bundled_mesh_path(), folder / "meshes" / "spot.obj")
    vertices, faces = sphere()
    save_mesh(folder / "meshes" / "round" / "sphere.obj", vertices, faces)
    return folder


def test_every_python_fence_is_found():
    # the pattern finds every block the pages open, so none is left unchecked
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        assert len([b for b in blocks(page) if b.language == "python"]) == text.count("```python")
        # every marker stands just above a block, so none marks nothing
        markers = [line for line in text.splitlines() if line.strip() == SLOW]
        assert len(markers) == len([b for b in blocks(page) if b.slow])
    assert len([b for b in PYTHON if b.page.name == "README.md"]) >= 5
    assert 1 <= len([b for b in PYTHON if b.slow]) < len(PYTHON) / 2


@pytest.mark.parametrize(
    "block",
    [pytest.param(b, id=b.name, marks=[pytest.mark.slow] if b.slow else []) for b in PYTHON],
)
def test_python_block_runs_as_written(block, tmp_path):
    folder = example_folder(tmp_path)
    script = folder / "example.py"
    script.write_text(block.code, encoding="utf-8")
    done = subprocess.run(
        [sys.executable, script.name],
        cwd=folder,
        capture_output=True,
        text=True,
        timeout=900,
        env={**_environment(), "MPLBACKEND": "Agg"},
    )
    assert done.returncode == 0, f"{block.name} failed:\n{block.code}\n{done.stderr[-3000:]}"
    assert "Traceback" not in done.stderr


def _environment() -> dict:
    import os

    # the checkout's data_gen importable as in the tests; no display for a viewer to open
    environment = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    environment["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    return environment


def _command_lines(block: Block) -> list[list[str]]:
    lines = []
    for line in block.code.replace("\\\n", " ").splitlines():
        words = shlex.split(line, comments=True)
        if words[:1] == ["surfwbn"]:
            lines.append(words[1:])
        elif words[:3] == ["python", "-m", "surfwbn"]:
            lines.append(words[3:])
    return lines


COMMANDS = [(block.name, words) for block in SHELL for words in _command_lines(block)]


def test_the_readme_shows_commands():
    assert len([name for name, _ in COMMANDS if name.startswith("README.md")]) >= 10


@pytest.mark.parametrize(("where", "words"), COMMANDS, ids=[f"{n}:{w[0]}" for n, w in COMMANDS])
def test_command_line_of_the_docs_parses(where, words):
    from surfwbn.cli import _build_parser

    try:
        args = _build_parser().parse_args(words)
    except SystemExit as stop:
        pytest.fail(f"{where}: `surfwbn {shlex.join(words)}` is refused (exit {stop.code})")
    assert args.command == words[0]


def test_python_m_surfwbn_is_the_command(tmp_path):
    # `python -m surfwbn` where the script is not on the path: same parser, same program name
    run = [sys.executable, "-m", "surfwbn"]
    version = subprocess.run([*run, "--version"], capture_output=True, text=True, timeout=120)
    assert version.returncode == 0 and version.stdout.startswith("surfwbn ")
    wrong = subprocess.run([*run, "sampel"], capture_output=True, text=True, timeout=120)
    assert wrong.returncode == 2 and "did you mean 'sample'?" in wrong.stderr
    assert wrong.stderr.startswith("surfwbn: error:")
    out = tmp_path / "square.npz"
    done = subprocess.run(
        [*run, "sample", "--square", "-n", "64", "--max-iter", "2", "-o", str(out), "-q"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    from surfwbn.exchange import load_samples

    assert load_samples(out).points.shape == (64, 3)


PICTURE = re.compile(r"!\[[^\]]*\]\(([^)\s]+)\)")
GALLERY = ROOT / "docs" / "gallery.md"


def test_every_picture_the_pages_show_is_committed():
    # mkdocs --strict builds the site only with every picture there; the README's too
    shown = []
    for page in PAGES:
        for link in PICTURE.findall(page.read_text(encoding="utf-8")):
            assert "://" not in link, f"{page.name} shows a picture from elsewhere: {link}"
            path = (page.parent / link).resolve()
            assert path.is_file(), f"{page.relative_to(ROOT)} shows {link}, which is missing"
            shown.append(path)
    assert (ROOT / "docs" / "gallery" / "bunny_two_classes.png").resolve() in shown


def test_the_gallery_shows_each_kind_of_picture_small():
    text = GALLERY.read_text(encoding="utf-8")
    names = {(GALLERY.parent / link).resolve() for link in PICTURE.findall(text)}
    committed = set((ROOT / "docs" / "gallery").glob("*.png"))
    assert {path.resolve() for path in committed} == names  # none missing, none left over
    for kind in ("Open3D", "point-cloud-utils", "spectr", "class", "density", "uneven", "reconstruct"):
        assert kind in text, f"the gallery has no picture of {kind!r}"
    assert "stippl" in text.lower() and "surfwbn view" in text
    sizes = {path.name: path.stat().st_size for path in committed}
    assert max(sizes.values()) < 800_000 and sum(sizes.values()) < 5_000_000, sizes
    # each picture's caption names the commands that drew it
    assert text.count("```sh") == len(names)
