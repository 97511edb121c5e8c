"""Griffe extension for the API reference: the docstrings' Sphinx roles as links.

The docstrings use numpydoc with Sphinx roles (``:func:`~surfwbn.io.load_surface```) and
``.. math::`` blocks, which Markdown shows as they are. Each role becomes an optional
mkdocs-autorefs reference, a link where the target is documented and plain code where it is
not (so ``--strict`` does not fail on a target outside the reference); a ``.. math::``
formula shows as a code block.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|obj|exc|const):`(~?)(\.?[\w.]+?)(\(\))?`")
MATH_ROLE = re.compile(r":math:`([^`]*)`")
MATH_DIRECTIVE = re.compile(r"^([ \t]*)\.\. math::[ \t]*(.*)\n", re.MULTILINE)


def _resolve(target: str, obj: griffe.Object) -> str:
    """The full path of ``target`` as written in ``obj``'s docstring (relative or absolute)."""
    if target.startswith("."):
        module = obj if obj.is_module else obj.module
        return module.path + target
    first, _, rest = target.partition(".")
    scope: griffe.Object | None = obj
    while scope is not None:
        member = scope.members.get(first)
        if member is not None:
            # a name imported into the scope: the path where it is defined
            path = member.target_path if member.is_alias else member.path
            return f"{path}.{rest}" if rest else path
        scope = scope.parent
    return target


def _rewrite(text: str, obj: griffe.Object) -> str:
    def link(match: re.Match) -> str:
        short, target, call = match.group(1), match.group(2), match.group(3) or ""
        shown = target.rsplit(".", 1)[-1] if short or target.startswith(".") else target
        return f'<autoref identifier="{_resolve(target, obj)}" optional><code>{shown}{call}</code></autoref>'

    # the formula, on the directive's line or indented below it, as an indented code block
    text = MATH_DIRECTIVE.sub(lambda m: f"\n{m[1]}    {m[2]}\n" if m[2] else "\n", text)
    text = MATH_ROLE.sub(r"`\1`", text)
    return ROLE.sub(link, text)


class SphinxRoles(griffe.Extension):
    """Rewrite every docstring of a package once it is loaded."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        """Walk the package's objects (not their aliases) and rewrite their docstrings."""
        stack: list[griffe.Object] = [pkg]
        while stack:
            obj = stack.pop()
            if obj.docstring is not None:
                obj.docstring.value = _rewrite(obj.docstring.value, obj)
            stack.extend(member for member in obj.members.values() if not member.is_alias)
