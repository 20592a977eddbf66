"""Table 6.1 as a figure: each row's train and test accuracy per task, between chance and the ceiling of this data."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

__all__ = ["plot_table_6_1"]


def plot_table_6_1(
    table: pd.DataFrame, references: Mapping[str, Mapping[str, float]], per_seed: pd.DataFrame | None = None
) -> Figure:
    """One panel per task: a bar per row for its test accuracy, a dot for its train accuracy.

    ``table`` has one row per Table 6.1 row and columns ``"<task> train"``, ``"<task> test"``
    (start, end). ``references`` maps a reference's name to its ``{"<task> test": accuracy}``
    values (the motion-statistics regression, the hidden-suitability ceiling), drawn as
    vertical lines beside chance (0.5). ``per_seed`` (index ``(seed, row)``, the same
    columns), when it holds more than one seed, adds each training's test accuracy as a tick
    on its row's bar (``table`` is then their mean).
    """
    tasks = ("start", "end")
    for task in tasks:
        for split in ("train", "test"):
            if f"{task} {split}" not in table.columns:
                raise KeyError(f"table has no column {task + ' ' + split!r}")
    height = 0.35 * len(table) + 2.0
    fig = Figure(figsize=(11, height))
    axes = fig.subplots(1, 2, sharey=True)
    y = np.arange(len(table))[::-1]
    styles = ("--", "-.", ":")
    for ax, task in zip(axes, tasks):
        ax.barh(y, table[f"{task} test"], color="tab:blue", alpha=0.7, label="test")
        ax.plot(table[f"{task} train"], y, "o", color="tab:orange", ms=5, label="train")
        seeds = [] if per_seed is None else sorted(set(per_seed.index.get_level_values(0)))
        for k, s in enumerate(seeds if len(seeds) > 1 else []):
            ax.plot(per_seed.xs(s, level=0)[f"{task} test"].reindex(table.index), y, "|", color="black", ms=9, mew=1.2,
                    label="test, each seed" if k == 0 else None)
        ax.axvline(0.5, color="black", lw=0.8, label="chance")
        for (name, values), ls in zip(references.items(), styles):
            if f"{task} test" in values:
                ax.axvline(values[f"{task} test"], color="grey", ls=ls, lw=1.2, label=f"{name} (test)")
        ax.set(xlim=(0.3, 1.0), title=f"{task} task", xlabel="accuracy")
    axes[0].set_yticks(y, table.index, fontsize=8)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.tight_layout(rect=(0, 0.45 / height, 1, 1))  # room for the legend below the panels
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    return fig
