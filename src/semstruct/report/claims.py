"""The claims ledger: ``reports/<chapter>/claims.json`` and ``metrics.json``.

A claim pairs one sentence of the dissertation with what the shipped code measured, and a
**verdict** decided by code from the measured numbers, never typed in:

* ``"reproduced"`` / ``"contradicted"`` / ``"inconclusive"`` for a statistical comparison,
  by the one rule of :mod:`semstruct.stats` (the effect beyond its margin in the paper's
  direction, beyond it the other way, or within it): build such claims with
  :meth:`Claim.from_comparison`;
* ``"reproduced"`` / ``"contradicted"`` for a claim that is not a statistical comparison
  (a deterministic property holds or not, a threshold on one exact number):
  :meth:`Claim.from_property`, whose note says why no margin applies;
* ``"inconclusive"`` with ``reproduced=None`` for a claim that cannot be tested in this
  run: :meth:`Claim.untested`, whose note says why.

``reproduced`` is kept for compatibility and always agrees with the verdict: ``True`` iff
the verdict is ``"reproduced"``, ``False`` for ``"contradicted"`` or ``"inconclusive"``,
``None`` only for an untested claim.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from semstruct.stats.significance import VERDICTS, Comparison, combine, decided


@dataclass(frozen=True)
class Claim:
    """One row of the ledger.

    Attributes
    ----------
    id : str
        short stable identifier, unique within the chapter (``"fig7_6_order"``).
    ref : str
        where the dissertation makes the claim (``"Fig. 7.6"``, ``"§7.2.4"``).
    claim : str
        the claim in one sentence.
    paper : Any
        the dissertation's value or ordering, as text or number.
    measured : Any
        what this run measured, as text or number; for a comparison the effect and
        its interval (:meth:`semstruct.stats.Comparison.text`), and for an inconclusive
        one the smallest effect the sample could detect.
    reproduced : bool or None
        ``True`` iff ``verdict == "reproduced"``; ``None`` if not testable here.
    note : str
        how the verdict was decided, and anything a reader must know (stand-ins, caveats).
    verdict : str or None
        ``"reproduced"``, ``"contradicted"`` or ``"inconclusive"``. Left out, it is
        derived from ``reproduced`` where that is unambiguous (``True`` → reproduced,
        ``None`` → inconclusive); ``reproduced=False`` must say which of the other two.
    sizing : dict or None
        for a comparison whose paper effect is known (:meth:`from_comparison` with
        ``paper_effect``): per part, the paper's effect, the smallest effect this sample
        could detect, whether the paper's effect is larger than that (``decidable``) and the
        units an effect of the paper's size would need (``units_needed``).

    Raises
    ------
    ValueError
        an unknown verdict, or a verdict that disagrees with ``reproduced``.
    """

    id: str
    ref: str
    claim: str
    paper: Any
    measured: Any
    reproduced: bool | None
    note: str = ""
    verdict: str | None = None
    sizing: dict | None = None

    def __post_init__(self) -> None:
        if self.reproduced is not None and not isinstance(self.reproduced, bool):
            # numpy booleans sneak in from comparisons; the ledger stores plain JSON booleans
            if not hasattr(self.reproduced, "__bool__") or isinstance(self.reproduced, str):
                raise ValueError(f"claim {self.id}: reproduced must be true, false or null, got {self.reproduced!r}")
            object.__setattr__(self, "reproduced", bool(self.reproduced))
        if self.verdict is None:
            if self.reproduced is False:
                raise ValueError(
                    f"claim {self.id}: reproduced=False needs verdict='contradicted' or 'inconclusive' "
                    "(build it with Claim.from_comparison or Claim.from_property)"
                )
            object.__setattr__(self, "verdict", "reproduced" if self.reproduced else "inconclusive")
        if self.verdict not in VERDICTS:
            raise ValueError(f"claim {self.id}: verdict must be one of {', '.join(VERDICTS)}, got {self.verdict!r}")
        if self.reproduced is None:
            if self.verdict != "inconclusive":
                raise ValueError(f"claim {self.id}: an untested claim (reproduced=None) has verdict 'inconclusive', got {self.verdict!r}")
        elif self.reproduced != (self.verdict == "reproduced"):
            raise ValueError(f"claim {self.id}: reproduced={self.reproduced} disagrees with verdict {self.verdict!r}")

    @classmethod
    def from_comparison(
        cls,
        id: str,
        ref: str,
        claim: str,
        paper: Any,
        comparison: Comparison | Mapping[str, Comparison | str],
        note: str = "",
        context: Mapping[str, Any] | None = None,
        require: str = "all",
        paper_effect: float | Mapping[str, float] | None = None,
    ) -> Claim:
        """A claim decided by :mod:`semstruct.stats`: one comparison, or several combined.

        ``measured`` is the comparison's text, or ``{part: text}``; with ``context``,
        ``{"effect": <that>, **context}``.

        Parameters
        ----------
        comparison : Comparison or Mapping[str, Comparison or str]
            a :class:`~semstruct.stats.Comparison`, or a mapping of named parts
            (comparisons, or verdict strings for parts decided without a margin).
        context : Mapping[str, Any], optional
            extra numbers for the reader (means per method, ...), stored beside the
            effects in ``measured``.
        require : str, optional
            how parts combine (:func:`semstruct.stats.combine`): ``"all"`` or ``"majority"``.
        paper_effect : float or Mapping[str, float], optional
            the dissertation's own effect in the comparison's units (one number, or one per
            part); it fills :attr:`sizing`, so the ledger says whether this sample could have
            detected an effect of the paper's size.
        """
        if isinstance(comparison, Comparison):
            verdict, effects = comparison.verdict, comparison.text()
        else:
            if not comparison:
                raise ValueError(f"claim {id}: comparison has no parts")
            verdict = combine(list(comparison.values()), require=require)
            effects = {k: v.text() if isinstance(v, Comparison) else v for k, v in comparison.items()}
        measured = effects if context is None else {"effect": effects, **context}
        sizing = None if paper_effect is None else _sizing(id, comparison, paper_effect)
        return cls(id, ref, claim, paper, measured, verdict == "reproduced", note, verdict, sizing)

    @classmethod
    def from_trainings(
        cls,
        id: str,
        ref: str,
        claim: str,
        paper: Any,
        trainings: Mapping[str, Comparison | Mapping[str, Comparison | str]],
        note: str = "",
        context: Mapping[str, Any] | None = None,
        require: str = "all",
        paper_effect: float | Mapping[str, float] | None = None,
    ) -> Claim:
        """A claim measured once per training (seed): decided only where every training decides it alike.

        Each training's comparison (or parts, combined with ``require``) gives that training's
        verdict, as :meth:`from_comparison` would; the claim's verdict is theirs when they all
        agree and inconclusive otherwise (:func:`semstruct.stats.combine` with
        ``"unanimous"``). An interval over test samples does not cover the spread between
        trainings, so a verdict one training reaches and another does not was never decided.
        ``measured`` is ``{training: that training's effects}`` (beside ``context``). With
        ``paper_effect`` (as for :meth:`from_comparison`), :attr:`sizing` has each training's
        parts under ``"<training> <part>"`` (``"<training>"`` for a single comparison).
        """
        if not trainings:
            raise ValueError(f"claim {id}: no trainings to decide on")
        each = {name: cls.from_comparison(id, ref, claim, paper, comparison, require=require, paper_effect=paper_effect)
                for name, comparison in trainings.items()}
        verdict = combine([c.verdict for c in each.values()], require="unanimous")
        effects = {name: c.measured for name, c in each.items()}
        measured = effects if context is None else {"effect": effects, **context}
        sizing = None if paper_effect is None else {f"{name} {part}".strip(): size for name, c in each.items() for part, size in c.sizing.items()}
        return cls(id, ref, claim, paper, measured, verdict == "reproduced", note, verdict, sizing)

    @classmethod
    def from_property(cls, id: str, ref: str, claim: str, paper: Any, measured: Any, holds: bool, note: str) -> Claim:
        """A claim that is not a statistical comparison: reproduced if ``holds``, else contradicted.

        ``note`` must say how ``holds`` was decided and why no margin applies.
        """
        if not note:
            raise ValueError(f"claim {id}: a claim decided without a margin needs a note saying why none applies")
        verdict = decided(bool(holds))
        return cls(id, ref, claim, paper, measured, verdict == "reproduced", note, verdict)

    @classmethod
    def untested(cls, id: str, ref: str, claim: str, paper: Any, measured: Any, note: str) -> Claim:
        """A claim this run cannot test: ``reproduced=None``, verdict inconclusive; ``note`` says why."""
        if not note:
            raise ValueError(f"claim {id}: an untested claim needs a note saying why")
        return cls(id, ref, claim, paper, measured, None, note, "inconclusive")


def _size(comparison: Comparison, paper_effect: float) -> dict[str, Any]:
    paper_effect = float(paper_effect)
    if not math.isfinite(paper_effect):
        raise ValueError(f"paper_effect must be finite, got {paper_effect!r}")
    # a spread of exactly 0 (every unit's difference the same, e.g. both sides 0 everywhere) measures no noise at all:
    # it says nothing about what the sample could have detected
    spread = comparison.margin > 0
    return {
        "paper_effect": round(paper_effect, 4),
        "detectable": round(comparison.margin, 4) if math.isfinite(comparison.margin) else math.inf,
        "decidable": bool(spread and abs(paper_effect) > comparison.margin),
        "units": comparison.n,
        "units_needed": comparison.units_for(paper_effect) if spread else None,
    }


def _sizing(id: str, comparison: Comparison | Mapping[str, Comparison | str], paper_effect: float | Mapping[str, float]) -> dict:
    """:attr:`Claim.sizing`: ``{part: size}`` (``{"": size}`` for one comparison)."""
    parts = {"": comparison} if isinstance(comparison, Comparison) else dict(comparison)
    effects = paper_effect if isinstance(paper_effect, Mapping) else {k: paper_effect for k in parts}
    unknown = sorted(set(effects) - set(parts))
    if unknown:
        raise ValueError(f"claim {id}: paper_effect names parts that are not compared: {', '.join(unknown)}")
    return {k: _size(parts[k], e) for k, e in effects.items() if isinstance(parts[k], Comparison)}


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
    """Read a ``claims.json`` written by :func:`write_claims`.

    A ledger written before verdicts existed has no ``verdict``: it is derived from
    ``reproduced`` (``True`` → reproduced, ``None`` → inconclusive, ``False`` →
    inconclusive, since an old ``False`` only says the test failed, not that the opposite
    was shown).
    """
    claims = []
    for row in json.loads(Path(path).read_text()):
        if row.get("verdict") is None:
            row = {**row, "verdict": "reproduced" if row.get("reproduced") is True else "inconclusive"}
        claims.append(Claim(**row))
    return claims


def write_metrics(output_dir: str | Path, metrics: dict[str, Any]) -> Path:
    """Write ``metrics.json``: a flat or shallow mapping whose leaves are finite numbers.

    Raises
    ------
    ValueError
        a leaf is not a number, or is NaN/inf (DVC cannot compare those).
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
