"""Command line: ``surfwbn <command> ...``. A thin layer over the Python API.

Each subcommand lives in its own module with two functions: ``add_parser(commands)`` registers
its arguments and ``run(args) -> int`` runs it. :data:`COMMANDS` lists those modules; ``main``
dispatches to them and turns the library's input errors into one-line messages.
"""

from __future__ import annotations

import importlib
import sys
import warnings

from ..progress import stage_lines
from ._parser import Parser, version_text

__all__ = ["main", "COMMANDS"]

#: Subcommand modules of this package, in the order ``surfwbn --help`` lists them.
COMMANDS: tuple[str, ...] = (
    "sample",
    "analyze",
    "reconstruct",
    "stipple",
    "abstract",
    "place",
    "view",
    "batch",
)


def _build_parser() -> Parser:
    parser = Parser(prog="surfwbn", description="Wasserstein blue-noise sampling of surfaces.")
    parser.add_argument("--version", action="version", version=version_text())
    commands = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for name in COMMANDS:
        module = importlib.import_module(f".{name}", __name__)
        module.add_parser(commands)
        commands.choices[name.replace("_", "-")].set_defaults(_run=module.run)
    return parser


def _one_line_warning(command: str):
    def show(message, category, filename, lineno, file=None, line=None) -> None:
        text = str(message).splitlines()[0] if str(message) else category.__name__
        print(f"surfwbn {command}: warning: {text}", file=sys.stderr)

    return show


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 1 failure, 2 usage error)."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        # the library's stage records as lines on stderr, unless --quiet
        with (
            warnings.catch_warnings(),
            stage_lines(f"surfwbn {args.command}", enabled=not getattr(args, "quiet", False)),
        ):
            # a warning is one line on stderr, never a source line of the library or numpy
            warnings.showwarning = _one_line_warning(args.command)
            return args._run(args)
    except KeyboardInterrupt:
        print("surfwbn: interrupted", file=sys.stderr)
        return 130
    except (ValueError, TypeError, OSError) as error:
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        print(f"surfwbn {args.command}: error: {message}", file=sys.stderr)
        return 1
