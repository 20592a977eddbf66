"""Dense cut-suitability curves and the editing aids of §6.6 (Fig. 6.9).

"We use the models to predict the cut suitability on every frame. The local maximums (or
values above a threshold) can be used as candidate cut points" (§6.6). A start model
scores the clip that *starts* at a frame, an end model the clip that *ends* there:

* ``start[t]`` = P(good start | the 2-second clip whose first frame is ``t``), defined for
  ``t ≤ T − n_src``;
* ``end[t]`` = P(good end | the 2-second clip whose last frame is ``t``), defined for
  ``t ≥ n_src − 1``; a shot ending at ``t`` is cut after frame ``t``.

Frames without a full window are NaN. :func:`cut_points` finds the peaks,
:func:`avoid_regions` the stretches where cutting should be disabled, :func:`snap_selection`
snaps a rough selection to the nearest candidates and :func:`candidate_clip` combines a
start and an end point into a clip. :func:`save_cut_models` / :func:`load_cut_models`
store a trained start/end pair with everything needed to run it on a new video.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.signal import find_peaks
from semstruct.core.progress import tqdm

from semstruct.core.checkpoint import CheckpointError, checkpoint_contents, load_checkpoint
from semstruct.methods.cuts.clip_sampling import clip_frame_indices, clip_length
from semstruct.methods.cuts.features import clip_tensor, collate, to_device
from semstruct.methods.cuts.training import CutModel

__all__ = [
    "CutModels",
    "CutCurves",
    "save_cut_models",
    "load_cut_models",
    "score_curves",
    "cut_points",
    "avoid_regions",
    "snap_selection",
    "candidate_clip",
]

_FORMAT = "semstruct.cut_models/1"
_CONFIG_KEYS = ("channels", "width", "size", "fps", "flow_method", "seconds", "n")


@dataclass
class CutModels:
    """A trained start/end model pair and the input they were trained on.

    Attributes
    ----------
    start, end : CutModel
        binary :class:`CutModel` s (logit 1 = good cut).
    channels : tuple[str, ...]
        input modalities, e.g. ``("rgb", "flow")``.
    width : float
        R3D width multiplier.
    size : int
        frame side in pixels the models were trained at (frames are square).
    fps : float
        source frame rate of the training videos; new videos are resampled to it.
    flow_method : str
        "farneback" or "dis".
    stem_pool : bool
        whether the R3D has the max-pool after its stem (:class:`~semstruct.nn.r3d.R3D18`);
        it has no weights, so the file must say it. Files written without it have none.
    rgb_input : str
        how the models read RGB, pixel values or differences
        (:data:`~semstruct.methods.cuts.features.RGB_INPUTS`). Files written without it read pixels.
    mask_input : str
        how the models read the projected labels, per frame or as differences
        (:data:`~semstruct.methods.cuts.features.MASK_INPUTS`). Files written without it read labels.
    seconds, n
        clip length and frames per clip (2 s, 16 frames in §6.4.1).
    """

    start: CutModel
    end: CutModel
    channels: tuple[str, ...]
    width: float
    size: int
    fps: float
    flow_method: str = "farneback"
    seconds: float = 2.0
    n: int = 16
    stem_pool: bool = False
    rgb_input: str = "pixels"
    mask_input: str = "labels"

    @property
    def config(self) -> dict:
        return {
            "channels": list(self.channels),
            "width": self.width,
            "size": self.size,
            "fps": self.fps,
            "flow_method": self.flow_method,
            "stem_pool": self.stem_pool,
            "rgb_input": self.rgb_input,
            "mask_input": self.mask_input,
            "seconds": self.seconds,
            "n": self.n,
        }


@dataclass(frozen=True)
class CutCurves:
    """Per-frame start and end scores of one video, ``(T,) float64`` each, NaN where undefined."""

    start: np.ndarray
    end: np.ndarray
    fps: float


def save_cut_models(path: str | Path, models: CutModels) -> Path:
    """Write both models' weights and their :attr:`CutModels.config` to one ``torch.save`` file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {"format": _FORMAT, "config": models.config, "start": models.start.state_dict(), "end": models.end.state_dict()},
        path,
    )
    return path


