"""The shape of ``service/`` (issue 11, item 4 and "Done when"): no import circles, no
source file over 400 lines, and the engine layers free of HTTP.

The module graph is read from the source with :mod:`ast`, not by importing it: every
``import`` and ``from ... import`` anywhere in a file (inside functions and ``if`` blocks
too, ``if TYPE_CHECKING:`` included: a type-only import is still a dependency), relative
imports resolved. ``from package import name`` is an edge to ``package.name`` when that is
a module of ``service``, else to ``package`` itself. Importing a module also runs its
packages' ``__init__``, but that is not counted as an edge (every submodule would then be
in a circle with a package that imports it).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SOURCE = REPO / "service"
MAX_LINES = 400
"""No source file under ``service/`` is longer than this."""
ENGINE_LAYERS = ("service.eye", "service.engine")
"""Packages that must work without the HTTP layer."""
HTTP = ("fastapi", "starlette", "uvicorn", "service.api")
"""What an engine layer may not import, directly or through another ``service`` module."""


@dataclass(frozen=True)
class Edge:
    """``source`` imports ``target`` at ``path:line``."""

    source: str
    target: str
    path: str
    line: int

    def __str__(self) -> str:
        return f"{self.source} -> {self.target}  ({self.path}:{self.line})"


def module_names(root: Path) -> dict[str, Path]:
    """``{dotted name: file}`` of every ``.py`` under ``root`` (a package folder);
    ``pkg/__init__.py`` is ``pkg``."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _resolve_from(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The absolute module named by ``from <node.module> import ...`` written in ``module``."""
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> list[Edge]:
    """Every module ``module`` (the file ``path``) imports, as edges; targets outside
    ``modules`` are kept by their full dotted name (``fastapi``, ``numpy.linalg``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_package = path.name == "__init__.py"
    rel = path.relative_to(REPO).as_posix() if path.is_relative_to(REPO) else path.as_posix()
    edges = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                edges.append(Edge(module, alias.name, rel, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_from(module, is_package, node)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                edges.append(Edge(module, sub if sub in modules else base, rel, node.lineno))
    return edges


def import_graph(root: Path = SOURCE) -> tuple[dict[str, list[Edge]], dict[str, Path]]:
    """``{module: [edges to modules of the same tree]}`` and the modules' files."""
    modules = module_names(root)
    graph = {}
    for name, path in modules.items():
        seen: dict[str, Edge] = {}
        for e in imports_of(name, path, modules):
            if e.target in modules and e.target != name:
                seen.setdefault(e.target, e)
        graph[name] = list(seen.values())
    return graph, modules


