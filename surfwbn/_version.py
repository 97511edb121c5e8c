"""The installed package's version, read once from its metadata."""

from __future__ import annotations

import functools


@functools.cache
def package_version() -> str:
    """The version of the installed ``surfwbn`` distribution ("unknown" when not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("surfwbn")
    except PackageNotFoundError:
        return "unknown"
