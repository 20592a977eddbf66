"""Agreement of predicted cut points with the generator's ground truth (stand-in for §6.5.3).

The dissertation asks 15 video editors which of two clips has the better start (end, or
both): the positive clip sits at a peak of the model's curve ("a local maximum … with
predicted value above 0.9"), the negative at a valley below 0.1; the GT row pairs true
clip boundaries with random samples (Table 6.2). No people can be asked here, so the
judge is the raw footage's ground-truth cut suitability (:mod:`semstruct.data.synth.footage`):
a pair counts as agreement when the positive clip's boundary is more suitable than the
negative's (for the Clip task, the mean over its two boundaries). This is agreement with
the generator's ground truth, not a user study.

* :func:`peak_valley_frames` finds the model's peaks and valleys on a curve.
* :func:`model_pairs` and :func:`editor_pairs` build the pairs of the model and GT rows.
* :func:`agreement` scores pairs against suitability, with a binomial test against chance.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks
from scipy.stats import binomtest

__all__ = ["TASKS", "Agreement", "peak_valley_frames", "model_pairs", "editor_pairs", "agreement"]

TASKS = ("start", "end", "clip")
"""The three tasks of Table 6.2."""

Boundary = tuple[int, ...]
"""Boundary frames of a paired item: ``(t,)`` for Start/End, ``(first, last)`` for Clip."""


@dataclass(frozen=True)
class Agreement:
    """How often positives beat negatives on ground-truth suitability.

    Attributes
    ----------
    rate : float
        fraction of pairs where the positive is more suitable (ties count one half).
    n_pairs : int
        number of pairs.
    p_value : float
        one-sided binomial test of the wins (ties dropped) against chance (0.5).
    """

    rate: float
    n_pairs: int
    p_value: float


def peak_valley_frames(curve: np.ndarray, *, peak: float = 0.9, valley: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Local maxima above ``peak`` and local minima below ``valley`` of a score curve (§6.5.3).

    Plateaus count once (:func:`scipy.signal.find_peaks`); NaN frames are never chosen.
    Returns ``(peaks, valleys)``, frame indices ``int64``.
    """
    values = np.asarray(curve, np.float64)
    finite = np.isfinite(values)
    hi = np.concatenate([[-np.inf], np.where(finite, values, -np.inf), [-np.inf]])
    lo = np.concatenate([[-np.inf], np.where(finite, -values, -np.inf), [-np.inf]])
    peaks, _ = find_peaks(hi, height=peak)
    valleys, _ = find_peaks(lo, height=-valley)
    return (peaks - 1).astype(np.int64), (valleys - 1).astype(np.int64)


def _pair_up(pos: list[Boundary], neg: list[Boundary], rng: np.random.Generator, n_pairs: int) -> list[tuple[Boundary, Boundary]]:
    if not pos or not neg:
        return []
    n = min(n_pairs, len(pos))
    chosen = rng.choice(len(pos), size=n, replace=False)
    partners = rng.integers(0, len(neg), size=n)
    return [(pos[i], neg[j]) for i, j in zip(chosen, partners)]


def _clips(firsts: np.ndarray, lasts: np.ndarray, fps: float, length_s: tuple[float, float]) -> list[Boundary]:
    """Every (first, last) pair whose length lies in ``length_s`` seconds."""
    lo, hi = length_s
    return [(int(s), int(e)) for s in firsts for e in lasts if lo <= (e - s + 1) / fps <= hi]


def model_pairs(
    start_curve: np.ndarray,
    end_curve: np.ndarray,
    fps: float,
    rng: np.random.Generator,
    *,
    peak: float = 0.9,
    valley: float = 0.1,
    n_pairs: int = 20,
    clip_seconds: tuple[float, float] = (2.0, 15.0),
) -> dict[str, list[tuple[Boundary, Boundary]]]:
    """Positive/negative pairs from a video's predicted curves, per task (§6.5.3).

    Start: a start-curve peak against a start-curve valley; End: the same on the end
    curve; Clip: a clip from a start peak to an end peak against one from a start valley
    to an end valley, both ``clip_seconds`` long ("between 2 seconds to 15 seconds").
    At most ``n_pairs`` positives per task are drawn, each with a random negative.
    """
    sp, sv = peak_valley_frames(start_curve, peak=peak, valley=valley)
    ep, ev = peak_valley_frames(end_curve, peak=peak, valley=valley)
    return {
        "start": _pair_up([(int(t),) for t in sp], [(int(t),) for t in sv], rng, n_pairs),
        "end": _pair_up([(int(t),) for t in ep], [(int(t),) for t in ev], rng, n_pairs),
        "clip": _pair_up(_clips(sp, ep, fps, clip_seconds), _clips(sv, ev, fps, clip_seconds), rng, n_pairs),
    }


def editor_pairs(
    sources: Sequence[tuple[int, int, int]],
    n_frames: int,
    fps: float,
    rng: np.random.Generator,
    *,
    n_pairs: int = 20,
    clip_seconds: tuple[float, float] = (2.0, 15.0),
) -> dict[str, list[tuple[Boundary, Boundary]]]:
    """The GT row: the editor's chosen boundaries on one take against random frames.

    ``sources`` are ``(take, first, end_exclusive)`` clips the simulated editor cut from
    this take (:attr:`semstruct.data.synth.editor.EditedVideo.sources` filtered to the take).
    Start pairs the clip's first frame with a random frame, End its last frame, Clip the
    whole clip with a random clip of a length drawn from ``clip_seconds``.
    """
    pos_start = [(int(s),) for _, s, _ in sources]
    pos_end = [(int(e) - 1,) for _, _, e in sources]
    pos_clip = [(int(s), int(e) - 1) for _, s, e in sources]
    rand = rng.integers(0, n_frames, size=max(n_pairs, 1) * 4)
    neg_frames = [(int(t),) for t in rand]
    lengths = np.round(rng.uniform(*clip_seconds, size=len(rand)) * fps).astype(int)
    neg_clips = [(int(s), int(s + n - 1)) for s, n in zip(rng.integers(0, n_frames, size=len(rand)), lengths) if s + n <= n_frames]
    return {
        "start": _pair_up(pos_start, neg_frames, rng, n_pairs),
        "end": _pair_up(pos_end, neg_frames, rng, n_pairs),
        "clip": _pair_up(pos_clip, neg_clips, rng, n_pairs),
    }


def agreement(pairs: Sequence[tuple[tuple[Boundary, Boundary], np.ndarray]]) -> Agreement:
    """Score ``((positive, negative), suitability)`` items: does the positive boundary win?

    ``suitability`` is the ``(T,)`` ground truth of the item's take; a boundary's value
    is the mean suitability over its frames. Ties (equal to 1e-9) count one half.
    """
    wins = ties = 0
    for (pos, neg), suit in pairs:
        a, b = float(np.mean(suit[list(pos)])), float(np.mean(suit[list(neg)]))
        if abs(a - b) <= 1e-9:
            ties += 1
        elif a > b:
            wins += 1
    n = len(pairs)
    if n == 0:
        return Agreement(rate=float("nan"), n_pairs=0, p_value=float("nan"))
    decided = n - ties
    p = binomtest(wins, decided, 0.5, alternative="greater").pvalue if decided else 1.0
    return Agreement(rate=(wins + 0.5 * ties) / n, n_pairs=n, p_value=float(p))
