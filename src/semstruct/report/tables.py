"""Tables as ``reports/<chapter>/tables/<name>.csv`` and ``.md``, curves as ``plots/<name>.csv``."""

from __future__ import annotations

from pathlib import Path

import pandas as pd


def write_table(df: pd.DataFrame, output_dir: str | Path, name: str, *, floatfmt: str = ".3f") -> Path:
    """Write ``df`` as CSV (for machines) and Markdown (for the report); return the Markdown path."""
    folder = Path(output_dir) / "tables"
    folder.mkdir(parents=True, exist_ok=True)
    df.to_csv(folder / f"{name}.csv")
    md = folder / f"{name}.md"
    md.write_text(df.to_markdown(floatfmt=floatfmt) + "\n")
    return md


def write_plot_csv(df: pd.DataFrame, output_dir: str | Path, name: str) -> Path:
    """Write a curve or bar series for ``dvc plots`` as ``<output_dir>/plots/<name>.csv`` (no index)."""
    path = Path(output_dir) / "plots" / f"{name}.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(path, index=False)
    return path
