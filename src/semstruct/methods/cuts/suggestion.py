"""The "where to cut" tool of §6.6 (Fig. 6.9): cut suggestions for a user's video.

:func:`suggest_cuts` runs a trained start/end model pair
(:class:`semstruct.methods.cuts.scoring.CutModels`) over a whole video: it decodes the file,
brings it to the frame rate and frame size the models were trained at
(:func:`resample_for_models`), computes optical flow when the models use it, scores the
dense start and end curves and derives the editing aids of §6.6 from them: candidate
start and end points, regions where cutting should be avoided, the best candidate clip
and, on request, a rough selection snapped to the nearest candidates.

Timelines. The curves live on the *model timeline*: model frame ``i`` shows the user's
frame ``index[i]`` (nearest-frame resampling, :func:`resample_for_models`). Everything
reported is mapped back to the user's video: a point's ``frame`` is ``index[i]`` and its
``time_s`` is ``index[i] / fps`` with the user's ``fps``. A start point is the first frame
of a clip (cut before it), an end point the last frame of a clip (cut after it), as in
:mod:`semstruct.methods.cuts.scoring`. Clips (candidate, snapped selection) are reported as
the half-open time span ``[start_s, end_s)`` from the start of their first frame to the
end of their last frame.

The mask channel needs Mask R-CNN labels of every frame, which this tool does not
compute, so only models trained without it can be used.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from semstruct.data.formats.video import read_video
from semstruct.methods.cuts.clip_sampling import clip_length
from semstruct.methods.cuts.features import optical_flow
from semstruct.methods.cuts.scoring import (
    CutCurves,
    CutModels,
    avoid_regions,
    candidate_clip,
    cut_points,
    score_curves,
    snap_selection,
)

__all__ = ["CutSuggestion", "resample_for_models", "suggest_cuts"]

_READ_WIDTH_FACTOR = 4
"""Videos are decoded at most ``4 · models.size`` pixels wide, which bounds the memory an HD
video takes and keeps the short side at least ``models.size`` for aspect ratios up to 4:1."""


def _centre_square(frame: np.ndarray) -> np.ndarray:
    """The largest centred square ``(S, S, 3)`` of a frame ``(H, W, 3)``, ``S = min(H, W)``."""
    h, w = frame.shape[:2]
    side = min(h, w)
    top, left = (h - side) // 2, (w - side) // 2
    return frame[top : top + side, left : left + side]


def resample_for_models(frames: np.ndarray, fps: float, models: CutModels) -> tuple[np.ndarray, np.ndarray]:
    """Bring a decoded video to the models' frame rate and frame size.

    Model frame ``i`` is shown at time ``i / models.fps`` and takes the user's frame on
    screen at that time, ``floor(i · fps / models.fps)`` (frame rounding, as the clips of
    §6.4.1 are sampled), for every ``i`` with ``i / models.fps`` inside the video. Each
    frame is centre-cropped to a square (the models were trained on square frames, so
    the sides of a wide shot are dropped rather than squeezed) and resized to
    ``models.size × models.size`` with ``cv2.INTER_AREA``.

    Parameters
    ----------
    frames : np.ndarray
        ``(T, H, W, 3) uint8`` RGB frames of the user's video.
    fps : float
        their frame rate.
    models : CutModels
        the cut models, for ``fps`` and ``size``.

    Returns
    -------
    tuple[np.ndarray, np.ndarray]
        ``(frames_m (T_m, size, size, 3) uint8, index (T_m,) int64)`` with
        ``index[i]`` the user's frame shown at model frame ``i``.
    """
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or len(frames) == 0:
        raise ValueError(f"frames must be (T, H, W, 3) uint8 with T >= 1, got {frames.dtype} {frames.shape}")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    ratio = fps / models.fps
    # The small epsilon keeps exact products (e.g. 2 · 16 / 16) from flooring one frame low.
    n_out = math.ceil(len(frames) / ratio - 1e-9)
    index = np.minimum(np.floor(np.arange(n_out) * ratio + 1e-9).astype(np.int64), len(frames) - 1)
    used, inverse = np.unique(index, return_inverse=True)
    size = (models.size, models.size)
    small = np.stack([cv2.resize(_centre_square(frames[i]), size, interpolation=cv2.INTER_AREA) for i in used])
    return small[inverse.reshape(-1)], index


@dataclass(frozen=True)
class CutSuggestion:
    """What :func:`suggest_cuts` found in one video; :meth:`to_json` is the tool's output.

    Frame indices in ``start_points``, ``end_points``, ``avoid``, ``candidate`` and
    ``snapped`` are on the model timeline (model frames, see the module docstring);
    ``index`` maps them to the user's frames.

    Attributes
    ----------
    video : Path
        the video file.
    fps, n_frames
        the user's frame rate and number of frames.
    model : dict
        :attr:`CutModels.config` of the models used.
    settings : dict
        the thresholds and scoring stride used.
    curves : CutCurves
        the start and end curves ``(T_m,)`` at ``models.fps``.
    index : np.ndarray
        ``(T_m,) int64``, the user's frame shown at each model frame.
    start_points, end_points : np.ndarray
        ``(K,) int64`` model frames of the cut points.
    avoid : list[tuple[int, int]]
        model-frame ranges ``[start, end)`` where cutting should be disabled.
    candidate : tuple[int, int] or None
        the best clip ``(first, last)`` in model frames, or ``None``.
    requested : tuple[float, float] or None
        the rough selection ``(start_s, end_s)`` asked to be snapped, or ``None``.
    snapped : tuple[int, int] or None
        that selection snapped to the candidates, ``(first, last)``, or ``None``.
    wall_s : float
        wall time of the whole :func:`suggest_cuts` call.
    """

    video: Path
    fps: float
    n_frames: int
    model: dict
    settings: dict
    curves: CutCurves
    index: np.ndarray
    start_points: np.ndarray
    end_points: np.ndarray
    avoid: list[tuple[int, int]]
    candidate: tuple[int, int] | None
    requested: tuple[float, float] | None
    snapped: tuple[int, int] | None
    wall_s: float

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.fps

    @property
    def realtime_factor(self) -> float:
        """Video seconds processed per wall-clock second."""
        return self.duration_s / self.wall_s

    @property
    def time_s(self) -> np.ndarray:
        """``(T_m,)`` time of the user's frame shown at each model frame, ``index / fps``."""
        return self.index / self.fps

    def _boundary_s(self, model_frame: int) -> float:
        """Start time of a model frame; ``T_m`` (one past the end) is the end of the video."""
        return self.duration_s if model_frame >= len(self.index) else float(self.time_s[model_frame])

    def _points(self, frames: np.ndarray, curve: np.ndarray) -> list[dict]:
        return [
            {"frame": int(self.index[i]), "time_s": float(self.time_s[i]), "score": float(curve[i])} for i in frames
        ]

    def _clip(self, clip: tuple[int, int] | None) -> dict | None:
        if clip is None:
            return None
        first, last = (int(self.index[i]) for i in clip)
        return {"start_frame": first, "end_frame": last, "start_s": first / self.fps, "end_s": (last + 1) / self.fps}

    def to_json(self) -> dict:
        """The JSON-serialisable result (no NaN: undefined curve values are ``None``)."""
        snapped = self._clip(self.snapped)
        if snapped is not None:
            snapped["requested"] = list(self.requested)
        return {
            "video": str(self.video),
            "fps": self.fps,
            "n_frames": self.n_frames,
            "duration_s": self.duration_s,
            "model": self.model,
            "settings": self.settings,
            "curves": {
                "time_s": self.time_s.tolist(),
                "start": [None if np.isnan(v) else float(v) for v in self.curves.start],
                "end": [None if np.isnan(v) else float(v) for v in self.curves.end],
            },
            "start_points": self._points(self.start_points, self.curves.start),
            "end_points": self._points(self.end_points, self.curves.end),
            "avoid": [{"start_s": self._boundary_s(s), "end_s": self._boundary_s(e)} for s, e in self.avoid],
            "candidate": self._clip(self.candidate),
            "snapped": snapped,
            "realtime_factor": self.realtime_factor,
        }


