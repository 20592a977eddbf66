"""The package's imports go one way, down the layers of DESIGN.md, and form no cycle.

Every ``import``/``from … import`` in ``src/semstruct`` counts, also those inside functions.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: Lowest first. A module may import its own layer and the layers before it, never a later one.
LAYERS = [
    {"core"},
    {"types"},
    {"geometry"},
    {"render"},
    {"data"},
    {"nn"},
    {"metrics"},
    {"stats"},
    {"viz"},
    {"methods"},
    {"chapters"},
    {"config"},
    {"report"},
    {"run"},
    {"cli", "cli_paths"},
]
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def module_name(path: Path) -> str:
    parts = path.with_suffix("").relative_to(SRC).parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in (SRC / "semstruct").rglob("*.py")}


def imports(name: str) -> set[str]:
    """The semstruct modules (or packages) that module ``name`` imports."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            # ``from pkg import module`` imports the module, ``from module import name`` the module
            found |= {f"{target}.{a.name}" if f"{target}.{a.name}" in MODULES else target for a in node.names}
    return {m for m in found if m.split(".")[0] == "semstruct" and m != name}


GRAPH = {name: imports(name) for name in MODULES}


def layer(name: str) -> str:
    return name.split(".")[1] if "." in name else ""


def test_every_top_level_module_has_a_layer():
    assert {layer(m) for m in MODULES if m != "semstruct"} <= set(RANK)


@pytest.mark.parametrize("name", sorted(m for m in MODULES if m != "semstruct"))
def test_imports_go_down_the_layers(name):
    against = sorted(d for d in GRAPH[name] if layer(d) and RANK[layer(d)] > RANK[layer(name)])
    assert not against, f"{name} ({layer(name)}) imports a later layer: {', '.join(against)}"


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm: the components with more than one node (the cycles)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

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


def package_graph(depth: int) -> dict[str, set[str]]:
    """Imports between packages ``depth`` levels deep (2: ``semstruct.data``, 3: ``semstruct.data.synth``)."""
    cut = lambda m: ".".join(m.split(".")[:depth])  # noqa: E731
    graph: dict[str, set[str]] = {}
    for name, deps in GRAPH.items():
        graph.setdefault(cut(name), set()).update(cut(d) for d in deps if cut(d) != cut(name))
    return graph


def test_modules_form_no_cycle():
    assert strongly_connected(GRAPH) == []


@pytest.mark.parametrize("depth", [2, 3])
def test_packages_form_no_cycle(depth):
    """Neither the layers nor the folders inside one (``data.formats`` / ``data.synth``, one method and another) import in a circle."""
    assert strongly_connected(package_graph(depth)) == []


def test_cycle_finder_finds_a_cycle():
    assert strongly_connected({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
