"""Predicted scores against the clip's offset from the cut (§6.5.2, Fig. 6.6).

"We compute the average scores of all test videos on 16 frames after a true starting
point. These 16 frames are all the temporally downsampled frames within the 2-second
clip." For the start task the clip window starts ``o`` output frames (of the 8-fps clip
timeline) after a cut, ``o = 0 … 15``; for the end task it ends ``o`` output frames before
it, ``o = −15 … 0``. Offset 0 is the positive clip; the model should score it highest.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from semstruct.methods.cuts.clip_sampling import clip_length
from semstruct.methods.cuts.dataset import CutVideo
from semstruct.methods.cuts.features import collate, make_clip, to_device
from semstruct.methods.cuts.training import CutModel

__all__ = ["offset_scores"]


@torch.no_grad()
def offset_scores(
    model: CutModel,
    videos: Sequence[CutVideo],
    task: str,
    *,
    n_offsets: int = 16,
    out_fps: float = 8.0,
    positive_class: int = 1,
    batch_size: int = 32,
) -> tuple[np.ndarray, np.ndarray]:
    """Scores of clips shifted away from every detected cut of ``videos`` (Fig. 6.6).

    Offsets are in output frames: ``0 … n_offsets − 1`` for "start" (window start =
    ``cut + round(o · fps / out_fps)``), ``−(n_offsets − 1) … 0`` for "end" (window end,
    exclusive, = ``cut + round(o · fps / out_fps)``). A shifted window must stay inside the
    cut's shot, otherwise its entry is NaN.

    Returns ``(offsets (n_offsets,) int64, scores (n_cuts, n_offsets) float64)``, the
    softmax probability of ``positive_class``.
    """
    if task not in ("start", "end"):
        raise ValueError(f"task must be 'start' or 'end', got {task!r}")
    offsets = np.arange(n_offsets) if task == "start" else np.arange(-(n_offsets - 1), 1)
    model.eval()
    rows: list[np.ndarray] = []
    for video in videos:
        n_src = clip_length(video.fps)
        bounds = np.concatenate([[0], video.cuts, [len(video.frames)]])
        for k in range(1, len(bounds) - 1):
            cut = int(bounds[k])
            shift = np.round(offsets * video.fps / out_fps).astype(np.int64)
            if task == "start":
                starts = cut + shift
                valid = starts + n_src <= bounds[k + 1]
            else:
                starts = cut + shift - n_src
                valid = starts >= bounds[k - 1]
            row = np.full(n_offsets, np.nan)
            idx = np.flatnonzero(valid)
            for i in range(0, len(idx), batch_size):
                chunk = idx[i : i + batch_size]
                clips = [make_clip(video.frames, video.flow, video.labels, int(starts[j]), video.fps, 0.0, channels=model.channels) for j in chunk]
                row[chunk] = torch.softmax(model(to_device(collate(clips), next(model.parameters()).device)), dim=1)[:, positive_class].cpu().numpy()
            rows.append(row)
    return offsets.astype(np.int64), np.array(rows).reshape(-1, n_offsets)
