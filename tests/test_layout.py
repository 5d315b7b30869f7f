"""The tree's structure as the design asks: imports flow one way (no cycles), no module
reaches into another's private names, kernels stay free of the host, and no module but
``reconfig/world.py`` chooses by dimension."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.paths import ROOT

PACKAGES = ("reconfig", "kernels", "benchmarks", "experiments")


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(tree: ast.Module, top_level_only: bool):
    """``(module imported, names taken)`` for each import statement (at module level
    only, or anywhere); relative imports are not used in this project."""
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    for node in nodes:
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, ()
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module, tuple(a.name for a in node.names)


def _targets(module: str, names: tuple) -> list[str]:
    """The project modules an import statement loads: ``from a.b import c`` loads
    ``a.b.c`` when that is a module, else ``a.b``."""
    out = [f"{module}.{n}" for n in names if f"{module}.{n}" in MODULES]
    if len(out) < len(names) or not names:
        out.append(module)
    return [m for m in out if m in MODULES and "." in m]  # package roots carry no imports


def _graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports, lazily (inside functions) included: a
    cycle through a lazy import is a cycle of the design all the same."""
    graph = {}
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text())
        graph[name] = {
            t
            for module, names in _imports(tree, top_level_only=False)
            for t in _targets(module, names)
            if t != name
        }
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_a_known_import():
    """The checker itself reads imports: the pipeline imports the world interface."""
    assert "reconfig.world" in _graph()["reconfig.pipeline"]
    assert _cycles({"a.x": {"a.y"}, "a.y": {"a.x"}, "a.z": set()}) == [["a.x", "a.y"]]


def test_no_import_cycles():
    assert _cycles(_graph()) == []


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_private_names_of_other_modules(name):
    tree = ast.parse(MODULES[name].read_text())
    private = [
        f"{module}.{n}"
        for module, names in _imports(tree, top_level_only=False)
        if module.split(".")[0] in PACKAGES and module != name
        for n in names
        if n.startswith("_") and n != "__version__"
    ]
    assert private == []


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.startswith("kernels")))
def test_kernels_do_not_import_the_host(name):
    tree = ast.parse(MODULES[name].read_text())
    host = [m for m, _ in _imports(tree, top_level_only=False) if m.split(".")[0] == "reconfig"]
    assert host == []


def _chooses_by_dimension(node: ast.AST) -> bool:
    """``... dimension == 2`` (or ``!=``, either side): a comparison of something named
    ``dimension`` with the literal 2 or 3."""
    if not isinstance(node, ast.Compare) or not all(
        isinstance(op, (ast.Eq, ast.NotEq)) for op in node.ops
    ):
        return False
    sides = [node.left, *node.comparators]

    def named_dimension(n):
        return (isinstance(n, ast.Attribute) and n.attr == "dimension") or (
            isinstance(n, ast.Name) and n.id == "dimension"
        )

    def two_or_three(n):
        return isinstance(n, ast.Constant) and n.value in (2, 3)

    return any(named_dimension(s) for s in sides) and any(two_or_three(s) for s in sides)


def test_no_module_branches_on_a_dimension_the_world_table_does():
    """No host module compares a dimension with 2 or 3; ``reconfig.world`` maps each
    dimension to its world package, and everything else asks it."""
    from reconfig.world import WORLD_PACKAGES, world_of_dimension

    choosers = sorted(
        name
        for name, path in MODULES.items()
        if name.startswith("reconfig")
        and any(_chooses_by_dimension(n) for n in ast.walk(ast.parse(path.read_text())))
    )
    assert choosers == []
    assert _chooses_by_dimension(ast.parse("scene.dimension == 3").body[0].value)
    assert {d: world_of_dimension(d).package for d in (2, 3)} == WORLD_PACKAGES
