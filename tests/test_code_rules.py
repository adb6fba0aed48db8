"""Rules of the code base that a reader relies on, checked on the source of ``studio/`` and
``backend/`` with :mod:`ast`:

* an object owns its state: no code reads or writes another object's ``_underscore``
  attributes, and no module imports another module's ``_private`` names (``self``, ``cls``,
  ``super()`` and a class's own bases are the same object; argparse's ``_SubParsersAction``
  is the one name the standard library gives no public alias for);
* small modules: at most :data:`MAX_LONG_MODULES` modules over :data:`LONG_MODULE` lines,
  each saying why in a ``# Long module:`` comment at its top;
* short functions: none over :data:`LONG_FUNCTION` lines except the documented hot paths
  of :data:`LONG_FUNCTIONS_ALLOWED`;
* layers, not loops: no import cycle among the modules of ``studio/`` or of ``backend/``,
  through their module-level imports (those under ``if TYPE_CHECKING:`` aside) or
  through imports deferred into functions.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("studio", "backend")

LONG_MODULE = 500
MAX_LONG_MODULES = 3
LONG_FUNCTION = 80

#: Private names of other libraries that have no public alias.
PRIVATE_IMPORTS_ALLOWED = {"argparse._SubParsersAction",
                           # a third-party module backend/viser_guard.py guards (issue 20)
                           "viser.infra._infra"}

#: Functions allowed over LONG_FUNCTION lines: documented hot paths, one reason each.
LONG_FUNCTIONS_ALLOWED = {
    "studio/solvers/wdls_numpy.py::numpy_wdls_solve":
        "the WDLS recursion of every tick, one LAPACK call per level, kept in one frame",
    "studio/solvers/weighted_qp.py::WeightedQPSolver.solve":
        "the weighted QP of every tick on preallocated buffers",
    "studio/solvers/cascade_qp.py::CascadeQPSolver._solve_levels":
        "the cascade's per-level QPs of a tick",
    "studio/solvers/cascade_shortcut.py::AchievedShortcut.solve":
        "the cascade's certified one-QP tick",
}

def _sources() -> Iterator[tuple[str, str, ast.Module]]:
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            text = path.read_text(encoding="utf-8")
            yield path.relative_to(ROOT).as_posix(), text, ast.parse(text, str(path))


SOURCES = list(_sources())


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _own_names(tree: ast.Module) -> dict[int, set[str]]:
    """For each node id inside a class body: the class's base names (its own object)."""
    owners: dict[int, set[str]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            bases = {ast.unparse(base.value if isinstance(base, ast.Subscript) else base)
                     for base in node.bases} | {node.name}
            for inner in ast.walk(node):
                owners.setdefault(id(inner), set()).update(bases)
    return owners


def private_access(path: str, tree: ast.Module) -> list[str]:
    """Every read/write of another object's ``_attribute`` and import of a ``_name``."""
    found: list[str] = []
    owners = _own_names(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            for alias in node.names:
                if _private(alias.name) and f"{node.module}.{alias.name}" not in (
                        PRIVATE_IMPORTS_ALLOWED):
                    found.append(f"{path}:{node.lineno}: from {node.module} import {alias.name}")
        elif isinstance(node, ast.Attribute) and _private(node.attr):
            value = node.value
            text = ast.unparse(node)
            if isinstance(value, ast.Name) and value.id in ("self", "cls"):
                continue
            if isinstance(value, ast.Call) and ast.unparse(value.func) == "super":
                continue
            if ast.unparse(value) in owners.get(id(node), set()):
                continue  # a class reads its own (or its base class's) attribute
            if text in PRIVATE_IMPORTS_ALLOWED:
                continue
            found.append(f"{path}:{node.lineno}: {text}")
    return found


def test_no_code_reaches_into_another_objects_private_state() -> None:
    found = [line for path, _, tree in SOURCES for line in private_access(path, tree)]
    assert not found, "private access:\n" + "\n".join(found)


def test_the_scan_finds_private_access() -> None:
    """The scanner itself: it must see what the rule forbids, and allow what it allows."""
    bad = ast.parse(
        "from m import _hidden\n"
        "def f(other):\n"
        "    other._state = 1\n"
        "    return other._read()\n"
    )
    good = ast.parse(
        "import argparse\n"
        "class A(Base):\n"
        "    _x = Base._x\n"
        "    def f(self, p: argparse._SubParsersAction) -> None:\n"
        "        self._y = super()._z()\n"
    )
    assert len(private_access("bad.py", bad)) == 3
    assert private_access("good.py", good) == []


def _long_modules() -> dict[str, int]:
    return {path: text.count("\n") + 1 for path, text, _ in SOURCES
            if text.count("\n") + 1 > LONG_MODULE}


def test_few_long_modules_each_with_its_reason() -> None:
    long = _long_modules()
    assert len(long) <= MAX_LONG_MODULES, f"modules over {LONG_MODULE} lines: {long}"
    texts = {path: text for path, text, _ in SOURCES}
    unexplained = [path for path in long
                   if not any(line.startswith("# Long module:")
                              for line in texts[path].splitlines()[:5])]
    assert not unexplained, f"say why at the top (# Long module: ...): {unexplained}"


def _functions(path: str, tree: ast.Module) -> Iterator[tuple[str, int]]:
    """``path::Class.function`` and its length in lines, for every function."""
    def walk(node: ast.AST, prefix: str) -> Iterator[tuple[str, int]]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                assert child.end_lineno is not None
                yield f"{path}::{prefix}{child.name}", child.end_lineno - child.lineno + 1
                yield from walk(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                yield from walk(child, f"{prefix}{child.name}.")
            else:
                yield from walk(child, prefix)
    yield from walk(tree, "")


def test_no_long_functions_but_documented_hot_paths() -> None:
    long = {name: n for path, _, tree in SOURCES for name, n in _functions(path, tree)
            if n > LONG_FUNCTION}
    unexpected = {name: n for name, n in long.items()
                  if name not in LONG_FUNCTIONS_ALLOWED}
    assert not unexpected, f"functions over {LONG_FUNCTION} lines: {unexpected}"


# ================================================================== import cycles
def _module_names(root: Path, package: str) -> dict[str, Path]:
    """Dotted module name → file, for every module of ``root/package``."""
    names: dict[str, Path] = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        names[".".join(parts)] = path
    return names


def _imported(node: ast.Import | ast.ImportFrom, module: str, is_package: bool) -> list[str]:
    """The dotted names an import statement of ``module`` may load (modules or attributes)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    base = node.module or ""
    if node.level:  # relative: from the package the module is in (or is)
        package = module.split(".")
        drop = node.level - 1 if is_package else node.level
        anchor = package[: len(package) - drop] if drop else package
        base = ".".join([*anchor, *([base] if base else [])])
    return [base, *(f"{base}.{alias.name}" for alias in node.names)]


def _import_nodes(tree: ast.Module, deferred: bool) -> Iterator[ast.Import | ast.ImportFrom]:
    """The import statements that run on import (or, with ``deferred``, anywhere), never
    those under ``if TYPE_CHECKING:``."""
    def walk(nodes: list[ast.stmt]) -> Iterator[ast.Import | ast.ImportFrom]:
        for node in nodes:
            if isinstance(node, ast.Import | ast.ImportFrom):
                yield node
            elif isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                yield from walk(node.orelse)
            elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and not deferred:
                continue
            else:
                for field in ("body", "orelse", "finalbody"):
                    inner = getattr(node, field, None)
                    if isinstance(inner, list):
                        yield from walk([n for n in inner if isinstance(n, ast.stmt)])
                for handler in getattr(node, "handlers", []):
                    yield from walk(handler.body)
    yield from walk(tree.body)


def import_graph(root: Path, package: str, *, deferred: bool = False) -> dict[str, set[str]]:
    """Module → the modules of ``package`` it imports (module-level imports, or all of them
    with ``deferred``). Importing ``a.b`` also runs ``a/__init__``; a package's own
    submodules imported by its ``__init__`` count like any other import."""
    names = _module_names(root, package)
    graph: dict[str, set[str]] = {}
    for module, path in names.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        targets: set[str] = set()
        for node in _import_nodes(tree, deferred):
            for name in _imported(node, module, path.name == "__init__.py"):
                if name in names:
                    targets.add(name)
        graph[module] = targets - {module}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` as ``[a, b, ..., a]`` (None: the graph has none)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        path.append(module)
        for target in sorted(graph.get(module, ())):
            if state.get(target) == 1:
                return [*path[path.index(target):], target]
            if target not in state and (cycle := visit(target)) is not None:
                return cycle
        path.pop()
        state[module] = 2
        return None

    for module in sorted(graph):
        if module not in state and (cycle := visit(module)) is not None:
            return cycle
    return None


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_cycle_among_modules(package: str) -> None:
    cycle = find_cycle(import_graph(ROOT, package))
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_cycle_even_through_deferred_imports(package: str) -> None:
    """``studio/project`` once hid a cycle (io -> validation -> yaml_io -> validation)
    behind imports inside functions, and ``studio.cli`` <-> ``studio.sweep.cli`` another;
    both packages are layered now, imports inside functions included."""
    cycle = find_cycle(import_graph(ROOT, package, deferred=True))
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_cycle_rule_finds_a_cycle(tmp_path: Path) -> None:
    """The rule itself, on a tiny package: a -> b -> c -> a at module level is found and
    named; a deferred import (inside a function) or one under TYPE_CHECKING is not a
    module-level cycle, but the deferred one is found with ``deferred=True``."""
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from pkg import b\n")
    (package / "b.py").write_text("from .c import thing\n")
    (package / "c.py").write_text("import pkg.a\nthing = 1\n")
    assert find_cycle(import_graph(tmp_path, "pkg")) == ["pkg.a", "pkg.b", "pkg.c", "pkg.a"]

    (package / "c.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from pkg import a\n"
        "def late() -> None:\n    from pkg.a import x\n"
        "thing = 1\n")
    assert find_cycle(import_graph(tmp_path, "pkg")) is None
    assert find_cycle(import_graph(tmp_path, "pkg", deferred=True)) == [
        "pkg.a", "pkg.b", "pkg.c", "pkg.a"]


# ================================================================== test modules
def test_test_module_names_are_unique() -> None:
    """pytest imports test modules by their basename (no ``__init__.py`` in tests/), so
    two ``test_registry.py`` in two folders fail collection in a whole-suite run."""
    seen: dict[str, list[str]] = {}
    for path in sorted((ROOT / "tests").rglob("test_*.py")):
        seen.setdefault(path.name, []).append(path.relative_to(ROOT).as_posix())
    clashes = {name: paths for name, paths in seen.items() if len(paths) > 1}
    assert not clashes, f"rename one of each: {clashes}"
