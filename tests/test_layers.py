"""The layers of docs/design.md, checked: no module imports from a layer above its own.

The design notes list the layers, lowest first, and the module map; this test reads both.
Every import of every module counts: at the top, inside functions (deferred), under
``TYPE_CHECKING`` and the names a package exports lazily. A module belongs to the layer of
the longest name in the list that it starts with. Importing ``a.b.c`` also runs the
packages ``a`` and ``a.b``, so their eager imports count for it too.
"""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "surfwbn"
DESIGN = ROOT / "docs" / "design.md"


def _block(marker: str) -> list[str]:
    # the lines of the fenced block that follows ``<!-- marker -->`` in the design notes
    text = DESIGN.read_text(encoding="utf-8")
    found = re.search(rf"<!-- {marker} -->\s*```\w*\n(.*?)```", text, re.S)
    assert found, f"docs/design.md has no '<!-- {marker} -->' block"
    return [line for line in found.group(1).splitlines() if line.strip()]


@cache
def layers() -> dict[str, int]:
    """Each name of the design notes' layer list and its layer, 0 the lowest."""
    table = {}
    for rank, line in enumerate(_block("layers")):
        _, *names = line.split()
        table.update(dict.fromkeys(names, rank))
    return table


def layer_of(module: str) -> int:
    names = [name for name in layers() if module == name or module.startswith(name + ".")]
    assert names, f"{module} is in no layer of docs/design.md"
    return layers()[max(names, key=len)]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def _is_module(name: str) -> bool:
    return name in MODULES


def _resolve(module: str, is_package: bool, level: int, target: str | None) -> str:
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - level + 1]
    return ".".join(base + ([target] if target else []))


def _is_type_checking(node: ast.If) -> bool:
    return isinstance(node.test, (ast.Name, ast.Attribute)) and "TYPE_CHECKING" in ast.unparse(node.test)


@cache
def imports(module: str) -> tuple[tuple[str, int, bool], ...]:
    """Every surfwbn module ``module`` imports: (name, line, eager), eager meaning at import time."""
    path = MODULES[module]
    is_package = path.name == "__init__.py"
    found = []

    def visit(node: ast.AST, eager: bool) -> None:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            eager = False
        if isinstance(node, ast.If) and _is_type_checking(node):
            eager = False
        if isinstance(node, ast.Import):
            found.extend((alias.name, node.lineno, eager) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            source = _resolve(module, is_package, node.level, node.module) if node.level else node.module
            for alias in node.names:
                name = f"{source}.{alias.name}"
                found.append((name if _is_module(name) else source, node.lineno, eager))
        elif isinstance(node, ast.Call) and getattr(node.func, "id", None) == "lazy_exports":
            # a package's lazy names: {"name": ".module"} imports the module on first use
            for value in ast.walk(node):
                if (
                    isinstance(value, ast.Constant)
                    and isinstance(value.value, str)
                    and value.value[:1] == "."
                ):
                    dots = len(value.value) - len(value.value.lstrip("."))
                    found.append((_resolve(module, is_package, dots, value.value[dots:]), node.lineno, False))
        for child in ast.iter_child_nodes(node):
            visit(child, eager)

    visit(ast.parse(path.read_text(encoding="utf-8")), True)
    return tuple((name, line, eager) for name, line, eager in found if name.split(".")[0] == "surfwbn")


def _packages_run(target: str, importer: str) -> list[str]:
    # the packages whose __init__ importing ``target`` runs, less those the importer is in
    parts = target.split(".")
    return [
        ".".join(parts[:i])
        for i in range(1, len(parts))
        if not (importer + ".").startswith(".".join(parts[:i]) + ".") and _is_module(".".join(parts[:i]))
    ]


def test_every_module_has_a_layer():
    for module in MODULES:
        layer_of(module)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_from_a_layer_above_its_own(module):
    own = layer_of(module)
    upward = []
    for target, line, _ in imports(module):
        reached = [(target, target)]
        for package in _packages_run(target, module):
            reached += [
                (f"{package} (run by importing {target})", name)
                for name, _, eager in imports(package)
                if eager
            ]
        for what, name in reached:
            if not _is_module(name):
                upward.append(f"line {line}: {what} is no module of the package")
            elif layer_of(name) > own:
                upward.append(f"line {line}: {what} -> {name}, layer {layer_of(name)} > {own}")
    assert not upward, f"{module} (layer {own}) imports from above:\n" + "\n".join(upward)


def test_the_check_sees_deferred_and_lazy_imports():
    # the cases the rule rests on, in modules that have them
    deferred = [name for name, _, eager in imports("surfwbn.sampler.problem") if not eager]
    assert "surfwbn.exchange.samples" in deferred  # SampleResult.save, inside a method
    lazy = {name for name, _, _ in imports("surfwbn")}
    assert {"surfwbn.api", "surfwbn.mesh.surface", "surfwbn.sampler"} <= lazy
    assert layer_of("surfwbn.render.palette") < layer_of("surfwbn.convert") < layer_of("surfwbn.render")


def test_the_module_map_of_the_design_notes_is_the_tree():
    listed = {line.split()[0] for line in _block("modules")}
    files = {str(path.relative_to(ROOT)) for path in MODULES.values()}
    assert sorted(files - listed) == [], "modules missing from the map in docs/design.md"
    assert sorted(listed - files) == [], "the map in docs/design.md names modules that do not exist"
