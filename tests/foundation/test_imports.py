"""The import graph of app/ and kinematics/: no circles, routers import no router, the pure
math imports nothing from the app. Built from the source by AST (relative imports resolved,
imports inside functions counted too: a circle hidden in a function is still a circle)."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import REPO

PACKAGES = ("app", "kinematics")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    """Every module by name; a C extension's source (``*.c``) is a module too, one that
    imports nothing."""
    out = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.c")):
            out[_module_name(path)] = path
        for path in sorted((REPO / package).rglob("*.py")):
            out[_module_name(path)] = path
    return out


def _resolve(mod: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = mod.split(".") if is_package else mod.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def _target(name: str, known: dict[str, Path]) -> str | None:
    """The longest known module ``name`` starts with (``a.b.c`` -> module ``a.b`` when ``c``
    is a name in it)."""
    while name:
        if name in known:
            return name
        name = name.rpartition(".")[0]
    return None


def import_graph() -> dict[str, set[str]]:
    """module -> the app/kinematics modules it imports (anywhere in its body)."""
    known = modules()
    graph: dict[str, set[str]] = {}
    for mod, path in known.items():
        if path.suffix != ".py":
            graph[mod] = set()
            continue
        tree = ast.parse(path.read_text(), str(path))
        is_package = path.name == "__init__.py"
        edges: set[str] = set()
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(mod, is_package, node)
                # ``from . import x`` / ``from pkg import mod``: the submodule when it is one
                names = [f"{base}.{a.name}" for a in node.names] or [base]
            for name in names:
                target = _target(name, known)
                if target is not None and target != mod:
                    edges.add(target)
        graph[mod] = edges
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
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


def _path(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """One circle through the component, for the message: a -> b -> ... -> a."""
    inside = set(component)
    start = component[0]
    seen = {start: [start]}
    todo = [start]
    while todo:
        v = todo.pop(0)
        for w in sorted(graph[v] & inside):
            if w == start:
                return [*seen[v], start]
            if w not in seen:
                seen[w] = [*seen[v], w]
                todo.append(w)
    return component


def test_no_import_circles():
    graph = import_graph()
    found = [" -> ".join(_path(graph, c)) for c in cycles(graph)]
    assert not found, "import circles:\n" + "\n".join(found)


def routers() -> set[str]:
    """The modules that define a module-level ``router = APIRouter(...)`` (the api_* modules
    and the WebSocket's ws.py; ``api_common`` is what they share, not a router)."""
    out = set()
    for mod, path in modules().items():
        if path.suffix != ".py":
            continue
        for node in ast.parse(path.read_text()).body:
            if (
                isinstance(node, ast.Assign)
                and any(isinstance(t, ast.Name) and t.id == "router" for t in node.targets)
                and isinstance(node.value, ast.Call)
                and getattr(node.value.func, "id", None) == "APIRouter"
            ):
                out.add(mod)
    return out


def test_routers_import_no_other_router():
    graph, found = import_graph(), routers()
    assert {"app.server.api_motion", "app.server.api_teach", "app.server.ws"} <= found
    bad = [f"{m} -> {t}" for m in found for t in graph[m] if t in found]
    assert not bad, "a router imports another router:\n" + "\n".join(sorted(bad))


def test_nothing_below_the_routers_imports_a_router():
    """The HTTP layer sits on top: only the app factory wires the routers together."""
    graph, found = import_graph(), routers()
    top = {"app.server.app"}
    bad = [
        f"{m} -> {t}"
        for m, ts in graph.items()
        if m not in found and m not in top
        for t in ts
        if t in found
    ]
    assert not bad, "\n".join(sorted(bad))


def test_kinematics_imports_nothing_from_the_app():
    graph = import_graph()
    bad = [
        f"{m} -> {t}"
        for m, ts in graph.items()
        if m.startswith("kinematics")
        for t in ts
        if t.split(".")[0] == "app"
    ]
    assert not bad, "\n".join(sorted(bad))


def test_the_graph_sees_relative_and_function_level_imports():
    """The graph is only as good as its parser: compute's pool jobs import inside functions,
    with relative imports."""
    graph = import_graph()
    assert "app.server.store" in graph["app.server.compute"]
    assert "app.server.errors" in graph["app.server.compute"]
    assert "kinematics" in graph["app.server.compute"]  # ``import kinematics`` in _robot()


if __name__ == "__main__":  # the figures: python -m tests.foundation.test_imports
    g = import_graph()
    print(
        f"modules {len(g)}, edges {sum(map(len, g.values()))}, "
        f"circles {len(cycles(g))}: {cycles(g)}"
    )
