"""Fig. 6.6: mean and standard deviation of the predicted score against the clip's offset from the cut."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["plot_offset_scores"]


def plot_offset_scores(curves: dict[str, tuple[np.ndarray, np.ndarray]]) -> Figure:
    """One panel per task: ``curves[task] = (offsets (K,), scores (n_cuts, K))``, NaN ignored.

    The mean score is a line, ± one standard deviation a band, as in Fig. 6.6.
    """
    fig = Figure(figsize=(4.2 * len(curves), 3.2))
    for i, (task, (offsets, scores)) in enumerate(curves.items()):
        ax = fig.add_subplot(1, len(curves), i + 1)
        mean, std = np.nanmean(scores, axis=0), np.nanstd(scores, axis=0)
        color = "tab:orange" if task == "start" else "tab:red"
        ax.plot(offsets, mean, color=color, marker="o", ms=3, label="mean")
        ax.fill_between(offsets, mean - std, mean + std, color=color, alpha=0.2, label="± std")
        ax.set_xlabel("offset from the cut (frames at 8 fps)")
        ax.set_ylabel("predicted score")
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(f"{task.capitalize()} task ({len(scores)} cuts)")
        ax.legend(loc="upper center" if task == "start" else "upper left", fontsize=8)
    fig.tight_layout()
    return fig
