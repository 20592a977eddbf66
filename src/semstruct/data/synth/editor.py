"""A simulated editor that cuts raw footage at good moments (Chapter 6, §6.3.1).

The dissertation learns from edited videos "in the wild", whose cut points were placed by
human editors at good moments. Here an editor with a known taste plays that role: it
trims clips from procedural raw footage (``semstruct.data.synth.footage``) so that each clip's
first and last frame fall at moments of high ground-truth suitability, and joins the clips
with hard cuts. The edited video is what the method sees; the raw footage and the
suitability stay hidden ground truth for evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semstruct.data.synth.footage import RawFootage

__all__ = ["EditedVideo", "simulate_edit", "boundary_probabilities", "edited_suitability"]


@dataclass(frozen=True)
class EditedVideo:
    """An edited video made of clips of raw footage joined by hard cuts.

    Attributes
    ----------
    frames : np.ndarray
        ``(T, H, W, 3) uint8`` RGB frames.
    fps : float
        frame rate.
    class_maps : np.ndarray
        ``(T, H, W) uint8`` per-pixel labels carried over from the footage.
    cuts : np.ndarray
        ``(K,) int64`` frame indices where a new shot starts, ascending, excluding 0.
    sources : list[tuple[int, int, int]]
        one ``(footage_index, start, end)`` per shot, ``end`` exclusive, in
        frames of that footage; shot ``j`` occupies ``[cuts[j-1], cuts[j])`` here.
    """

    frames: np.ndarray
    fps: float
    class_maps: np.ndarray
    cuts: np.ndarray
    sources: list[tuple[int, int, int]]


def boundary_probabilities(
    suitability: np.ndarray, *, sharpness: float = 4.0, noise: float = 0.1
) -> np.ndarray:
    """Editor's distribution over candidate boundary frames ``(N,)`` from suitability ``(N,)``.

    ``p = (1 - noise) * s**sharpness / sum(s**sharpness) + noise / N``: the editor mostly
    cuts where suitability is high and, with probability ``noise``, anywhere at random
    (a human editor's lapses, and a reason the negatives of §6.4.1 are noisy).
    """
    s = np.asarray(suitability, np.float64) ** sharpness
    n = len(s)
    total = s.sum()
    if total <= 0:
        return np.full(n, 1.0 / n)
    return (1.0 - noise) * s / total + noise / n


def simulate_edit(
    footages: list[RawFootage],
    rng: np.random.Generator,
    *,
    n_clips: tuple[int, int] = (4, 8),
    clip_seconds: tuple[float, float] = (1.5, 6.0),
    editor_noise: float = 0.1,
    sharpness: float = 4.0,
) -> EditedVideo:
    """Edit raw footages into one video of hard-cut clips placed at good moments.

    For each clip the editor picks a footage (never the previous clip's when there are
    several, so every cut is visible), then its first frame ``start`` with probability
    ``boundary_probabilities(suitability)`` among starts that leave room for the shortest
    clip, then its end so that the last frame ``end - 1`` is drawn the same way among
    lengths in ``clip_seconds``. With one footage, a clip must start at least
    ``clip_seconds[1]`` away from where the previous clip ended, so the cut still jumps.

    Parameters
    ----------
    footages : list[RawFootage]
        raw takes with equal frame size and fps.
    rng : np.random.Generator
        source of randomness.
    n_clips : tuple[int, int], optional
        inclusive range of the number of clips.
    clip_seconds : tuple[float, float], optional
        range of clip durations in seconds.
    editor_noise : float, optional
        probability mass spread uniformly over boundary frames.
    sharpness : float, optional
        exponent k in ``suitability**k``.

    Returns
    -------
    EditedVideo
        ``EditedVideo``; ``cuts`` has one entry per clip after the first.
    """
    if not footages:
        raise ValueError("simulate_edit needs at least one footage")
    fps = footages[0].fps
    shape = footages[0].frames.shape[1:]
    for i, f in enumerate(footages):
        if f.fps != fps or f.frames.shape[1:] != shape:
            raise ValueError(
                f"footage {i} has fps {f.fps} and frame shape {f.frames.shape[1:]}, "
                f"expected {fps} and {shape} like footage 0"
            )
    min_len = max(1, round(clip_seconds[0] * fps))
    max_len = max(min_len, round(clip_seconds[1] * fps))
    if all(len(f.frames) < min_len for f in footages):
        raise ValueError(f"every footage is shorter than the shortest clip ({min_len} frames)")

    n = int(rng.integers(n_clips[0], n_clips[1] + 1))
    sources: list[tuple[int, int, int]] = []
    for _ in range(n):
        prev = sources[-1] if sources else None
        choices = [i for i, f in enumerate(footages) if len(f.frames) >= min_len]
        if prev is not None and len(choices) > 1:
            choices = [i for i in choices if i != prev[0]]
        fi = int(rng.choice(choices))
        suit = footages[fi].suitability
        n_frames = len(suit)
        starts = np.arange(n_frames - min_len + 1)
        if prev is not None and prev[0] == fi:
            far = np.abs(starts - prev[2]) >= max_len
            if not far.any():
                raise ValueError("footage too short to place consecutive clips far apart")
            starts = starts[far]
        p_start = boundary_probabilities(suit[starts], sharpness=sharpness, noise=editor_noise)
        start = int(rng.choice(starts, p=p_start))
        ends = np.arange(start + min_len, min(start + max_len, n_frames) + 1)
        p_end = boundary_probabilities(suit[ends - 1], sharpness=sharpness, noise=editor_noise)
        end = int(rng.choice(ends, p=p_end))
        sources.append((fi, start, end))

    frames = np.concatenate([footages[i].frames[s:e] for i, s, e in sources])
    class_maps = np.concatenate([footages[i].class_maps[s:e] for i, s, e in sources])
    cuts = np.cumsum([e - s for _, s, e in sources])[:-1].astype(np.int64)
    return EditedVideo(frames=frames, fps=fps, class_maps=class_maps, cuts=cuts, sources=sources)


def edited_suitability(edit: EditedVideo, footages: list[RawFootage]) -> np.ndarray:
    """The hidden ground-truth suitability ``(T,) float64`` of every frame of an edited video.

    Frame ``f`` of shot ``j`` (``edit.sources[j] = (footage, start, end)``) is frame
    ``start + f - cuts[j-1]`` of that footage, so its suitability is the footage's there.
    ``footages`` are the takes ``edit`` was made from, in the order its sources index.
    """
    if any(fi >= len(footages) for fi, _, _ in edit.sources):
        raise ValueError(f"the edit's sources index {max(fi for fi, _, _ in edit.sources) + 1} footages, got {len(footages)}")
    return np.concatenate([footages[fi].suitability[start:end] for fi, start, end in edit.sources])
