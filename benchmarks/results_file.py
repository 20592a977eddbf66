"""Where benchmarks report: stdout and ``benchmarks/results/<name>.md`` (generated, not in git); how they time; their threads."""

import os
from pathlib import Path

from semstruct.core.resource_usage import median_seconds

__all__ = ["RESULTS", "follow_thread_policy", "median_seconds", "publish"]

RESULTS = Path(__file__).parent / "results"


def publish(text: str, name: str) -> Path:
    """Print ``text`` and write it to ``benchmarks/results/<name>.md``."""
    print(text)
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.md"
    path.write_text(text.rstrip("\n") + "\n")
    return path


def follow_thread_policy(threads: int | str = "auto") -> int:
    """Count this benchmark as a semstruct job and install its thread setting (:mod:`semstruct.core.threads`).

    A benchmark that computes in its own process calls it first: ``auto`` shares the cores
    with the other semstruct jobs running (a ``dvc repro`` beside ``make bench``), a fixed
    count keeps a benchmark's own choice (several time at 1 thread, to compare with peers
    that use one), 0 leaves torch's threads to the benchmark. ``SEMSTRUCT_THREADS``, or else a set
    ``OMP_NUM_THREADS``, overrides ``auto``. Benchmarks that start jobs (chapter runs, other benchmarks) do not call it, so
    they are not counted twice.

    Returns
    -------
    int
        torch's intra-op thread count afterwards.
    """
    from semstruct.core.threads import AUTO, entry_setting, install

    if threads == AUTO:
        threads = entry_setting(os.environ.get("SEMSTRUCT_THREADS") or AUTO)
    return install(threads, register=True).apply()