def _check_models(models: CutModels) -> None:
    if "mask" in models.channels:
        raise ValueError(
            f"the cut models use the mask channel (channels {list(models.channels)}), but the cuts tool "
            "has no Mask R-CNN labels for a new video; use a model trained without the mask channel, "
            "e.g. channels ['rgb', 'flow']"
        )


def _check_length(path: Path, n_frames: int, fps: float, n_model_frames: int, models: CutModels) -> None:
    n_src = clip_length(models.fps, models.seconds)
    if n_model_frames < n_src:
        raise ValueError(
            f"{path} is {n_frames / fps:.2f} s long ({n_frames} frames at {fps:g} fps), shorter than one "
            f"{models.seconds:g}-second clip: the cut models need at least {n_src / models.fps:.2f} s "
            f"({n_src} frames at {models.fps:g} fps)"
        )


def _snap_frames(snap: tuple[float, float], duration_s: float, n_model_frames: int, model_fps: float) -> tuple[int, int]:
    """A selection ``(start_s, end_s)`` in seconds as model frames ``(first, last)``, clamped to the video."""
    start_s, end_s = (float(v) for v in snap)
    if not 0 <= start_s <= end_s:
        raise ValueError(f"snap selection must satisfy 0 <= start <= end seconds, got {start_s:g}, {end_s:g}")
    if start_s >= duration_s:
        raise ValueError(f"snap selection starts at {start_s:g} s, after the end of the {duration_s:.2f}-s video")
    first, last = (min(n_model_frames - 1, math.floor(v * model_fps + 1e-9)) for v in (start_s, end_s))
    return first, last


