"""A digest of the code a training runs: a module and every ``semstruct`` module it imports.

A finished training is reused only when its configuration, its inputs and this digest
are unchanged, so an edit to the network, the loss or the loop retrains while an edit to a
notebook's analysis cell, a plot or a report does not.
"""

from __future__ import annotations

import ast
import hashlib
from functools import lru_cache
from pathlib import Path

__all__ = ["code_digest"]


_PACKAGE_ROOT = Path(__file__).resolve().parents[1]  # src/semstruct


def _module_file(name: str) -> Path | None:
    """The source file of ``semstruct`` module ``name``, found without importing it; None for a non-module."""
    relative = Path(*name.split(".")[1:])
    for path in (_PACKAGE_ROOT / relative / "__init__.py", (_PACKAGE_ROOT / relative).with_suffix(".py")):
        if path.is_file():
            return path
    return None


def _imports(name: str, path: Path) -> set[str]:
    """The ``semstruct`` modules that module ``name`` (at ``path``) imports, also inside functions."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            found.add(base)
            found |= {f"{base}.{alias.name}" for alias in node.names}
    return {m for m in found if m.split(".")[0] == "semstruct"}


@lru_cache(maxsize=None)
def code_digest(module: str) -> str:
    """SHA-256 over the source of ``module`` and its ``semstruct`` import closure.

    Parameters
    ----------
    module : str
        a dotted module name (``"semstruct.methods.orientdream.diffusion"``).

    Returns
    -------
    str
        64 hex digits; it changes when any file of the closure changes.
    """
    seen: dict[str, Path] = {}
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = _module_file(name)
        if path is None:  # a name imported from a module, not a module
            continue
        seen[name] = path
        todo.extend(_imports(name, path) - seen.keys())
    digest = hashlib.sha256()
    for name in sorted(seen):
        digest.update(name.encode() + b"\0" + seen[name].read_bytes() + b"\0")
    return digest.hexdigest()
