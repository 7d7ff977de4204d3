"""legswing's modules import each other without a circle (issue 23: layers import downward).

The graph is built with ast from the sources (nothing is imported), over every
import statement, the ones inside functions and under TYPE_CHECKING included:
a lazy import still ties the two modules into one unit. Modules that are not
source files here (the compiled ``legswing._native``, third-party packages)
are leaves and carry no edges.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# import package -> source folder (setup.py's package_dir)
PACKAGE_DIRS = {"legswing": "legswing", "legswing.host": "host", "legswing.sim": "sim"}
# compiled modules (setup.py's ext_modules): `from legswing import _native` loads no source
EXTENSIONS = {"legswing._native"}


def module_files(root: Path) -> dict[str, Path]:
    """Dotted module name -> source file, for every .py below the package folders."""
    found: dict[str, Path] = {}
    for package, folder in PACKAGE_DIRS.items():
        base = root / folder
        for path in sorted(base.rglob("*.py")):
            parts = path.relative_to(base).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            if package == "legswing" and parts:
                # legswing/ holds only the package top; host/ and sim/ are their own folders
                if parts[0] in ("host", "sim"):
                    continue
            found[".".join((package, *parts))] = path
    return found


def _imported(node: ast.Import | ast.ImportFrom, module: str, is_package: bool,
              modules: set[str]) -> list[str]:
    """The dotted names an import statement may load (a module or a module's attribute)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if node.level:
        here = module.split(".") if is_package else module.split(".")[:-1]
        here = here[: len(here) - (node.level - 1)]
        base = ".".join([*here, *([node.module] if node.module else [])])
    else:
        base = node.module or ""
    # `from pkg import name`: the submodule pkg.name if there is one, else pkg itself
    return [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
            for alias in node.names]


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Module -> the legswing modules it imports."""
    files = module_files(root)
    graph: dict[str, set[str]] = {name: set() for name in files}
    known = set(files) | EXTENSIONS
    for module, path in files.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        is_package = path.name == "__init__.py"
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            for name in _imported(node, module, is_package, known):
                if name in files and name != module:
                    graph[module].add(name)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        work: list[tuple[str, list[str]]] = [(start, sorted(graph[start]))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, todo = work[-1]
            if todo:
                nxt = todo.pop()
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, sorted(graph[nxt])))
                elif nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component: list[str] = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_legswing_has_no_import_cycle() -> None:
    graph = import_graph()
    assert len(graph) > 50, "the package folders were not found"
    assert cycles(graph) == []


def test_a_planted_cycle_is_found(tmp_path: Path) -> None:
    # legswing/a.py -> host/b.py (lazily, inside a function) -> legswing/a.py
    for folder in PACKAGE_DIRS.values():
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "__init__.py").write_text("")
    (tmp_path / "legswing" / "a.py").write_text("from legswing.host import b\n")
    (tmp_path / "host" / "b.py").write_text("def f():\n    from legswing import a\n")
    (tmp_path / "host" / "c.py").write_text("from . import b\n")
    graph = import_graph(tmp_path)
    assert graph["legswing.host.c"] == {"legswing.host.b"}
    assert cycles(graph) == [["legswing.a", "legswing.host.b"]]
