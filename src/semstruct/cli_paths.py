"""Checks of the paths the command line is given, made before any work starts.

Every check raises :class:`UsageError` naming the argument and its value, which
:func:`semstruct.cli.main` prints as one line and exits 2 with.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["UsageError", "input_file", "input_dir", "output_file", "output_dir", "writable_dir", "distinct_paths"]


class UsageError(Exception):
    """A command-line argument names a path or value the command cannot use."""

    def __init__(self, argument: str, value: object, problem: str):
        super().__init__(f"{argument} {value}: {problem}")


def input_file(argument: str, value: str | Path) -> Path:
    """``value`` as a readable file."""
    path = Path(value)
    if path.is_dir():
        raise UsageError(argument, value, "is a folder, expected a file")
    if not path.is_file():
        raise UsageError(argument, value, "file not found")
    if not os.access(path, os.R_OK):
        raise UsageError(argument, value, "file is not readable")
    return path


def input_dir(argument: str, value: str | Path) -> Path:
    """``value`` as an existing folder."""
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise UsageError(argument, value, "is a file, expected a folder")
    if not path.is_dir():
        raise UsageError(argument, value, "folder not found")
    return path


def _check_writable(argument: str, value: str | Path, folder: Path) -> None:
    """``folder``, or the nearest existing folder above it, must be a folder a file can be created in."""
    folder = folder.absolute()
    existing = next(p for p in (folder, *folder.parents) if p.exists())
    if not existing.is_dir():
        raise UsageError(argument, value, f"{existing} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as err:
        raise UsageError(argument, value, f"cannot write in {existing} ({err.strerror or err})") from None


def output_file(argument: str, value: str | Path, *, force: bool = False) -> Path:
    """``value`` as a file that can be written: not a folder, not an existing file unless ``force``."""
    path = Path(value)
    if path.is_dir():
        raise UsageError(argument, value, "is a folder, expected a file name")
    if path.exists() and not force:
        raise UsageError(argument, value, "already exists (add --force to overwrite it)")
    _check_writable(argument, value, path.parent)
    return path


def output_dir(argument: str, value: str | Path) -> Path:
    """``value`` as a folder to create: it may exist only as an empty folder."""
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise UsageError(argument, value, "is a file, expected a folder to create")
    if path.is_dir() and any(path.iterdir()):
        raise UsageError(argument, value, "folder exists and is not empty (remove it or choose another)")
    _check_writable(argument, value, path.parent)
    return path


def writable_dir(argument: str, value: str | Path, folder: Path) -> Path:
    """``folder`` (derived from the argument's ``value``) can hold new files, or be created."""
    _check_writable(argument, value, folder)
    return folder


def distinct_paths(paths: dict[str, Path | None]) -> None:
    """Refuse two arguments naming the same file (an output over an input, two outputs in one file).

    Parameters
    ----------
    paths : dict[str, Path or None]
        argument name → path (``None`` entries are skipped).
    """
    seen: dict[Path, str] = {}
    for argument, path in paths.items():
        if path is None:
            continue
        key = Path(os.path.realpath(path))
        if key in seen:
            raise UsageError(argument, path, f"is the same file as {seen[key]}")
        seen[key] = argument
