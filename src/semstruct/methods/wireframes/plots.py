"""Matplotlib drawings of wireframes over their ground truth (Figs. 7.6 and 7.8)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from semstruct.types.wireframe import Wireframe

GT_COLOR = "0.75"
PRED_COLOR = "tab:blue"


def draw_wireframe(ax, wf: Wireframe, *, gt: Wireframe | None = None, color: str = PRED_COLOR, title: str = "") -> None:
    """Draw ``wf`` (and, underneath in grey, ``gt``) on a 3D axis with equal aspect."""
    shown = [w for w in (gt, wf) if w is not None and w.n_vertices]
    if gt is not None and gt.n_edges:
        ax.add_collection3d(Line3DCollection(gt.segments(), colors=GT_COLOR, linewidths=3.0))
    if wf.n_edges:
        ax.add_collection3d(Line3DCollection(wf.segments(), colors=color, linewidths=1.2))
    if wf.n_vertices:
        ax.scatter(*wf.vertices.T, s=6, color=color, depthshade=False)
    points = np.concatenate([w.vertices for w in shown]) if shown else np.zeros((1, 3))
    low, high = points.min(0), points.max(0)
    margin = 0.05 * max(float((high - low).max()), 1e-3)
    low, high = low - margin, high + margin
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_zlim(low[2], high[2])
    # equal scale on every axis, the box fitted to the data (houses are wider than tall)
    ax.set_box_aspect(tuple(high - low), zoom=1.2)
    ax.view_init(elev=35, azim=-60)
    ax.set_axis_off()
    ax.set_title(title, fontsize=9)


def wireframe_row(wireframes: dict[str, Wireframe], gt: Wireframe, *, size: float = 2.6) -> Figure:
    """One 3D panel per wireframe, each over the ground truth; the first panel may be the GT itself."""
    fig = plt.figure(figsize=(size * len(wireframes), size))
    for k, (name, wf) in enumerate(wireframes.items()):
        ax = fig.add_subplot(1, len(wireframes), k + 1, projection="3d")
        draw_wireframe(ax, wf, gt=None if wf is gt else gt, title=name)
    return fig


def metric_table_figure(
    wireframes: dict[str, Wireframe], gt: Wireframe, values: pd.DataFrame, breaks: pd.DataFrame, *, size: float = 2.6
) -> Figure:
    """Fig. 7.6: drawings on top, the metric × wireframe table below with order-breaking cells in red.

    Parameters
    ----------
    wireframes : dict[str, Wireframe]
        column name → wireframe, in the intended order (GT first).
    values : pd.DataFrame
        rows = metrics, columns = the keys of ``wireframes``.
    breaks : pd.DataFrame
        same shape, True where a value puts its wireframe out of the intended order.
    """
    n = len(wireframes)
    table_height = 0.28 * (len(values) + 1)
    fig = plt.figure(figsize=(size * n, size + table_height))
    grid = fig.add_gridspec(2, n, height_ratios=[size, table_height], hspace=0.0, wspace=0.0)
    for k, (name, wf) in enumerate(wireframes.items()):
        ax = fig.add_subplot(grid[0, k], projection="3d")
        draw_wireframe(ax, wf, gt=None if wf is gt else gt, title=name)
    ax = fig.add_subplot(grid[1, :])
    ax.set_axis_off()
    text = [[f"{v:.2f}" for v in row] for row in values.to_numpy()]
    table = ax.table(cellText=text, rowLabels=list(values.index), colLabels=list(values.columns), loc="center", cellLoc="center")
    table.auto_set_font_size(False)
    table.set_fontsize(8)
    for (r, c), cell in table.get_celld().items():
        if r >= 1 and c >= 0 and bool(breaks.iat[r - 1, c]):
            cell.get_text().set_color("red")
            cell.get_text().set_fontweight("bold")
    return fig
