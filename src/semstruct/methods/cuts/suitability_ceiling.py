"""The accuracy a cut classifier could reach on this data: the hidden suitability at each clip's boundary.

The simulated editor picks every cut frame with probability rising with the raw footage's
ground-truth suitability there (:func:`semstruct.data.synth.editor.boundary_probabilities`),
and the negatives of §6.4.1 are drawn without looking at it. A clip's label therefore
depends on its content only through the suitability of its boundary frame, the first frame
for the start task and the last for the end task (Fig. 6.1), and the editor's probability
of a cut there grows with it; so a threshold on that one number is nearly the best any
classifier of the clip can do (the editor also normalises over each take, and negatives keep
away from cuts: second-order effects). :func:`suitability_ceiling` fits that
threshold on the fit clips and scores it on the splits of Table 6.1. It is not a row of the
dissertation and no model can see the value: it says how far above chance (0.5) the rows
could go, and that a train accuracy far above it is memorised label noise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from semstruct.methods.cuts.clip_sampling import clip_length
from semstruct.methods.cuts.motion_reference import is_positive

__all__ = ["boundary_suitability", "best_threshold", "suitability_ceiling"]


def boundary_suitability(
    clips: Sequence[Mapping], suitability: Mapping[str, np.ndarray], task: str, fps: float, *, seconds: float = 2.0
) -> np.ndarray:
    """Ground-truth suitability ``(N,)`` of each clip's boundary frame.

    ``clips`` carry ``"video"`` (a key of ``suitability``) and ``"start"`` (the first frame
    of the window, in that video's frames). The boundary is the window's first frame for
    the start task and its last, ``start + round(seconds · fps) - 1``, for the end task.
    """
    if task not in ("start", "end"):
        raise ValueError(f"task must be 'start' or 'end', got {task!r}")
    last = 0 if task == "start" else clip_length(fps, seconds) - 1
    out = np.empty(len(clips))
    for i, clip in enumerate(clips):
        video = clip["video"]
        if video not in suitability:
            raise KeyError(f"clip {i} comes from video {video!r}, which has no ground-truth suitability")
        frame = int(clip["start"]) + last
        if not 0 <= frame < len(suitability[video]):
            raise ValueError(f"clip {i}: boundary frame {frame} lies outside video {video!r} ({len(suitability[video])} frames)")
        out[i] = suitability[video][frame]
    return out


def best_threshold(values: np.ndarray, positive: np.ndarray) -> tuple[float, float]:
    """The threshold ``t`` maximising the accuracy of ``values >= t`` for labels ``positive`` ``(N,)``.

    Candidates are the distinct values and the next float above the largest (everything
    negative); ties go to the lowest threshold. Returns ``(t, accuracy)``.
    """
    values, positive = np.asarray(values, np.float64), np.asarray(positive, bool)
    if values.shape != positive.shape or values.ndim != 1 or not len(values):
        raise ValueError(f"values and positive must be equal-length non-empty vectors, got {values.shape} and {positive.shape}")
    candidates = np.append(np.unique(values), np.nextafter(values.max(), np.inf))
    by_value = np.argsort(values)
    # Clips at or above candidate k: the positives among them are right, the negatives below them are right.
    order = np.searchsorted(values[by_value], candidates, side="left")
    pos_below = np.concatenate([[0], np.cumsum(positive[by_value])])[order]
    neg_below = order - pos_below
    correct = (positive.sum() - pos_below) + neg_below
    k = int(np.argmax(correct))
    return float(candidates[k]), float(correct[k] / len(values))


def suitability_ceiling(
    fit: Mapping[str, Sequence[Mapping]],
    evaluation: Mapping[str, Mapping[str, Sequence[Mapping]]],
    suitability: Mapping[str, np.ndarray],
    fps: float,
) -> dict[str, dict[str, float]]:
    """Accuracy of thresholding the boundary frame's hidden suitability, per task and split.

    Parameters
    ----------
    fit : mapping
        task → the clips the threshold is fitted on (Table 6.1's fit clips; a soft target of
        at least 0.5 is positive, as in :func:`~semstruct.methods.cuts.motion_reference.motion_reference`).
    evaluation : mapping
        task → split name → clips to score.
    suitability : mapping
        video name → ``(T,)`` ground-truth suitability of its frames
        (:func:`semstruct.data.synth.editor.edited_suitability`).
    fps : float
        frame rate of the videos (the window length of the end task).

    Returns
    -------
    dict
        task → ``{"threshold": t, "fit": accuracy, <split>: accuracy, ...}``.
    """
    out: dict[str, dict[str, float]] = {}
    for task, clips in fit.items():
        y = is_positive(clips)
        if y.all() or not y.any():
            raise ValueError(f"the {task} fit clips hold one class only: no threshold to fit")
        threshold, fit_accuracy = best_threshold(boundary_suitability(clips, suitability, task, fps), y)
        out[task] = {"threshold": threshold, "fit": fit_accuracy}
        for split, scored in evaluation[task].items():
            values = boundary_suitability(scored, suitability, task, fps)
            out[task][split] = float(np.mean((values >= threshold) == is_positive(scored)))
    return out
