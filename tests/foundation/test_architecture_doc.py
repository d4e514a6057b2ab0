"""docs/architecture.md stays true: every repository path it names in backticks exists, and
the target layout it plans keeps its arrows pointing down, except the ones it lists."""

from __future__ import annotations

import re

from tests.conftest import REPO
from tests.foundation.test_imports import import_graph

DOC = REPO / "docs/architecture.md"
TOP = ("app/", "kinematics/", "static/", "firmware/", "tests/", "docs/", "scripts/")


def named_paths() -> list[str]:
    """The backticked tokens that are repository paths (start with a top folder)."""
    tokens = re.findall(r"`([^`\s]+)`", DOC.read_text())
    return sorted({t for t in tokens if t.startswith(TOP)})


def test_every_path_it_names_exists():
    paths = named_paths()
    assert len(paths) > 30, paths  # the parser found the paths
    missing = [p for p in paths if not (REPO / p).exists()]
    assert not missing, f"docs/architecture.md names paths that do not exist: {missing}"


def _module(path: str) -> str:
    return path.removesuffix("/").removesuffix(".py").replace("/", ".")


def _layer_of() -> dict[str, int]:
    """Module -> planned layer (0 core, 1 services, 2 api), from the doc's target layout."""
    text = DOC.read_text().split("## Target layout", 1)[1]
    core, rest = text.split("*app/server/services/*:", 1)
    services, rest = rest.split("*app/server/api/*:", 1)
    api = rest.split("Arrows that still point up", 1)[0]
    out = {}
    for layer, part in enumerate((core, services, api)):
        for p in re.findall(r"`(app/server/[^`]+)`", part):
            out[_module(p)] = layer
    return out


def test_the_planned_layers_point_down_but_for_the_listed_arrows():
    layer = _layer_of()
    assert layer["app.server.safety_core"] == 0 and layer["app.server.ws"] == 2
    graph = import_graph()
    listed = DOC.read_text().split("Arrows that still point up", 1)[1]
    listed_pairs = set(re.findall(r"- `([^`]+)` imports[^`]*`([^`]+)`", listed))
    up = []
    for mod, targets in graph.items():
        here = layer.get(mod, layer.get(mod.rpartition(".")[0]))  # store.* as store/
        for t in targets:
            there = layer.get(t, layer.get(t.rpartition(".")[0]))
            if here is not None and there is not None and there > here:
                up.append((mod, t))
    unlisted = [
        f"{m} -> {t}"
        for m, t in up
        if not any(
            _module(a) == m and _module(b) in (t, t.rpartition(".")[0]) for a, b in listed_pairs
        )
    ]
    assert not unlisted, "imports pointing up, not listed in docs/architecture.md:\n" + "\n".join(
        sorted(unlisted)
    )
