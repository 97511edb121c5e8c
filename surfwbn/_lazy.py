"""Lazy package attributes (PEP 562): a package names its exports without importing them.

``import surfwbn`` then costs almost nothing; ``surfwbn.sample`` imports the module that
defines it (and numpy, scipy, numba with it) on first use. A package's ``__init__`` writes::

    __getattr__, __dir__ = lazy_exports(__name__, {"sample": ".api", ...})
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, exports: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of ``package`` that import its exports on first use.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping of str to str
        Each exported name and the module, relative to ``package`` (``".api"``), that defines it.
        Other names that are submodules of the package (``surfwbn.exchange``) import as well.

    Returns
    -------
    (__getattr__, __dir__)
        To assign at the package's top level.
    """

    def __getattr__(name: str) -> Any:
        namespace = vars(sys.modules[package])
        if name in exports:
            value = getattr(importlib.import_module(exports[name], package), name)
        elif not name.startswith("__") and importlib.util.find_spec(f"{package}.{name}") is not None:
            value = importlib.import_module(f"{package}.{name}")
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports))

    return __getattr__, __dir__