def load_cut_models(path: str | Path) -> CutModels:
    """Read a file written by :func:`save_cut_models`.

    Raises ``FileNotFoundError`` naming the file when it is missing and
    :class:`~semstruct.core.checkpoint.CheckpointError` (a ``ValueError``) when it is not a
    cut-model file or its weights do not fit the stored configuration.
    """
    what = "cut model"
    blob = load_checkpoint(path, what, fmt=_FORMAT, keys=("config", "start", "end"))
    missing = [f"config.{k}" for k in _CONFIG_KEYS if k not in blob["config"]]
    if missing:
        raise CheckpointError(f"{path} is not a {what}: it lacks {missing}")
    cfg = blob["config"]
    nets = []
    with checkpoint_contents(path, what):
        for task in ("start", "end"):
            net = CutModel(cfg["channels"], width=cfg["width"], stem_pool=bool(cfg.get("stem_pool", False)),
                           rgb_input=cfg.get("rgb_input", "pixels"), mask_input=cfg.get("mask_input", "labels"))
            state = dict(blob[task])
            # files from before RGB and label differences: pixels and labels need none of these
            for key in ("first_frame_mean", "first_frame_std", "mask_change_std"):
                state.setdefault(key, net.state_dict()[key])
            net.load_state_dict(state)
            nets.append(net.eval())
    return CutModels(
        start=nets[0],
        end=nets[1],
        channels=tuple(cfg["channels"]),
        width=float(cfg["width"]),
        size=int(cfg["size"]),
        fps=float(cfg["fps"]),
        flow_method=cfg["flow_method"],
        seconds=float(cfg["seconds"]),
        n=int(cfg["n"]),
        stem_pool=bool(cfg.get("stem_pool", False)),
        rgb_input=cfg.get("rgb_input", "pixels"),
        mask_input=cfg.get("mask_input", "labels"),
    )


@torch.no_grad()
def _window_scores(
    model: CutModel,
    frames: np.ndarray,
    flow: np.ndarray | None,
    labels: np.ndarray | None,
    starts: np.ndarray,
    models: CutModels,
    batch_size: int,
    bar: tqdm,
) -> np.ndarray:
    """P(positive) ``(len(starts),)`` for the clip windows starting at ``starts``."""
    model.eval()
    out = np.empty(len(starts))
    for i in range(0, len(starts), batch_size):
        chunk = starts[i : i + batch_size]
        clips = [
            clip_tensor(
                frames,
                flow,
                labels,
                clip_frame_indices(int(s), models.fps, seconds=models.seconds, n=models.n, out_fps=models.n / models.seconds),
                channels=models.channels,
            )
            for s in chunk
        ]
        out[i : i + len(chunk)] = torch.softmax(model(to_device(collate(clips), next(model.parameters()).device)), dim=1)[:, 1].cpu().numpy()
        bar.update(len(chunk))
    return out


def score_curves(
    models: CutModels,
    frames: np.ndarray,
    flow: np.ndarray | None,
    labels: np.ndarray | None = None,
    *,
    stride: int = 1,
    batch_size: int = 32,
    progress: bool = True,
) -> CutCurves:
    """Start and end curves of a video already at ``models.fps`` and ``models.size`` (§6.6).

    Parameters
    ----------
    frames : np.ndarray
        ``(T, H, W, 3) uint8``.
    flow : np.ndarray or None
        ``(T, H, W, 2)`` when the models use flow.
    labels : np.ndarray, optional
        ``(T, H, W)`` 81-class labels when the models use the mask channel.
    stride : int, optional
        score every ``stride``-th window and interpolate linearly between them
        (``stride = fps / 8`` scores once per output frame of the 8-fps clips).
    batch_size : int, optional
        clips per forward pass.

    Returns
    -------
    CutCurves
        :class:`CutCurves`, NaN where a frame has no full window (see the module docstring).
    """
    if stride < 1:
        raise ValueError(f"stride must be at least 1, got {stride}")
    n_frames = len(frames)
    n_src = clip_length(models.fps, models.seconds)
    if n_frames < n_src:
        raise ValueError(f"video has {n_frames} frames, fewer than one {models.seconds:g}-second clip ({n_src} frames)")
    last = n_frames - n_src
    starts = np.unique(np.append(np.arange(0, last + 1, stride), last))
    curves = {}
    with tqdm(total=2 * len(starts), desc="cut scores", unit="clip", disable=not progress, leave=False) as bar:
        for task, model in (("start", models.start), ("end", models.end)):
            scores = _window_scores(model, frames, flow, labels, starts, models, batch_size, bar)
            # A window starting at s starts at frame s and ends at frame s + n_src - 1.
            at = starts if task == "start" else starts + n_src - 1
            curve = np.full(n_frames, np.nan)
            span = np.arange(at[0], at[-1] + 1)
            curve[span] = np.interp(span, at, scores)
            curves[task] = curve
    return CutCurves(start=curves["start"], end=curves["end"], fps=models.fps)


