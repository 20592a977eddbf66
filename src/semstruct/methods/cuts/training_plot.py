"""Training curves of the Table 6.1 rows: validation loss of the cross-entropy models and the
SupCon losses (Eq. (6.1)) of the contrastive ones, per task."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from semstruct.methods.cuts.table import RowResult
from semstruct.methods.cuts.training import ContrastiveHistory

__all__ = ["plot_training_curves"]


def plot_training_curves(results: dict[str, RowResult], *, batch_size: int) -> Figure:
    """Top row: validation cross-entropy per epoch (start, end); bottom: SupCon train/val loss.

    The SupCon panels mark ``log(2·batch − 1)``, the loss of embeddings that do not
    separate the classes at all (every logit equal in Eq. (6.1)).
    """
    fig = Figure(figsize=(10, 6.5))
    axes = fig.subplots(2, 2, sharex=True)
    for j, task in enumerate(("start", "end")):
        for name, r in results.items():
            h = r.history[task]
            if isinstance(h, ContrastiveHistory):
                line = axes[1, j].plot(h.train_loss, label=f"{name} (train)")[0]
                axes[1, j].plot(h.val_loss, ls="--", color=line.get_color(), label=f"{name} (val)")
            else:
                axes[0, j].plot(h.val_loss, marker=".", label=name)
        axes[1, j].axhline(np.log(2 * batch_size - 1), color="grey", lw=0.8, ls=":", label="log(2B − 1): no separation")
        axes[0, j].set_title(f"{task} task: validation cross-entropy")
        axes[1, j].set_title(f"{task} task: SupCon loss, Eq. (6.1)")
        axes[1, j].set_xlabel("epoch")
    axes[0, 0].set_ylabel("loss")
    axes[1, 0].set_ylabel("loss")
    axes[0, 1].legend(fontsize=6, loc="upper right")
    axes[1, 1].legend(fontsize=6, loc="upper right")
    fig.tight_layout()
    return fig
