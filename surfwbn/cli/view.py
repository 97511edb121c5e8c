"""``surfwbn view MESH``: the interactive pyvista viewer, or one off-screen picture with ``--screenshot``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..progress import stage
from ._common import Progress, add_sampler_options, add_view_option
from ._parser import counts

__all__ = ["add_parser", "run"]

NO_DISPLAY = "no display available to open a window; use --screenshot out.png for off-screen mode"


def _window_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a size like 1200x800, got {text!r}") from None
    if not (64 <= width <= 8192 and 64 <= height <= 8192):
        raise argparse.ArgumentTypeError(f"window size must lie within 64..8192 pixels, got {text!r}")
    return width, height


def add_parser(commands: argparse._SubParsersAction) -> None:
    """Register ``view`` on the subcommand table ``commands``."""
    view = commands.add_parser(
        "view",
        help="watch, tune and compare the sampler in a pyvista window",
        description="Open the interactive viewer on a mesh (keys: space run/pause, n step, z restart, "
        "g quadrature, m mesh edges, c captured-area colours, o Open3D side by side, x save samples, "
        "k screenshot, q quit), or with --screenshot sample with these settings and write one picture "
        "off screen.",
    )
    view.add_argument(
        "mesh",
        nargs="?",
        type=Path,
        help="mesh file (OBJ, PLY, STL, OFF, GLB); the bundled 'spot' if omitted",
    )
    view.add_argument("--square", action="store_true", help="view the planar unit square (z = 0) instead")
    view.add_argument(
        "-n", "--count", type=counts, default=[2000], help="samples, or per class: 2000,2000 (default 2000)"
    )
    add_sampler_options(view)
    view.add_argument(
        "--screenshot", type=Path, help="sample to the end, write this .png off screen and exit (no window)"
    )
    add_view_option(view)
    view.add_argument("--quadrature", action="store_true", help="show the quadrature points")
    view.add_argument("--wireframe", action="store_true", help="show the mesh edges")
    view.add_argument("--capacity", action="store_true", help="colour samples by captured area")
    view.add_argument(
        "--side-by-side", action="store_true", help="Open3D's Poisson-disk samples at the same n alongside"
    )
    view.add_argument(
        "--window-size",
        type=_window_size,
        default=(1200, 800),
        help="window or picture size (default 1200x800)",
    )
    view.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("surfwbn_samples.ply"),
        help="where the x key saves samples: .npz, .ply, .xyz, .csv, .pcd or .vtp "
        "(default surfwbn_samples.ply)",
    )
    view.add_argument(
        "--picture",
        type=Path,
        default=Path("surfwbn_view.png"),
        help="where the k key writes a screenshot (default surfwbn_view.png)",
    )


def run(args: argparse.Namespace) -> int:
    """Run ``surfwbn view``; returns the exit status."""
    from ..exchange.atomic import outputs
    from ..exchange.meshes import bundled_mesh_path, load_surface
    from ..exchange.samples import check_output_path
    from ..mesh.surface import unit_square

    if args.square and args.mesh is not None:
        raise ValueError("give either a mesh or --square, not both")
    # the viewer is a package of its own (installed as surfwbn_viewer, with pyvista from the
    # viewer extra): imported here, so that the other commands never need it
    try:
        from surfwbn_viewer import Display, iteration_cap, new_state, run_to_end
        from surfwbn_viewer.window import ViewerWindow, display_available, render_picture
    except ImportError as error:
        print(
            f"surfwbn view: error: the viewer is not installed ({error}): pip install 'surfwbn[viewer]'",
            file=sys.stderr,
        )
        return 1
    if args.screenshot is not None:
        if args.screenshot.suffix.lower() != ".png":
            raise ValueError(f"--screenshot path must end in .png, got {args.screenshot}")
    else:
        if not display_available():
            raise ValueError(NO_DISPLAY)
        check_output_path(args.output)
        if args.picture.suffix.lower() != ".png":
            raise ValueError(f"--picture path must end in .png, got {args.picture}")
    try:
        with stage("loading pyvista"):
            import pyvista  # noqa: F401
    except ImportError:
        print("surfwbn view: error: the viewer needs pyvista: pip install 'surfwbn[viewer]'", file=sys.stderr)
        return 1

    # the picture checked and reserved before the mesh is read; it appears only complete
    with outputs({"picture": args.screenshot}):
        if args.square:
            surface, source = unit_square(), "unit square"
        else:
            mesh = args.mesh if args.mesh is not None else bundled_mesh_path()
            surface, source = stage(f"reading {mesh}")(load_surface)(mesh), str(mesh)
        display = Display(
            quadrature=args.quadrature,
            wireframe=args.wireframe,
            capacity=args.capacity,
            side_by_side=args.side_by_side,
            view=args.view,
        )
        state = new_state(
            surface,
            args.count,
            eps=args.eps,
            max_iter=args.max_iter,
            seed=args.seed,
            display=display,
            source=source,
        )
        if args.screenshot is None:
            ViewerWindow(
                state, save_path=args.output, picture_path=args.picture, window_size=args.window_size
            ).show()
            return 0
        with Progress(iteration_cap(state), quiet=args.quiet) as progress:
            state = run_to_end(state, progress.update)
        stage("rendering")(render_picture)(state, args.screenshot, window_size=args.window_size)
    if not args.quiet:
        print(
            f"{state.n} samples on {source}, {state.iteration} iterations in {state.seconds:.2f} s "
            f"-> {args.screenshot}"
        )
    return 0
