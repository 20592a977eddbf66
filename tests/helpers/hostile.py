"""Crafted inputs shared by the hostile-input tests: payloads that would leave a marker file if run."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import tempfile
from pathlib import Path

import pytest


class TouchPayload:
    """Pickles to a call of ``os.system('touch <marker>')``: unpickling it runs the command."""

    def __init__(self, marker: Path):
        self.marker = Path(marker)

    def __reduce__(self):
        return os.system, (f"touch '{self.marker}'",)


def tree(folder: Path) -> list[str]:
    """Every path under ``folder``, relative and sorted (to assert that nothing was written)."""
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))


def run_cli(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    """``semstruct ARGS`` run by :func:`semstruct.cli.main` in this process, in ``cwd``; stdout and stderr captured."""
    from semstruct.cli import main

    out, err = io.StringIO(), io.StringIO()
    previous = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(args))
            except SystemExit as exit_:  # argparse refuses an argument
                code = exit_.code
    finally:
        os.chdir(previous)
    return subprocess.CompletedProcess(["semstruct", *args], code, out.getvalue(), err.getvalue())


def assert_refused(result: subprocess.CompletedProcess, *names) -> None:
    """A user error: exit 2 and one line on stderr, no traceback, naming every one of ``names``."""
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    for name in names:
        assert str(name) in lines[0], (name, lines[0])


@pytest.fixture
def unwritable(tmp_path):
    """A folder no file can be created in (read-only permissions; /sys when running as root)."""
    folder = tmp_path / "readonly"
    folder.mkdir()
    folder.chmod(0o555)
    for candidate in (folder, Path("/sys")):
        try:
            with tempfile.TemporaryFile(dir=candidate):
                pass
        except OSError:
            yield candidate
            break
    else:
        pytest.skip("no unwritable folder on this machine")
    folder.chmod(0o755)
