"""Render ``reports/README.md``: per chapter, the claims ledger and links to every output."""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from semstruct.chapters import CHAPTERS, PIPELINE_BUDGET_SECONDS
from semstruct.core.atomic import atomic_outputs
from semstruct.report.claims import Claim, read_claims
from semstruct.report.values import brief, effect_of, is_long
from semstruct.stats.significance import VERDICTS

THUMB_WIDTH = 220


def _cell(value: Any) -> str:
    return brief(value).replace("|", "\\|")


def _prose(text: Any) -> str:
    # claims and notes are read whole
    return str(text).replace("|", "\\|").replace("\n", " ")


def _full(value: Any) -> str:
    # one line of inline HTML, so it stays inside its table cell (GitHub and the index page render it)
    text = html.escape(json.dumps(value, ensure_ascii=False, indent=None)).replace("|", "&#124;")
    return f"<details><summary>all numbers</summary><code>{text}</code></details>"


def _verdict(claim: Claim) -> str:
    if claim.reproduced is None:
        return "inconclusive (not tested)"
    return {"reproduced": "reproduced", "contradicted": "**contradicted**", "inconclusive": "inconclusive"}[claim.verdict]


def _sizing_text(claim: Claim) -> str:
    """For an inconclusive claim with a known paper effect: could this sample have detected it, and what would."""
    if claim.verdict != "inconclusive" or not claim.sizing:
        return ""
    notes = []
    for part, size in claim.sizing.items():
        label = f"{part}: " if part else ""
        detectable = size["detectable"]
        if size["decidable"]:
            notes.append(f"{label}paper's effect {size['paper_effect']:+.3g} exceeds the detectable {detectable:.3g}")
        elif size["units_needed"] is None:
            notes.append(f"{label}no spread measured ({size['units']} units)")
        else:
            notes.append(f"{label}paper's effect {size['paper_effect']:+.3g} is below the detectable {detectable:.3g}; "
                         f"about {size['units_needed']} units (now {size['units']}) would decide it")
    return "<br><sub>" + "; ".join(notes) + "</sub>"


def verdict_counts(claims: list[Claim]) -> dict[str, int]:
    """How many claims have each verdict (reproduced, contradicted, inconclusive)."""
    return {v: sum(c.verdict == v for c in claims) for v in VERDICTS}


