"""Where benchmarks report: stdout and ``benchmarks/results/<name>.md`` (generated, not in git); and how they time."""

import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).parent / "results"


def publish(text: str, name: str) -> Path:
    """Print ``text`` and write it to ``benchmarks/results/<name>.md``."""
    print(text)
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.md"
    path.write_text(text.rstrip("\n") + "\n")
    return path


def median_seconds(fn, repeats: int = 5) -> float:
    """Median wall time of ``repeats`` calls of ``fn()`` after one untimed warm-up call."""
    fn()
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        fn()
        times.append(time.perf_counter() - tic)
    return float(np.median(times))
