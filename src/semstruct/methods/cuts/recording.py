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

from semstruct.methods.cuts.scoring import CutCurves

__all__ = ["log_cut_video"]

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
    for name, (at, curve) in markers.items():
        rec.log(f"{entity}/cuts/{name}", rr.SeriesPoints(colors=[_COLORS[name]], names=[f"{name} cut"], markers=["circle"], marker_sizes=[4.0]), static=True)
        values = np.ones(len(at)) if curve is None else curve[at]
        _series(rec, f"{entity}/cuts/{name}", at, values)
        for f in at:
            rec.set_time("frame", sequence=int(f))
            label = "shot cut detected" if name == "detected" else f"suggested {name} point"
            rec.log(f"{entity}/events", rr.TextLog(f"{label} at frame {int(f)}"))