def cut_points(curve: np.ndarray, fps: float, *, threshold: float = 0.9, min_gap_s: float = 1.0) -> np.ndarray:
    """Local maxima of a score curve above ``threshold``, at least ``min_gap_s`` apart (§6.6).

    Uses :func:`scipy.signal.find_peaks` (``height=threshold``, ``distance`` in frames;
    among peaks closer than the gap the higher one is kept). NaN counts as no score.
    Returns frame indices ``(K,) int64``, ascending.
    """
    if min_gap_s < 0:
        raise ValueError(f"min_gap_s must be non-negative, got {min_gap_s}")
    values = np.nan_to_num(np.asarray(curve, np.float64), nan=-np.inf)
    # find_peaks does not see a maximum on the first or last frame; pad so it does.
    padded = np.concatenate([[-np.inf], values, [-np.inf]])
    peaks, _ = find_peaks(padded, height=threshold, distance=max(1, round(min_gap_s * fps)))
    return (peaks - 1).astype(np.int64)


def avoid_regions(
    curves: CutCurves, *, threshold: float = 0.1, min_length_s: float = 0.5
) -> list[tuple[int, int]]:
    """Frame ranges ``[start, end)`` where cutting should be disabled (§6.6 "Avoid bad cuts").

    A cut before frame ``t`` ends a shot at ``t − 1`` and starts one at ``t``; it is a bad
    place when both ``end[t − 1]`` and ``start[t]`` are below ``threshold`` (where only one
    is defined, that one decides; frame 0 has only a start). Runs of such frames shorter
    than ``min_length_s`` are dropped.
    """
    end_before = np.concatenate([[np.nan], curves.end[:-1]])
    best = np.fmax(curves.start, end_before)
    bad = np.nan_to_num(best, nan=np.inf) < threshold
    edges = np.flatnonzero(np.diff(np.concatenate([[0], bad.astype(np.int8), [0]])))
    min_len = max(1, round(min_length_s * curves.fps))
    return [(int(s), int(e)) for s, e in zip(edges[::2], edges[1::2]) if e - s >= min_len]


def snap_selection(
    selection: tuple[int, int], start_points: Sequence[int], end_points: Sequence[int]
) -> tuple[int, int]:
    """Snap a rough selection ``(first frame, last frame)`` to the nearest candidates (§6.6).

    The first frame moves to the nearest start point and the last frame to the nearest end
    point after the snapped start. A start without candidates stays where it was; so does
    an end without candidates after the snapped start, except that it never falls before
    the start (a start snapped past the requested end gives a one-frame selection).
    """
    first, last = (int(v) for v in selection)
    if last < first:
        raise ValueError(f"selection end {last} is before its start {first}")
    starts = np.asarray(start_points, np.int64)
    if len(starts):
        first = int(starts[np.argmin(np.abs(starts - first))])
    ends = np.asarray(end_points, np.int64)
    ends = ends[ends > first]
    if len(ends):
        last = int(ends[np.argmin(np.abs(ends - last))])
    return first, max(first, last)


def candidate_clip(
    curves: CutCurves,
    start_points: Sequence[int],
    end_points: Sequence[int],
    *,
    min_length_s: float = 2.0,
    max_length_s: float = 15.0,
) -> tuple[int, int] | None:
    """The best clip ``(first frame, last frame)`` combining a start and an end point (Fig. 6.9).

    Among pairs with a length between ``min_length_s`` and ``max_length_s`` (the range of
    the "Clip" task of §6.5.3) it maximises ``start[s] · end[e]``; ``None`` if no pair fits.
    """
    best, best_score = None, -np.inf
    for s in start_points:
        for e in end_points:
            length = (e - s + 1) / curves.fps
            if min_length_s <= length <= max_length_s:
                score = curves.start[s] * curves.end[e]
                if score > best_score:
                    best, best_score = (int(s), int(e)), score
    return best
