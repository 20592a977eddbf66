"""Chapter 3 figures: reconstruction progress (Fig. 3.1), ablation curves (Figs. 3.6, 3.8), scene panels (Fig. 3.7)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from semstruct.viz.plane_recording import plane_palette

__all__ = ["segmentation_image", "plot_image_grid", "plot_sweep"]


def segmentation_image(classes: np.ndarray, n_classes: int) -> np.ndarray:
    """RGB ``(H, W, 3)`` uint8 of plane classes ``(H, W)`` (class ``c`` → palette colour ``c + 1``; −1 white)."""
    palette = plane_palette(n_classes)
    cls = np.asarray(classes)
    return np.where(cls[..., None] >= 0, palette[np.clip(cls + 1, 0, n_classes)], 255).astype(np.uint8)


def plot_image_grid(rows: list[tuple[str, list[tuple[str, np.ndarray]]]], *, cell: float = 2.6) -> plt.Figure:
    """Rows of titled images: ``[(row title, [(panel title, image), …]), …]`` (Fig. 3.1's progress layout)."""
    cols = max(len(panels) for _, panels in rows)
    fig, axes = plt.subplots(len(rows), cols, figsize=(cell * cols, 0.8 * cell * len(rows)), layout="constrained", squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for r, (row_title, panels) in enumerate(rows):
        for c, (title, image) in enumerate(panels):
            axes[r, c].imshow(image)
            axes[r, c].set_title(title, fontsize=8)
        axes[r, 0].text(-0.08, 0.5, row_title, transform=axes[r, 0].transAxes, rotation=90, va="center", ha="right", fontsize=9)
    return fig


def plot_sweep(table: pd.DataFrame, x: str, metrics: list[str], *, groups: str | None = None, logx: bool = False, title: str = "") -> plt.Figure:
    """One panel per metric of ``table[metric]`` against ``table[x]`` (one line per value of ``groups``)."""
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.3 * len(metrics), 2.8), layout="constrained", squeeze=False)
    parts = table.groupby(groups, sort=False) if groups else [(None, table)]
    for name, part in parts:
        part = part.sort_values(x)
        for ax, metric in zip(axes[0], metrics):
            ax.plot(part[x], part[metric], marker="o", label=name)
    for ax, metric in zip(axes[0], metrics):
        ax.set(xlabel=x, title=metric)
        if logx:
            ax.set_xscale("log", base=2)
    if groups:
        axes[0, 0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
