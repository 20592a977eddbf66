"""Short, readable text for the values of a claims ledger (the full value stays one click away)."""

from __future__ import annotations

import json
from typing import Any

__all__ = ["brief", "effect_of", "is_long"]


def _number(x: float) -> str:
    return f"{x:.4g}"


def _flat(value: Any) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return _number(value)
    if isinstance(value, dict):
        return "; ".join(f"{k}: {_flat(v)}" for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return ", ".join(_flat(v) for v in value)
    return str(value)


def brief(value: Any, limit: int = 110) -> str:
    """One line for a ledger value: numbers to 4 significant digits, mappings as ``key: value; …``.

    Parameters
    ----------
    value : Any
        a number, string, list or (nested) dict from ``claims.json``.
    limit : int, optional
        the most characters kept; a longer text ends in ``…``.

    Returns
    -------
    str
        the text, without newlines.
    """
    text = _flat(value).replace("\n", " ")
    return text if len(text) <= limit else text[: limit - 1].rstrip() + "…"


def effect_of(measured: Any) -> Any:
    """The part of a claim's ``measured`` a reader reads first: its ``effect`` entry when it has one.

    Parameters
    ----------
    measured : Any
        the ledger's ``measured`` value (:meth:`semstruct.report.claims.Claim.from_comparison`
        stores ``{"effect": …, **context}`` when it has context).

    Returns
    -------
    Any
        ``measured["effect"]`` or ``measured`` itself.
    """
    return measured["effect"] if isinstance(measured, dict) and "effect" in measured else measured


def is_long(value: Any, limit: int = 110) -> bool:
    """Whether :func:`brief` shortens ``value`` or drops part of it (so the full value must be linked).

    Parameters
    ----------
    value : Any
        a ledger value.
    limit : int, optional
        as for :func:`brief`.

    Returns
    -------
    bool
        ``True`` for a mapping or list, or a text longer than ``limit``.
    """
    return isinstance(value, (dict, list, tuple)) or len(json.dumps(value, default=str)) > limit
