"""Responsiveness of the viewer: time per step and per frame for 5,000 samples on the bunny.

A step is one ``press_step`` (one sampler iteration through the step API); a frame is a
step plus the redraw of the off-screen window (spheres rebuilt, rendered). Also the set-up
a change of n costs (``set_count``: quadrature, measures, projector) and the Open3D
Poisson-disk peer of the side-by-side view.

    python benchmarks/bench_viewer.py [--mesh FILE] [--n 5000] [--steps 30] [--out FILE]

Writes ``benchmarks/results/bench_viewer.json`` and ``.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import _common
import numpy as np


def _seconds(action) -> tuple[float, object]:
    start = time.perf_counter()
    value = action()
    return time.perf_counter() - start, value


def _summary(times: list[float]) -> dict:
    values = np.asarray(times)
    return {
        "median_s": float(np.median(values)),
        "mean_s": float(values.mean()),
        "max_s": float(values.max()),
        "count": len(values),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--mesh",
        type=Path,
        default=_common.shared_mesh("stanford-bunny.obj"),
        help="mesh file (default: the bunny)",
    )
    parser.add_argument("--n", type=int, default=5000, help="samples (default 5000)")
    parser.add_argument("--steps", type=int, default=30, help="steps timed (default 30)")
    parser.add_argument("--out", type=Path, default=_common.RESULTS / "bench_viewer.json")
    args = parser.parse_args(argv)
    info = _common.machine()
    if args.mesh is None or not args.mesh.is_file():
        print(f"mesh not found: {args.mesh or 'stanford-bunny.obj in the shared meshes'}", file=sys.stderr)
        return 1

    import surfwbn_viewer as viewer
    from surfwbn_viewer.window import draw, make_plotter

    from surfwbn.exchange import load_surface

    surface = load_surface(args.mesh)
    setup, state = _seconds(lambda: viewer.new_state(surface, args.n, seed=0, max_iter=args.steps * 3))
    recount, state = _seconds(lambda: viewer.set_count(state, args.n))
    steps = []
    for _ in range(args.steps):
        took, state = _seconds(lambda state=state: viewer.press_step(state))
        steps.append(took)

    plotter = make_plotter(off_screen=True, window_size=(1200, 800))
    draw(plotter, state, reset_camera=True)
    frames, redraws = [], []
    for _ in range(args.steps):
        took, state = _seconds(lambda state=state: viewer.press_step(state))
        drawn, _ = _seconds(lambda state=state: draw(plotter, state))
        frames.append(took + drawn)
        redraws.append(drawn)
    capacity = viewer.toggle_capacity(state)
    coloured = [_seconds(lambda: draw(plotter, capacity))[0] for _ in range(5)]
    peer, side = _seconds(lambda: viewer.toggle_side_by_side(state))
    plotter.close()

    rows = {
        "set-up (new_state)": {"median_s": setup, "count": 1},
        "change of n (set_count)": {"median_s": recount, "count": 1},
        "step (press_step)": _summary(steps),
        "redraw": _summary(redraws),
        "frame (step + redraw)": _summary(frames),
        "redraw, capacity colours": _summary(coloured),
        "Open3D peer (side by side on)": {"median_s": peer, "count": 1},
    }
    lines = [
        f"{args.mesh.stem}, n = {args.n}: steps of iterations 1-{args.steps}, "
        f"frames of iterations {args.steps + 1}-{2 * args.steps}.",
        "",
        "| what | median s | mean s | max s |",
        "|---|---|---|---|",
    ]
    for name, row in rows.items():
        mean = f"{row['mean_s']:.3f}" if "mean_s" in row else ""
        high = f"{row['max_s']:.3f}" if "max_s" in row else ""
        lines.append(f"| {name} | {row['median_s']:.3f} | {mean} | {high} |")
    median_frame = rows["frame (step + redraw)"]["median_s"]
    lines += ["", f"Animation: {1 / median_frame:.1f} frames per second."]
    table = "\n".join(lines)
    print(table)
    result = {"mesh": args.mesh.stem, "n": args.n, "rows": rows, "peer_n": len(side.peer)}
    _common.write_results(args.out, "Viewer responsiveness", result, table, info)
    return 0


if __name__ == "__main__":
    sys.exit(main())
