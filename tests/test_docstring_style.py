"""Docstrings use one style, numpydoc: ``Parameters`` over a dash underline, never Google's ``Args:``.

Every module, class and function docstring in ``src/semstruct`` is read (with :mod:`ast`, so
code and comments do not count) and fails on a Google-style section header such as
``Args:``, ``Returns:`` or ``Raises:`` alone on a line.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "semstruct"

GOOGLE_HEADER = re.compile(r"^[ \t]*(Args|Arguments|Returns|Raises|Attributes|Yields|Example|Examples):[ \t]*$", re.MULTILINE)

MODULES = sorted(p.relative_to(SRC).as_posix() for p in SRC.rglob("*.py"))


def google_sections(path: Path) -> list[str]:
    """``"<line>: <header>"`` of every Google-style section header in the docstrings of ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        if not (node.body and isinstance(node.body[0], ast.Expr) and isinstance(node.body[0].value, ast.Constant)):
            continue
        doc = node.body[0].value
        if not isinstance(doc.value, str):
            continue
        for match in GOOGLE_HEADER.finditer(doc.value):
            line = doc.lineno + doc.value.count("\n", 0, match.start())
            found.append(f"{line}: {match.group(1)}:")
    return found


@pytest.mark.parametrize("module", MODULES)
def test_docstrings_are_numpydoc(module):
    found = google_sections(SRC / module)
    assert not found, (
        f"src/semstruct/{module} has Google-style docstring sections (write numpydoc: "
        f"'Parameters' over '----------', 'name : type', the description indented by 4): {', '.join(found)}"
    )


def test_the_check_finds_a_google_section(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text('def f(x):\n    """Twice x.\n\n    Args:\n        x: a number.\n    """\n    return 2 * x\n')
    assert google_sections(sample) == ["4: Args:"]
    sample.write_text('def f(x):\n    """Twice x.\n\n    Parameters\n    ----------\n    x : float\n    """\n    # Args:\n    return 2 * x\n')
    assert google_sections(sample) == []
