"""Outputs that appear whole or not at all.

:func:`atomic_outputs` hands out temporary names beside each destination (same folder,
same suffix, so writers that pick a format from the suffix still work). When the block
finishes, every temporary is renamed onto its destination; when it raises, every
temporary and every folder it created is removed, so a failure in the second of two
outputs leaves neither.
"""

from __future__ import annotations

import os
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_outputs"]


def _missing_parents(path: Path) -> list[Path]:
    """The folders above ``path`` that do not exist yet, deepest first."""
    missing = []
    for parent in path.parents:
        if parent.exists():
            break
        missing.append(parent)
    return missing


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


@contextmanager
def atomic_outputs(*destinations: str | Path) -> Iterator[tuple[Path, ...]]:
    """Temporary paths for ``destinations``, renamed onto them only if the block succeeds.

    The caller writes a file or creates a folder at each temporary path. A destination
    that exists is replaced (a folder only if it is empty); the caller decides beforehand
    whether that is allowed. Missing parent folders are created and, on failure, removed;
    should a rename itself fail, the destinations already renamed are removed too, so the
    outputs never appear in part.

    Yields
    ------
    tuple[Path, ...]
        One temporary path per destination, in the same order.
    """
    destinations = tuple(Path(d) for d in destinations)
    token = secrets.token_hex(4)
    created: list[Path] = []
    temporaries: list[Path] = []
    moved: list[Path] = []
    try:
        for dest in destinations:
            for parent in reversed(_missing_parents(dest)):
                parent.mkdir()
                created.append(parent)
            temporaries.append(dest.with_name(f".{dest.stem}.partial-{token}{dest.suffix}"))
        yield tuple(temporaries)
        for temporary, dest in zip(temporaries, destinations):
            os.replace(temporary, dest)
            moved.append(dest)
    except BaseException:
        for path in [*temporaries, *moved]:
            _remove(path)
        for folder in reversed(created):
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()
        raise
