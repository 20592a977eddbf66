"""Each chapter's DVC stage depends on the code its notebook runs and on its own parameters only.

The code a notebook runs is the transitive closure of its ``semstruct`` imports over the
package's import graph (the one ``tests/test_layers.py`` checks). A stage must list every
method package in that closure and no other, its chapter module, the shared layers and the
runner; its parameters are its own section and its own rows of ``profiles``.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest
import yaml
from import_graph import GRAPH, MODULES

from semstruct.chapters import CHAPTERS
from semstruct.config import PROFILES

ROOT = Path(__file__).resolve().parents[1]
STAGES = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
SHARED = ["core", "types", "geometry", "render", "data", "nn", "metrics", "stats", "viz"]
RUNNER = ["src/semstruct/__init__.py", "src/semstruct/config.py", "src/semstruct/run.py", "src/semstruct/report/claims.py", "src/semstruct/report/tables.py"]


def notebook_imports(chapter: str) -> set[str]:
    nb = json.loads((ROOT / "notebooks" / f"{chapter}.ipynb").read_text())
    found = set()
    for cell in nb["cells"]:
        if cell["cell_type"] != "code":
            continue
        for node in ast.walk(ast.parse("".join(cell["source"]))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("semstruct"):
                found |= {f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in MODULES else node.module for a in node.names}
            elif isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.startswith("semstruct")}
    return found


def closure(start: set[str], chapter: str | None = None) -> set[str]:
    """``start`` and everything it imports.

    A method package counts as importing all its modules (its API loads them lazily). The
    chapter registry imports every chapter's schema to validate ``params.yaml``; another
    chapter's module is not followed, since validating its parameters runs none of its code.
    The chapters' shared modules (e.g. ``semstruct.chapters.real_scenes``) are followed.
    """
    seen, todo = set(), list(start)
    while todo:
        m = todo.pop()
        if m in seen or m == "semstruct.chapters" or (m.split(".")[-1] in CHAPTERS and m != f"semstruct.chapters.{chapter}"):
            continue
        seen.add(m)
        todo.extend(GRAPH.get(m, ()))
        if m.startswith("semstruct.methods.") and MODULES[m].name == "__init__.py":
            todo.extend(n for n in MODULES if n.startswith(m + "."))
    return seen


def method_packages(modules: set[str]) -> set[str]:
    return {f"src/semstruct/methods/{m.split('.')[2]}" for m in modules if m.startswith("semstruct.methods.")}


def chapter_modules(chapter: str, modules: set[str] = frozenset()) -> set[str]:
    """The registry, the shared schema, the chapter's own module and the chapters' shared modules among ``modules``."""
    shared = {m.split(".")[2] for m in modules if m.startswith("semstruct.chapters.")}
    return {f"src/semstruct/chapters/{name}.py" for name in ("__init__", "schema", chapter, *shared)}


def expected_code_deps(chapter: str) -> set[str]:
    runs = closure(notebook_imports(chapter) | {f"semstruct.chapters.{chapter}"}, chapter)
    return method_packages(runs) | chapter_modules(chapter, runs) | {*RUNNER, *(f"src/semstruct/{layer}" for layer in SHARED)}


@pytest.mark.parametrize("chapter", sorted(CHAPTERS))
def test_stage_depends_on_the_code_its_notebook_runs(chapter):
    code = {d for d in STAGES[chapter]["deps"] if d.startswith("src/")}
    assert code == expected_code_deps(chapter)
    assert f"notebooks/{chapter}.ipynb" in STAGES[chapter]["deps"]


@pytest.mark.parametrize("chapter", sorted(CHAPTERS))
def test_stage_depends_on_its_own_parameters(chapter):
    own = ["profile", chapter, *(f"profiles.{p}.{chapter}" for p in PROFILES)]
    assert sorted(STAGES[chapter]["params"]) == sorted([*own, "runtime", "profiles.paper.runtime"])


def test_every_profile_has_a_row_per_chapter():
    """DVC refuses a stage whose parameter key is missing, so every profile names every chapter (``{}`` for none).

    The paper profile also overrides the runtime (the stages list ``profiles.paper.runtime``).
    """
    profiles = yaml.safe_load((ROOT / "params.yaml").read_text())["profiles"]
    assert set(profiles) == set(PROFILES)
    for name, table in profiles.items():
        assert set(table) == set(CHAPTERS) | ({"runtime"} if name == "paper" else set()), name


def test_method_closure_sees_through_notebook_imports():
    """Chapter 3 runs Chapter 2's saved networks, so its stage needs UniPlane's code (and PlanarRecon's, its baseline)."""
    assert method_packages(closure(notebook_imports("ch3_planarnerf"), "ch3_planarnerf")) >= {
        "src/semstruct/methods/planarnerf", "src/semstruct/methods/uniplane", "src/semstruct/methods/planarrecon"}
    assert method_packages(closure(notebook_imports("ch6_cuts"), "ch6_cuts")) == {"src/semstruct/methods/cuts"}


def test_another_chapters_module_is_not_followed():
    """Chapter 6's stage validates Chapter 3's parameters through the registry but runs no PlanarNeRF code."""
    assert "semstruct.chapters.ch3_planarnerf" not in closure({"semstruct.chapters"}, "ch6_cuts")
