"""Rerun logging of a video with its cut-suitability curves (Chapter 6, Fig. 6.9).

Layout under ``<entity>``: ``video`` (one image per frame on the ``frame`` timeline),
``scores/start`` and ``scores/end`` (Scalars on the same timeline), ``cuts/detected``
(shot cuts found by PySceneDetect), ``cuts/start`` and ``cuts/end`` (suggested cut points,
drawn as markers at their score), and ``events`` (a text log naming each marker).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from semstruct.methods.cuts.scoring import CutCurves

__all__ = ["log_cut_video", "video_layout"]

_COLORS = {"start": (255, 140, 0), "end": (220, 30, 30), "detected": (90, 90, 90)}


def _series(rec: rr.RecordingStream, entity: str, frames: np.ndarray, values: np.ndarray) -> None:
    keep = np.isfinite(values)
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn("frame", sequence=np.asarray(frames, np.int64)[keep])],
        columns=rr.Scalars.columns(scalars=np.asarray(values, np.float64)[keep]),
    )


def log_cut_video(
    rec: rr.RecordingStream,
    entity: str,
    frames: np.ndarray,
    curves: CutCurves,
    *,
    detected_cuts: Sequence[int] = (),
    start_points: Sequence[int] = (),
    end_points: Sequence[int] = (),
) -> None:
    """Log ``frames (T, H, W, 3) uint8`` with the curves and cut markers on the ``frame`` timeline."""
    t = np.arange(len(frames))
    for i, frame in enumerate(frames):
        rec.set_time("frame", sequence=i)
        rec.log(f"{entity}/video", rr.Image(frame))
    for task in ("start", "end"):
        rec.log(f"{entity}/scores/{task}", rr.SeriesLines(colors=[_COLORS[task]], names=[f"{task} score"]), static=True)
        _series(rec, f"{entity}/scores/{task}", t, getattr(curves, task))
    markers = {
        "detected": (np.asarray(detected_cuts, np.int64), None),
        "start": (np.asarray(start_points, np.int64), curves.start),
        "end": (np.asarray(end_points, np.int64), curves.end),
    }
    rec.set_time("frame", sequence=0)
    counts = ", ".join(f"{len(at)} {name} cut{'s' if len(at) != 1 else ''}" for name, (at, _) in markers.items())
    rec.log(f"{entity}/events", rr.TextLog(f"{len(frames)} frames: {counts}"))
    for name, (at, curve) in markers.items():
        rec.log(f"{entity}/cuts/{name}", rr.SeriesPoints(colors=[_COLORS[name]], names=[f"{name} cut"], markers=["circle"], marker_sizes=[4.0]), static=True)
        values = np.ones(len(at)) if curve is None else curve[at]
        _series(rec, f"{entity}/cuts/{name}", at, values)
        for f in at:
            rec.set_time("frame", sequence=int(f))
            label = "shot cut detected" if name == "detected" else f"suggested {name} point"
            rec.log(f"{entity}/events", rr.TextLog(f"{label} at frame {int(f)}"))


def video_layout(videos: Sequence[str]) -> rrb.Tabs:
    """Tabs per video logged by :func:`log_cut_video`: the frame, its start/end curves with the cuts below, the markers' log.

    Parameters
    ----------
    videos : Sequence[str]
        the ``entity`` of each call of :func:`log_cut_video`.

    Returns
    -------
    rerun.blueprint.Tabs
        for :func:`semstruct.viz.blueprint.send_layout` on the ``frame`` timeline.
    """
    return rrb.Tabs(
        *(
            rrb.Vertical(
                rrb.Spatial2DView(name="video", origin=f"{video}/video"),
                rrb.TimeSeriesView(
                    name="start (orange) and end (red) scores; suggested cuts as dots, shot cuts grey",
                    origin=video,
                    contents=["$origin/scores/**", "$origin/cuts/**"],
                ),
                rrb.TextLogView(name="cuts", origin=f"{video}/events"),
                row_shares=[3, 2, 1],
                name=video.rsplit("/", 1)[-1],
            )
            for video in videos
        )
    )