def strongly_connected(graph: dict[str, list[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of ``{node: [successors]}``, each sorted;
    only the ones that hold a circle (more than one node, or a node importing itself)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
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
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph.get(v, ()):
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def one_cycle(graph: dict[str, list[str]], component: list[str]) -> list[str]:
    """A shortest circle through the component's first node: ``[a, b, ..., a]``."""
    start, members = component[0], set(component)
    paths = {start: [start]}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph.get(v, ())):
                if w == start:
                    return paths[v] + [start]
                if w in members and w not in paths:
                    paths[w] = paths[v] + [w]
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"{component} is not strongly connected")


def describe_cycles(edges: dict[str, list[Edge]]) -> list[str]:
    """One paragraph per circle: its modules and one circle through them, import by import."""
    graph = {m: [e.target for e in es] for m, es in edges.items()}
    out = []
    for comp in strongly_connected(graph):
        cycle = one_cycle(graph, comp)
        by_pair = {(e.source, e.target): e for es in edges.values() for e in es}
        steps = "\n".join(f"    {by_pair[a, b]}" for a, b in zip(cycle, cycle[1:]))
        out.append(f"circle among {', '.join(comp)}:\n{steps}")
    return out


def http_reach(edges: dict[str, list[Edge]], modules: dict[str, Path],
               layers: tuple[str, ...] = ENGINE_LAYERS, forbidden: tuple[str, ...] = HTTP) -> list[str]:
    """Each engine-layer module that reaches a forbidden import, with the chain of imports."""
    def is_forbidden(name: str) -> bool:
        return any(name == f or name.startswith(f + ".") for f in forbidden)

    def in_layer(name: str) -> bool:
        return any(name == p or name.startswith(p + ".") for p in layers)

    out = []
    for start in sorted(m for m in modules if in_layer(m)):
        chain: dict[str, list[Edge]] = {start: []}
        frontier = [start]
        found = None
        while frontier and found is None:
            nxt = []
            for v in frontier:
                for e in imports_of(v, modules[v], modules):
                    if is_forbidden(e.target):
                        found = chain[v] + [e]
                        break
                    if e.target in modules and e.target not in chain:
                        chain[e.target] = chain[v] + [e]
                        nxt.append(e.target)
                if found:
                    break
            frontier = nxt
        if found:
            out.append(f"{start} reaches HTTP:\n" + "\n".join(f"    {e}" for e in found))
    return out


def long_files(root: Path = SOURCE, limit: int = MAX_LINES) -> list[str]:
    """``path: N lines`` for every source file over ``limit`` lines, longest first."""
    sizes = [(len(p.read_text().splitlines()), p) for p in root.rglob("*.py")]
    return [f"{p.relative_to(REPO).as_posix() if p.is_relative_to(REPO) else p}: {n} lines"
            for n, p in sorted(sizes, reverse=True) if n > limit]


# --- the checks on service/ --------------------------------------------------------------


def test_no_import_circles_in_service():
    edges, _ = import_graph()
    cycles = describe_cycles(edges)
    assert not cycles, "import circles under service/:\n" + "\n".join(cycles)


def test_no_source_file_over_400_lines():
    found = long_files()
    assert not found, f"source files over {MAX_LINES} lines:\n" + "\n".join(found)


def test_engine_layers_do_not_import_http():
    edges, modules = import_graph()
    found = http_reach(edges, modules)
    assert not found, "engine layers that import the HTTP layer:\n" + "\n".join(found)


# --- the checks can fail: synthetic graphs and packages -----------------------------------


def test_strongly_connected_finds_circles_and_only_them():
    graph = {"a": ["b"], "b": ["c"], "c": ["a", "d"], "d": ["e"], "e": [], "f": ["f"], "g": ["a"]}
    assert strongly_connected(graph) == [["a", "b", "c"], ["f"]]
    assert one_cycle(graph, ["a", "b", "c"]) == ["a", "b", "c", "a"]
    assert strongly_connected({"a": ["b"], "b": ["c"], "c": [], "d": ["a", "c"]}) == []


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "pkg"
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    return root


def test_a_circle_through_relative_and_function_level_imports_is_reported(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "eye/__init__.py": "from .fovea import Fovea\n",
        "eye/fovea.py": "import numpy as np\nclass Fovea:\n    def draw(self):\n        from .model import reconstruct\n",
        "eye/model.py": "from . import fovea\nfrom ..util import helper\ndef reconstruct(): ...\n",
        "util.py": "import os\n",
        "api/app.py": "from .routes import router\n",
        "api/routes.py": "from pkg.api.app import State\n",
    })
    edges, modules = import_graph(root)
    assert set(modules) == {"pkg", "pkg.eye", "pkg.eye.fovea", "pkg.eye.model", "pkg.util", "pkg.api.app",
                            "pkg.api.routes"}
    assert {e.target for e in edges["pkg.eye.model"]} == {"pkg.eye.fovea", "pkg.util"}
    cycles = describe_cycles(edges)
    assert len(cycles) == 2
    assert cycles[0].startswith("circle among pkg.api.app, pkg.api.routes")
    assert "pkg.eye.fovea -> pkg.eye.model" in cycles[1] and "fovea.py:4" in cycles[1]
    assert "pkg.eye.model -> pkg.eye.fovea" in cycles[1]


def test_an_engine_module_reaching_http_is_reported(tmp_path):
    root = _package(tmp_path, {
        "__init__.py": "",
        "eye/__init__.py": "",
        "eye/search.py": "from ..engine.backend import Backend\n",
        "eye/grid.py": "import numpy\n",
        "engine/__init__.py": "",
        "engine/backend.py": "def f():\n    from ..api.errors import ApiError\n",
        "api/__init__.py": "",
        "api/errors.py": "from fastapi import HTTPException\n",
        "api/app.py": "import fastapi\n",
    })
    edges, modules = import_graph(root)
    found = http_reach(edges, modules, layers=("pkg.eye", "pkg.engine"), forbidden=("fastapi", "pkg.api"))
    assert [f.splitlines()[0] for f in found] == ["pkg.engine.backend reaches HTTP:", "pkg.eye.search reaches HTTP:"]
    assert "pkg.engine.backend -> pkg.api.errors" in found[1]


def test_long_files_are_reported(tmp_path):
    root = _package(tmp_path, {"short.py": "x = 1\n" * 400, "long.py": "x = 1\n" * 401})
    assert [s.rsplit("/", 1)[-1] for s in long_files(root)] == ["long.py: 401 lines"]