def claims_table(claims: list[Claim]) -> str:
    """The claims as a Markdown table: ref, claim, paper, measured, verdict, note.

    Values are shortened to one readable line (:func:`semstruct.report.values.brief`); of
    ``measured`` the table shows the effect and its interval, and a mapping's full numbers
    sit in a collapsed ``<details>`` in the same cell.

    Parameters
    ----------
    claims : list[Claim]
        one chapter's ledger.

    Returns
    -------
    str
        the Markdown table.
    """
    lines = ["| ref | claim | paper | measured | verdict | note |", "|---|---|---|---|---|---|"]
    for c in claims:
        measured = _cell(effect_of(c.measured)) + (" " + _full(c.measured) if is_long(c.measured) else "")
        paper = _cell(c.paper) + (" " + _full(c.paper) if is_long(c.paper) and len(json.dumps(c.paper)) > 110 else "")
        cells = [_prose(c.ref), _prose(c.claim), paper, measured, _verdict(c) + _sizing_text(c), _prose(c.note)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def chapter_section(reports: Path, chapter: str) -> str:
    """One chapter's section of the report, whatever state its outputs are in."""
    spec = CHAPTERS[chapter]
    out = reports / chapter
    head = f"## {spec.title}\n\n"
    if (out / "FAILED.txt").is_file():
        first = (out / "FAILED.txt").read_text().splitlines()[0]
        return head + f"**Last run failed**: {first}\n\nSee [{chapter}.ipynb]({chapter}/{chapter}.ipynb).\n"
    if not (out / "run.json").is_file():
        return head + f"Not run yet: `dvc repro {chapter}`.\n"
    run = json.loads((out / "run.json").read_text())
    claims = read_claims(out / "claims.json")
    counts = verdict_counts(claims)
    n_tested = sum(c.reproduced is not None for c in claims)
    figures = sorted((out / "figures").glob("*.png")) if (out / "figures").is_dir() else []
    tables = sorted((out / "tables").glob("*.md")) if (out / "tables").is_dir() else []
    parts = [
        head,
        f"Profile `{run['profile']}`, {run['seconds']:.0f} s, finished {run['finished']}. "
        f"Claims reproduced: **{counts['reproduced']} / {len(claims)}** ({n_tested} tested); "
        f"verdicts: {counts['reproduced']} reproduced · {counts['contradicted']} contradicted · "
        f"{counts['inconclusive']} inconclusive.\n\n",
        claims_table(claims),
        "\n\n",
        f"Executed notebook: [page]({chapter}/{chapter}.html) · [{chapter}.ipynb]({chapter}/{chapter}.ipynb) · "
        f"metrics: [metrics.json]({chapter}/metrics.json) · [claims.json]({chapter}/claims.json) · "
        f"recording: [{chapter}.rrd]({chapter}/{chapter}.rrd), open it with "
        f"`RERUN_ANALYTICS=false .venv/bin/rerun reports/{chapter}/{chapter}.rrd`\n",
    ]
    if figures:
        thumbs = " ".join(
            f'<a href="{chapter}/figures/{p.name}"><img src="{chapter}/figures/{p.name}" alt="{p.stem}" title="{p.stem}" width="{THUMB_WIDTH}"></a>'
            for p in figures
        )
        parts.append("\nFigures: " + " · ".join(f"[{p.stem}]({chapter}/figures/{p.name})" for p in figures) + "\n\n" + thumbs + "\n")
    if tables:
        parts.append("\nTables: " + " · ".join(f"[{p.stem}]({chapter}/tables/{p.name})" for p in tables) + "\n")
    return "".join(parts)


def overview(reports: Path) -> str:
    """One row per chapter: profile, wall time against its budget, verdict counts; and the totals per profile.

    A chapter that has not run or whose last run failed shows that instead of numbers.
    """
    lines = ["| chapter | profile | seconds | budget (s) | within | reproduced | contradicted | inconclusive |",
             "|---|---|---:|---:|---|---:|---:|---:|"]
    totals: dict[str, list[float]] = {}
    sums = {v: 0 for v in VERDICTS}
    for chapter, spec in CHAPTERS.items():
        out = reports / chapter
        if (out / "FAILED.txt").is_file() or not (out / "run.json").is_file():
            state = "last run failed" if (out / "FAILED.txt").is_file() else "not run"
            lines.append(f"| {chapter} | {state} | | | | | | |")
            continue
        run = json.loads((out / "run.json").read_text())
        counts = verdict_counts(read_claims(out / "claims.json"))
        profile, seconds = run["profile"], float(run["seconds"])
        budget = spec.budget_seconds.get(profile)
        within = "" if budget is None else ("yes" if seconds <= budget else "**no**")
        totals.setdefault(profile, []).append(seconds)
        for v in VERDICTS:
            sums[v] += counts[v]
        lines.append(f"| {chapter} | {profile} | {seconds:.0f} | {'' if budget is None else f'{budget:.0f}'} | {within} | "
                     + " | ".join(str(counts[v]) for v in VERDICTS) + " |")
    lines.append("| **all** | | | | | " + " | ".join(f"**{sums[v]}**" for v in VERDICTS) + " |")
    notes = []
    for profile, values in totals.items():
        budget = PIPELINE_BUDGET_SECONDS.get(profile)
        limit = "" if budget is None else f" (budget {budget / 60:.0f} min: {'within' if sum(values) <= budget else '**over**'})"
        notes.append(f"{profile}: {len(values)} chapters in {sum(values) / 60:.1f} min{limit}")
    return "\n".join(lines) + ("\n\nTotal wall time, " + "; ".join(notes) + ".\n" if notes else "\n")


def render_readme(root: Path) -> str:
    """The text of ``reports/README.md`` for the repository at ``root``."""
    reports = root / "reports"
    sections = [chapter_section(reports, chapter) for chapter in CHAPTERS]
    intro = (
        "# Reports\n\n"
        "Generated by `dvc repro` (stage `report`); do not edit. Every number below is computed by the "
        "shipped code on the data the pipeline generates. Each claim's verdict is decided by code from the "
        "measured numbers by one significance rule (`semstruct.stats`): **reproduced** when the effect's 95 % "
        "interval (Student t over paired units, Agresti–Caffo for rates, or a bootstrap) lies beyond zero in the "
        "dissertation's direction, "
        "**contradicted** when beyond it the other way, **inconclusive** when it contains zero (then `measured` "
        "gives the smallest effect the sample could detect and, where the dissertation's own effect is known, "
        "the verdict says whether the sample could have detected it and how many units would). "
        "Claims that are not a statistical comparison "
        "are decided by the property itself (their note says so). A claim that did not reproduce is "
        "reported as such.\n\n"
    )
    return intro + "## Overview\n\n" + overview(reports) + "\n" + "\n".join(sections)


def write_readme(root: str | Path = ".") -> Path:
    """Write ``<root>/reports/README.md`` (whole or not at all) and return its path."""
    root = Path(root)
    path = root / "reports" / "README.md"
    text = render_readme(root)
    with atomic_outputs(path) as (partial,):
        partial.write_text(text)
    return path
