"""Cut-suitability curves in the style of Fig. 6.9 (§6.6).

:func:`plot_cut_curves` draws the start curve (orange) and the end curve (red) of a video
against time, the candidate start and end points as markers on them, the regions where
cutting should be avoided shaded grey, a candidate clip as a thick blue segment near the
top and, optionally, detected shot cuts as dashed vertical lines. It takes plain arrays so
the chapter notebook and the ``semstruct cuts`` tool share it; :func:`plot_suggestion`
feeds it a :class:`semstruct.methods.cuts.suggestion.CutSuggestion`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from semstruct.methods.cuts.suggestion import CutSuggestion

__all__ = ["plot_cut_curves", "plot_suggestion"]

START_COLOUR, END_COLOUR, CLIP_COLOUR = "tab:orange", "tab:red", "tab:blue"


def _markers(ax, time_s: np.ndarray, curve: np.ndarray, points_s: Sequence[float], colour: str, marker: str, label: str) -> None:
    """Markers at ``points_s`` on a curve, at the curve's value there (linear interpolation)."""
    points = np.asarray(points_s, np.float64)
    if len(points):
        ax.plot(points, np.interp(points, time_s, np.nan_to_num(curve)), marker, color=colour, ms=7, label=label)


def plot_cut_curves(
    time_s: np.ndarray,
    start: np.ndarray,
    end: np.ndarray,
    *,
    start_points_s: Sequence[float] = (),
    end_points_s: Sequence[float] = (),
    avoid: Sequence[tuple[float, float]] = (),
    candidate: tuple[float, float] | None = None,
    cuts_s: Sequence[float] = (),
    title: str = "",
) -> Figure:
    """The start and end curves of one video with its editing aids (Fig. 6.9).

    Parameters
    ----------
    time_s : np.ndarray
        ``(T,)`` ascending times of the curve samples in seconds.
    start, end : np.ndarray
        ``(T,)`` start and end scores in [0, 1], NaN where undefined (gaps).
    start_points_s, end_points_s : Sequence[float], optional
        times of the candidate start / end points.
    avoid : Sequence[tuple[float, float]], optional
        ``(start_s, end_s)`` spans where cutting should be avoided (shaded grey).
    candidate : tuple[float, float], optional
        a candidate clip ``(start_s, end_s)`` (blue segment near the top).
    cuts_s : Sequence[float], optional
        times of detected shot cuts (dashed vertical lines).
    title : str, optional
        axes title.

    Returns
    -------
    Figure
        A matplotlib :class:`~matplotlib.figure.Figure` (not attached to pyplot).
    """
    time_s = np.asarray(time_s, np.float64)
    start, end = np.asarray(start, np.float64), np.asarray(end, np.float64)
    if not time_s.shape == start.shape == end.shape or time_s.ndim != 1:
        raise ValueError(f"time_s, start and end must be 1-D of one length, got {time_s.shape}, {start.shape}, {end.shape}")
    fig = Figure(figsize=(10, 3.2))
    ax = fig.add_subplot()
    for i, (s, e) in enumerate(avoid):
        ax.axvspan(s, e, color="0.8", zorder=0, label="avoid" if i == 0 else None)
    for i, c in enumerate(cuts_s):
        ax.axvline(c, color="0.3", ls="--", lw=1, label="shot cut" if i == 0 else None)
    ax.plot(time_s, start, color=START_COLOUR, label="start")
    ax.plot(time_s, end, color=END_COLOUR, label="end")
    _markers(ax, time_s, start, start_points_s, START_COLOUR, "v", "start point")
    _markers(ax, time_s, end, end_points_s, END_COLOUR, "^", "end point")
    if candidate is not None:
        ax.plot(candidate, [1.05, 1.05], color=CLIP_COLOUR, lw=5, solid_capstyle="butt", label="candidate clip")
    ax.set(xlabel="time (s)", ylabel="cut suitability", ylim=(-0.02, 1.12), title=title)
    if len(time_s):
        ax.set_xlim(time_s[0], time_s[-1])
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")
    fig.tight_layout()
    return fig


def plot_suggestion(suggestion: CutSuggestion, *, cuts_s: Sequence[float] = (), title: str | None = None) -> Figure:
    """:func:`plot_cut_curves` of a :class:`CutSuggestion` (title: the video's file name)."""
    result = suggestion.to_json()
    candidate = result["candidate"]
    return plot_cut_curves(
        suggestion.time_s,
        suggestion.curves.start,
        suggestion.curves.end,
        start_points_s=[p["time_s"] for p in result["start_points"]],
        end_points_s=[p["time_s"] for p in result["end_points"]],
        avoid=[(a["start_s"], a["end_s"]) for a in result["avoid"]],
        candidate=None if candidate is None else (candidate["start_s"], candidate["end_s"]),
        cuts_s=cuts_s,
        title=suggestion.video.name if title is None else title,
    )
