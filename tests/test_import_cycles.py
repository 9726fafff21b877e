"""No import cycles between the modules of any package of controller/, nor across the whole of
controller/ (in the style of tests/test_layers.py; issue 28: 0 circles inside controller/).

Every import counts: at the top, inside a function (a lazy import), under ``TYPE_CHECKING``, relative
or absolute. A lazy import hides a cycle from Python at load time but not from the design: two
modules that need each other are one module, or share something that belongs below both.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# every package of controller/ must have no cycles inside it
CHECKED = tuple(sorted(p.parent.name for p in (ROOT / "controller").glob("*/__init__.py")))


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imported(node: ast.Import | ast.ImportFrom, here: str, is_package: bool) -> list[str]:
    """The dotted names one import statement may load (``from a import b`` may mean ``a.b``)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    base = node.module or ""
    if node.level:
        anchor = here.split(".")
        anchor = anchor if is_package else anchor[:-1]
        anchor = anchor[:len(anchor) - (node.level - 1)]
        base = ".".join([*anchor, base] if base else anchor)
    return [base] + [f"{base}.{alias.name}" for alias in node.names]


def import_graph(package: str, root: Path = ROOT) -> dict[str, dict[str, int]]:
    """``module → {module it imports: first line}`` among the modules of ``controller/<package>``
    (``package`` "": all of controller/). A module's own parent packages are no edge (Python loads
    them for any import of it), nor is ``pkg`` in ``from pkg import submodule`` (that names the
    submodule)."""
    files = sorted((root / "controller" / package).rglob("*.py") if package else (root / "controller").rglob("*.py"))
    names = {_module_name(p, root): p for p in files}
    graph: dict[str, dict[str, int]] = {name: {} for name in names}
    for name, path in names.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        parents = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            targets = _imported(node, name, path.name == "__init__.py")
            if isinstance(node, ast.ImportFrom) and all(t in names for t in targets[1:]) and len(targets) > 1:
                targets = targets[1:]     # ``from pkg import a, b``: the submodules a and b, not pkg
            for target in targets:
                if target in names and target != name and target not in parents:
                    graph[name][target] = min(graph[name].get(target, node.lineno), node.lineno)
    return graph


def cycles(package: str, root: Path = ROOT) -> list[list[str]]:
    """Every strongly connected group of more than one module (Tarjan), each as a closed path of
    ``module:line → module`` steps, sorted."""
    graph = import_graph(package, root)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_closed_path(sorted(g), graph) for g in sorted(groups)]


def _closed_path(group: list[str], graph: dict[str, dict[str, int]]) -> list[str]:
    """One cycle through the group's first module, as ``a:LINE imports b`` steps (breadth first)."""
    start = group[0]
    members = set(group)
    came: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v]):
                if w not in members or w in came:
                    continue
                came[w] = v
                nxt.append(w)
        if start in came:
            break
        frontier = nxt
    path = [start]
    while True:
        path.append(came[path[-1]])
        if path[-1] == start:
            break
    path.reverse()
    return [f"{a}:{graph[a][b]} imports {b}" for a, b in zip(path, path[1:], strict=False)]


@pytest.mark.parametrize("package", CHECKED)
def test_no_import_cycles_inside_the_package(package: str) -> None:
    assert cycles(package) == []


def test_no_import_cycles_across_controller() -> None:
    """Between packages too: ``a.x`` → ``b.y`` → ``a.z`` → ``a.x`` is a cycle of controller/."""
    assert cycles("") == []


def test_the_check_finds_a_cycle_through_lazy_and_type_checking_imports(tmp_path: Path) -> None:
    pkg = tmp_path / "controller" / "demo"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text('"""demo"""\n')
    (pkg / "a.py").write_text("def f():\n    from controller.demo.b import g\n    return g\n")
    (pkg / "b.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from . import c\n")
    (pkg / "c.py").write_text("from controller.demo import a\n")
    (pkg / "d.py").write_text("from controller.demo import a, b\n")      # imports into the cycle: not in it
    assert cycles("demo", tmp_path) == [["controller.demo.a:2 imports controller.demo.b",
                                         "controller.demo.b:3 imports controller.demo.c",
                                         "controller.demo.c:1 imports controller.demo.a"]]
    (pkg / "c.py").write_text("import numpy\n")
    assert cycles("demo", tmp_path) == []
