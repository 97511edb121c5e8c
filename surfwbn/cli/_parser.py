"""The parser of the command line: one-line errors with suggestions, and the argument types."""

from __future__ import annotations

import argparse
import difflib
import re
import sys
from fractions import Fraction

__all__ = ["Parser", "version_text", "ratio", "seed", "counts", "floats"]


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr and exit status 2.

    A misspelt command, option or choice gets the closest valid one suggested
    (:func:`difflib.get_close_matches`): ``unknown command 'sampel'; did you mean 'sample'?``.
    """

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        self._argv = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {_with_suggestion(self, message)}\n")


def _close(word: str, candidates) -> str:
    # "; did you mean 'x'?" for the candidate closest to word, or "" when none is close
    match = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f"; did you mean {match[0]!r}?" if match else ""


def _with_suggestion(parser: argparse.ArgumentParser, message: str) -> str:
    # argparse's message with the closest valid command, choice or option appended
    choice = re.search(r"invalid choice: '?([^' ]*)'? \(choose from (.*)\)", message)
    if choice is not None:
        word, options = choice.group(1), [c.strip(" '") for c in choice.group(2).split(",")]
        commands = _commands_of(parser)
        if commands is not None and set(options) == set(commands):
            return f"unknown command {word!r}" + (
                _close(word, options) or f" (choose from {', '.join(options)})"
            )
        return message + _close(word, options)
    if message.startswith("unrecognized arguments:"):
        known = _option_strings(parser)
        for token in message.split(":", 1)[1].split():
            hint = _close(token.split("=", 1)[0], known) if token.startswith("-") else ""
            if hint:
                return message + hint
    return message


def _commands_of(parser: argparse.ArgumentParser) -> dict | None:
    # the subcommand table of a parser, or None without subcommands
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return None


def _option_strings(parser: argparse.ArgumentParser) -> list[str]:
    # the long options of a parser and of the subcommand named on its command line
    known = list(parser._option_string_actions)
    commands = _commands_of(parser) or {}
    chosen = next((commands[word] for word in getattr(parser, "_argv", ()) if word in commands), None)
    if chosen is not None:
        known += list(chosen._option_string_actions)
    return [option for option in known if option.startswith("--")]


def version_text() -> str:
    """``surfwbn X.Y.Z``: the installed package's version, for ``--version``."""
    from .._version import package_version

    return f"surfwbn {package_version()}"


def ratio(text: str) -> float:
    try:
        value = float(Fraction(text))
    except (ValueError, ZeroDivisionError):
        raise argparse.ArgumentTypeError(f"expected a number or a fraction like 1/10, got {text!r}") from None
    return value


def seed(text: str) -> int:
    """A random seed from the command line: an integer >= 0 (numpy's generators take no other)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


def counts(text: str) -> list[int]:
    """Sample counts from the command line: an integer, or one per class separated by commas.

    A count after a comma that starts with 0 (``1,000``, ``2,048``) is a thousands separator
    typed by habit, never a class count, and is refused; ``12,500`` is two classes.
    """
    parts = [part.strip() for part in text.split(",")]
    try:
        values = [int(part) for part in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an integer, or one per class separated by commas like 1000,1000; got {text!r}"
        ) from None
    if any(len(part) > 1 and part.startswith("0") for part in parts[1:]):
        classes = ", ".join(map(str, values[:-1])) + f" and {values[-1]}"
        raise argparse.ArgumentTypeError(
            f"commas separate classes: {text!r} would be classes of {classes} samples; "
            f"write {''.join(parts)} for one class (no thousands separators)"
        )
    return values


def floats(text: str) -> list[float]:
    try:
        return [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers like 1,1,2, got {text!r}") from None
