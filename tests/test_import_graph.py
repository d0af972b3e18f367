"""No import circles in the package, counting the imports hidden inside functions too: a
function-level import is still a dependency, only a later one (issue: ``case -> validate ->
effects -> case`` was such a circle). Importing a submodule also imports its parent packages,
so ``from ..case.schema import X`` depends on ``tomatodem.case`` as well."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "tomatodem"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    is_package = path.name == "__init__.py"
    base = name.split(".") if is_package else name.split(".")[:-1]
    targets = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            root = base[: len(base) - node.level + 1] if node.level else []
            stem = ".".join(root + ([node.module] if node.module else []))
            targets.add(stem)
            # ``from . import stats`` names a module, ``from .x import f`` a function of one
            targets.update(f"{stem}.{a.name}" for a in node.names if f"{stem}.{a.name}" in known)
    deps = set()
    for target in targets:
        parts = target.split(".")
        # the module itself and every parent package it makes Python import first
        for k in range(1, len(parts) + 1):
            dep = ".".join(parts[:k])
            if dep in known and dep != name and not name.startswith(dep + "."):
                deps.add(dep)
    return deps


def import_graph() -> dict[str, set[str]]:
    modules = _modules()
    known = set(modules)
    return {name: _imports(name, path, known) for name, path in modules.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected component of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_checker_finds_a_circle_through_a_function_level_import():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(graph) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_package_has_no_import_circle():
    graph = import_graph()
    assert len(graph) > 40 and "tomatodem.simulate" in graph
    assert cycles(graph) == []


def dependency_order(graph: dict[str, set[str]]) -> list[str]:
    """Modules with every module they import before them (the graph has no circle)."""
    order, seen = [], set()

    def visit(v):
        if v not in seen:
            seen.add(v)
            for w in sorted(graph[v]):
                visit(w)
            order.append(v)

    for v in sorted(graph):
        visit(v)
    return order


def test_every_module_imports_in_dependency_order_in_a_fresh_interpreter():
    """Leaves first, each module imported after all it depends on: a module that only imports
    because some other module happened to be imported first fails here."""
    order = dependency_order(import_graph())
    code = "import importlib, sys\nfor n in sys.argv[1:]:\n    importlib.import_module(n)\n"
    proc = subprocess.run([sys.executable, "-c", code, *order], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert order.index("tomatodem.fields") < order.index("tomatodem.case.schema") < order.index("tomatodem.simulate")