def suggest_cuts(
    video_path: str | Path,
    models: CutModels,
    *,
    threshold: float = 0.9,
    avoid_threshold: float = 0.1,
    min_gap_s: float = 1.0,
    snap: tuple[float, float] | None = None,
    progress: bool = True,
) -> CutSuggestion:
    """Cut suggestions for one video file (§6.6, Fig. 6.9).

    Decodes the video, resamples it with :func:`resample_for_models`, adds optical flow
    (``models.flow_method``) when the models use it, scores both curves once per output
    frame of the 8-fps clips (``stride = max(1, round(models.fps / 8))``) and derives:
    start and end points (:func:`cut_points` with ``threshold`` and ``min_gap_s``), avoid
    regions (:func:`avoid_regions` with ``avoid_threshold``), the best candidate clip
    (:func:`candidate_clip`, 2–15 s) and, when ``snap = (start_s, end_s)`` is given, that
    rough selection snapped to the candidates (:func:`snap_selection`).

    Raises
    ------
    FileNotFoundError
        the video file does not exist.
    ValueError
        the file cannot be decoded or has no frames, the video is shorter than
        one clip of ``models.seconds``, the models use the mask channel, or ``snap`` is
        not a selection inside the video; the message names the file or value.
    """
    began = time.perf_counter()
    _check_models(models)
    path = Path(video_path)
    frames, fps = read_video(path, max_width=_READ_WIDTH_FACTOR * models.size)
    frames_m, index = resample_for_models(frames, fps, models)
    n_frames = len(frames)
    del frames
    _check_length(path, n_frames, fps, len(frames_m), models)
    snap_frames = None if snap is None else _snap_frames(snap, n_frames / fps, len(frames_m), models.fps)

    flow = optical_flow(frames_m, method=models.flow_method) if "flow" in models.channels else None
    stride = max(1, round(models.fps / 8))
    curves = score_curves(models, frames_m, flow, stride=stride, progress=progress)
    starts = cut_points(curves.start, curves.fps, threshold=threshold, min_gap_s=min_gap_s)
    ends = cut_points(curves.end, curves.fps, threshold=threshold, min_gap_s=min_gap_s)
    return CutSuggestion(
        video=path,
        fps=fps,
        n_frames=n_frames,
        model=models.config,
        settings={"threshold": threshold, "avoid_threshold": avoid_threshold, "min_gap_s": min_gap_s, "stride": stride},
        curves=curves,
        index=index,
        start_points=starts,
        end_points=ends,
        avoid=avoid_regions(curves, threshold=avoid_threshold),
        candidate=candidate_clip(curves, starts, ends),
        requested=None if snap is None else (float(snap[0]), float(snap[1])),
        snapped=None if snap_frames is None else snap_selection(snap_frames, starts, ends),
        wall_s=time.perf_counter() - began,
    )
