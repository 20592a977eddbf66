"""The package's imports go one way, down the layers of the README's Layout section, and form no cycle.

Every ``import``/``from … import`` in ``src/semstruct`` counts, also those inside functions.
"""

from __future__ import annotations

import pytest
from import_graph import GRAPH, MODULES, strongly_connected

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


def layer(name: str) -> str:
    return name.split(".")[1] if "." in name else ""


def test_every_top_level_module_has_a_layer():
    assert {layer(m) for m in MODULES if m != "semstruct"} <= set(RANK)


@pytest.mark.parametrize("name", sorted(m for m in MODULES if m != "semstruct"))
def test_imports_go_down_the_layers(name):
    against = sorted(d for d in GRAPH[name] if layer(d) and RANK[layer(d)] > RANK[layer(name)])
    assert not against, f"{name} ({layer(name)}) imports a later layer: {', '.join(against)}"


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
