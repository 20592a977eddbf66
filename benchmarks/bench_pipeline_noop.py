"""Wall time of a no-op ``dvc repro`` (every stage up to date) against the 2 s budget.

Run ``python benchmarks/bench_pipeline_noop.py [REPO]``. When ``REPO`` (default: this
repository) is up to date (``dvc status`` clean) it is timed as it is; otherwise a scratch
copy is reproduced in the smoke profile first (several minutes). A no-op repro only hashes
the stages' dependencies and compares them with ``dvc.lock``. The median of five runs goes
to stdout and ``benchmarks/results/pipeline_noop.md``; exit code 1 when it exceeds the
budget or when a timed run ran a stage.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml
from bench_chapters import scratch_copy
from results_file import publish

BUDGET_S = 2.0
ROOT = Path(__file__).resolve().parents[1]
DVC = Path(sys.executable).parent / "dvc"


def reproduced_smoke_copy(dst: Path) -> Path:
    repo = scratch_copy(dst)
    subprocess.run(["git", "init", "-q"], cwd=repo, check=True)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["profile"] = "smoke"
    (repo / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    subprocess.run([DVC, "repro", "-q"], cwd=repo, check=True)
    return repo


def timed_noops(repo: Path) -> list[float] | None:
    times = []
    for _ in range(5):
        start = time.perf_counter()
        run = subprocess.run([DVC, "repro"], cwd=repo, capture_output=True, text=True, check=True)
        times.append(time.perf_counter() - start)
        if "Running stage" in run.stdout:
            print("dvc repro ran a stage: not a no-op", file=sys.stderr)
            return None
    return times


def _stale(repo: Path) -> bool:
    status = subprocess.run([DVC, "status", "--json"], cwd=repo, capture_output=True, text=True)
    return status.returncode != 0 or status.stdout.strip() not in ("", "{}")


def main(repo: Path) -> int:
    if not _stale(repo):
        times = timed_noops(repo)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            times = timed_noops(reproduced_smoke_copy(Path(tmp)))
    if times is None:
        return 1
    median = statistics.median(times)
    ok = median <= BUDGET_S
    text = (
        "# No-op `dvc repro`\n\n| runs | median s | min s | budget s | ok |\n|---:|---:|---:|---:|---|\n"
        f"| {len(times)} | {median:.2f} | {min(times):.2f} | {BUDGET_S:.0f} | {'yes' if ok else 'NO'} |\n"
    )
    publish(text, "pipeline_noop")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT))
