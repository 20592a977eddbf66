"""Wall time of every chapter notebook in the smoke and default profiles, against its budget.

Run ``python benchmarks/bench_chapters.py [chapter ...]``. Each chapter runs through
``semstruct run`` in a scratch copy of the repository (so ``reports/`` is left alone);
the table goes to stdout and ``benchmarks/results/chapters.md``. Exit code 1 when a
chapter exceeds a budget of ``semstruct.chapters.CHAPTERS``.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from semstruct.chapters import CHAPTERS
from semstruct.run import run_chapter
from results_file import publish

ROOT = Path(__file__).resolve().parents[1]


def scratch_copy(dst: Path) -> Path:
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True, text=True).stdout
    for rel in filter(None, files.split("\0")):
        if (ROOT / rel).is_file():
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, dst / rel)
    return dst


def main(chapters: list[str]) -> int:
    rows = ["| chapter | profile | seconds | budget | ok |", "|---|---|---:|---:|---|"]
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        repo = scratch_copy(Path(tmp))
        for chapter in chapters:
            for profile, budget in CHAPTERS[chapter].budget_seconds.items():
                start = time.perf_counter()
                run_chapter(chapter, root=repo, profile=profile, progress=False)
                seconds = time.perf_counter() - start
                ok &= seconds <= budget
                rows.append(f"| {chapter} | {profile} | {seconds:.1f} | {budget:.0f} | {'yes' if seconds <= budget else 'NO'} |")
                print(rows[-1], flush=True)
    text = "# Chapter run times (2-core CPU budgets)\n\n" + "\n".join(rows) + "\n"
    publish(text, "chapters")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or list(CHAPTERS)))
