"""The claims ledger: ``reports/<chapter>/claims.json`` and ``metrics.json``.

A claim pairs one sentence of the dissertation with what the shipped code measured.
``reproduced`` is always computed from the measured numbers by the caller's test (a
comparison, an ordering), never typed in; ``None`` means the claim could not be tested
in this run (say why in ``note``).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Claim:
    """One row of the ledger.

    Attributes:
        id: short stable identifier, unique within the chapter (``"fig7_6_order"``).
        ref: where the dissertation makes the claim (``"Fig. 7.6"``, ``"§7.2.4"``).
        claim: the claim in one sentence.
        paper: the dissertation's value or ordering, as text or number.
        measured: what this run measured, as text or number.
        reproduced: the verdict computed from ``measured``; ``None`` if not testable here.
        note: how the verdict was decided, and anything a reader must know (stand-ins, caveats).
    """

    id: str
    ref: str
    claim: str
    paper: Any
    measured: Any
    reproduced: bool | None
    note: str = ""

    def __post_init__(self) -> None:
        if self.reproduced is not None and not isinstance(self.reproduced, bool):
            # numpy booleans sneak in from comparisons; the ledger stores plain JSON booleans
            object.__setattr__(self, "reproduced", bool(self.reproduced))


def _plain(value: Any) -> Any:
    """Numbers, strings, lists and dicts only (numpy scalars and arrays converted)."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def write_claims(output_dir: str | Path, claims: list[Claim]) -> Path:
    """Write ``claims.json`` (a list of claim objects) and return its path."""
    ids = [c.id for c in claims]
    duplicated = sorted({i for i in ids if ids.count(i) > 1})
    if duplicated:
        raise ValueError(f"claim ids must be unique, repeated: {', '.join(duplicated)}")
    path = Path(output_dir) / "claims.json"
    path.write_text(json.dumps([_plain(asdict(c)) for c in claims], indent=2) + "\n")
    return path


def read_claims(path: str | Path) -> list[Claim]:
    """Read a ``claims.json`` written by :func:`write_claims`."""
    return [Claim(**row) for row in json.loads(Path(path).read_text())]


def write_metrics(output_dir: str | Path, metrics: dict[str, Any]) -> Path:
    """Write ``metrics.json``: a flat or shallow mapping whose leaves are finite numbers.

    Raises:
        ValueError: a leaf is not a number, or is NaN/inf (DVC cannot compare those).
    """

    def check(prefix: str, value: Any) -> Any:
        if isinstance(value, dict):
            return {k: check(f"{prefix}.{k}", v) for k, v in value.items()}
        if hasattr(value, "item"):
            value = value.item()
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"metric {prefix.lstrip('.')} = {value!r}: must be a number")
        if not math.isfinite(value):
            raise ValueError(f"metric {prefix.lstrip('.')} = {value!r}: must be finite")
        return value

    path = Path(output_dir) / "metrics.json"
    path.write_text(json.dumps(check("", metrics), indent=2) + "\n")
    return path
