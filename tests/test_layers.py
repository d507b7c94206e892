"""The package's layers hold: no module imports a higher layer, and no imports go round.

Every import counts, also those inside functions and under ``TYPE_CHECKING``: a
cycle there is a cycle of the design even when Python tolerates it at run time.
Run alone: ``.venv/bin/python -m pytest tests/test_layers.py``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parents[1] / "src"

#: From the bottom up; a module may import its own layer and those below. A first-level
#: name not listed is application code (the top layer): the CLI, the HMI, OPC UA, reports.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "enums", "checks", "expressions", "filters", "configs", "state"),
    ("plant",),
    ("sensors",),
    ("sources",),
    ("detect",),
    ("redundancy",),
    ("identify",),
    ("rules",),
    ("diagnosis", "supervisor"),
    ("store",),
    ("application",),
    ("configuration",),
)
TOP = len(LAYERS)


def _module(path: Path) -> str:
    parts = list(path.relative_to(SOURCE).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, name: str) -> set[str]:
    """Every dpfdi module ``path`` imports (``from a import b`` also counts ``a.b``)."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "dpfdi")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                stem = package[: len(package) - node.level + 1]
                target = ".".join(stem + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] == "dpfdi":
                found.add(target)
                found.update(f"{target}.{a.name}" for a in node.names)
    return found


def _graph() -> dict[str, set[str]]:
    files = {_module(p): p for p in (SOURCE / "dpfdi").rglob("*.py")}
    return {name: {t for t in _imports(path, name) if t in files and t != name}
            for name, path in files.items()}


def _first_level(module: str) -> str:
    return ".".join(module.split(".")[:2])


def layer(module: str) -> int:
    """The layer of a module, from its first-level package or module name."""
    parts = module.split(".")
    name = parts[1] if len(parts) > 1 else ""
    return next((k for k, names in enumerate(LAYERS) if name in names), TOP)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected sets of more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(graph.get(node, ())):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            members = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                members.append(member)
                if member == node:
                    break
            if len(members) > 1:
                found.append(sorted(members))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


GRAPH = _graph()


def test_no_module_imports_a_higher_layer() -> None:
    upward = sorted(
        f"{a} -> {b}" for a, targets in GRAPH.items() for b in targets if layer(b) > layer(a)
    )
    assert upward == []


def test_no_modules_import_each_other_in_a_cycle() -> None:
    assert _cycles(GRAPH) == []


def test_no_first_level_packages_import_each_other_in_a_cycle() -> None:
    packages: dict[str, set[str]] = {}
    for a, targets in GRAPH.items():
        for b in targets:
            if _first_level(a) != _first_level(b):
                packages.setdefault(_first_level(a), set()).add(_first_level(b))
    assert _cycles(packages) == []


@pytest.mark.parametrize(("graph", "expected"), [
    ({"a": {"b"}, "b": {"a"}, "c": set()}, [["a", "b"]]),
    ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
])
def test_the_cycle_finder_finds_cycles(
    graph: dict[str, set[str]], expected: list[list[str]]
) -> None:
    assert _cycles(graph) == expected


def test_the_layer_check_sees_an_upward_import() -> None:
    assert layer("dpfdi.detect.cusum") < layer("dpfdi.supervisor.scheduler")
    assert "dpfdi.supervisor.scheduler" in GRAPH["dpfdi.application.runner"]
    assert layer("dpfdi.cli") == layer("dpfdi.hmi.views") == TOP
