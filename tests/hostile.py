"""Crafted inputs shared by the hostile-input tests: payloads that would leave a marker file if run."""

from __future__ import annotations

import os
from pathlib import Path


class TouchPayload:
    """Pickles to a call of ``os.system('touch <marker>')``: unpickling it runs the command."""

    def __init__(self, marker: Path):
        self.marker = Path(marker)

    def __reduce__(self):
        return os.system, (f"touch '{self.marker}'",)


def tree(folder: Path) -> list[str]:
    """Every path under ``folder``, relative and sorted (to assert that nothing was written)."""
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))
