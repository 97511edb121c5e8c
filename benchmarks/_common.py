"""What the benchmark scripts share: the shared meshes, the machine header, writing results.

The scripts run from a checkout (``python benchmarks/<script>.py``) and import this module
as their sibling; it puts the checkout on the import path once, for ``data_gen``, which is
not installed with the package. Every script writes its JSON and a Markdown table to
``benchmarks/results/`` by default, both headed by the machine (platform, CPU model,
cores, memory), the date, the command and the thread settings: a time means nothing
without them.
"""

from __future__ import annotations

import json
import os
import platform
import sys
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from data_gen.shared import shared_mesh, shared_meshes_dir  # noqa: E402

__all__ = ["RESULTS", "find_mesh", "machine", "header", "shared_mesh", "shared_meshes_dir", "write_results"]

RESULTS = ROOT / "benchmarks" / "results"


def find_mesh(folder: Path | None, name: str) -> Path | None:
    """``folder / name`` where that file exists, else None (also for no folder)."""
    if folder is None or not (folder / name).is_file():
        return None
    return folder / name


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_gb() -> float | None:
    try:
        return round(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30, 1)
    except (OSError, ValueError, AttributeError):
        return None


def _numba_threads() -> int | None:
    try:
        import numba
    except ImportError:
        return None
    return int(numba.config.NUMBA_NUM_THREADS)


def _command() -> str:
    # paths in or beside the checkout written relative to it, so that no machine's paths show
    arguments = [
        argument.replace(str(ROOT) + os.sep, "").replace(str(ROOT.parent) + os.sep, "../")
        for argument in sys.argv[1:]
    ]
    return " ".join(["python", f"benchmarks/{Path(sys.argv[0]).name}", *arguments])


def machine() -> dict:
    """The machine and settings a run was measured under, for the results' header."""
    try:
        load = round(os.getloadavg()[0], 2)
    except OSError:
        load = None
    return {
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": _command(),
        "platform": platform.platform(),
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "memory_gb": _memory_gb(),
        "python": platform.python_version(),
        "numba_threads": _numba_threads(),
        # unset: KD-tree queries on every core (one thread below 20,000 query points)
        "surfwbn_threads": os.environ.get("SURFWBN_THREADS") or None,
        "load_average_at_start": load,
    }


def header(info: dict) -> str:
    """The machine as one Markdown paragraph."""
    threads = info["surfwbn_threads"] or "all cores"
    date = info["date"][:16].replace("T", " ")
    return (
        f"Measured {date} UTC with `{info['command']}` on {info['cpu']}, {info['cores']} cores, "
        f"{info['memory_gb']} GB ({info['platform']}, Python {info['python']}); compiled loops on "
        f"{info['numba_threads']} numba threads, KD-tree queries on {threads}; load average "
        f"{info['load_average_at_start']} at the start."
    )


def _plain(value):
    # numpy scalars and arrays as JSON numbers and lists
    if hasattr(value, "tolist"):
        return value.tolist()
    return float(value)


def write_results(path: Path, title: str, data: dict, table: str, info: dict | None = None) -> None:
    """Write ``data`` as JSON to ``path`` and ``table`` as Markdown beside it, with the header.

    Parameters
    ----------
    path : Path
        The JSON file; the Markdown goes to the same name with ``.md``.
    title : str
        The Markdown's heading (the script's first docstring line).
    data : dict
        The measurements; written with a ``machine`` entry in front.
    table : str
        The Markdown tables, as printed.
    info : dict, optional
        :func:`machine` taken at the start of the run (taken now if omitted).
    """
    info = machine() if info is None else info
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"machine": info, **data}, indent=2, default=_plain) + "\n")
    markdown = path.with_suffix(".md")
    markdown.write_text(f"# {title}\n\n{header(info)}\n\n{table.strip()}\n")
    print(f"wrote {path} and {markdown.name}", file=sys.stderr)
