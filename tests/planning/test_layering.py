"""planning/ imports one way: no module of it imports one that (through others) imports it, and
its ground floor (backup.py) imports nothing else of planning."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

PACKAGE = Path(__file__).resolve().parents[2] / "strips_apprentice"


def _imports() -> nx.DiGraph:
    graph = nx.DiGraph()
    for path in sorted((PACKAGE / "planning").rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        graph.add_node(module)
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module \
                    and node.module.startswith("strips_apprentice.planning"):
                graph.add_edge(module, node.module)
    return graph


def test_planning_has_no_import_cycle() -> None:
    graph = _imports()
    assert "strips_apprentice.planning.search.lrtdp" in graph  # the walk found the package
    assert list(nx.simple_cycles(graph)) == []


def test_the_bellman_kernel_is_the_ground_floor() -> None:
    assert list(_imports().successors("strips_apprentice.planning.backup")) == []
