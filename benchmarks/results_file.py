"""Where benchmarks report: stdout and ``benchmarks/results/<name>.md`` (generated, not in git); and how they time."""

from pathlib import Path

from semstruct.core.resource_usage import median_seconds

__all__ = ["RESULTS", "median_seconds", "publish"]

RESULTS = Path(__file__).parent / "results"


def publish(text: str, name: str) -> Path:
    """Print ``text`` and write it to ``benchmarks/results/<name>.md``."""
    print(text)
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.md"
    path.write_text(text.rstrip("\n") + "\n")
    return path
