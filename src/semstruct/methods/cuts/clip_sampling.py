"""Training-clip sampling around detected cuts (Fig. 6.1, §6.4.1, §6.4.3, Fig. 6.4).

A clip is the source window of ``seconds`` seconds starting at frame ``start``:
frames ``[start, start + n_src)`` with ``n_src = round(seconds * fps)``. It is shown to
the model as ``n`` frames at ``out_fps`` (16 frames at 8 fps for the 2-second clips of
§6.4.1), either by frame rounding (``clip_frame_indices``) or by the randomized frame-rate
conversion of §6.4.3 (``random_frame_rate``).

For the start task a clip "starts with a cut" when ``start`` is a cut frame; for the end
task it "ends with a cut" when its window ends at the cut, ``start + n_src == cut``, so
its last frame is the last frame before the cut (Fig. 6.1).
"""

from __future__ import annotations

import numpy as np

__all__ = ["clip_frame_indices", "clip_length", "sample_clips", "soft_labels", "random_frame_rate"]

SOFT_LABEL_VALUES = (1.0, 0.5, 0.25, 0.125)
"""Label of a clip whose boundary is 0, 1, 2, 3 frames from the cut, on its own side (§6.4.1)."""


def clip_length(fps: float, seconds: float = 2.0) -> int:
    """Number of source frames ``n_src = round(seconds * fps)`` in a clip window."""
    return max(1, round(seconds * fps))


def clip_frame_indices(
    start: int, fps: float, *, seconds: float = 2.0, n: int = 16, out_fps: float = 8.0
) -> np.ndarray:
    """Source frame indices ``(n,) int64`` of a clip resampled to ``out_fps`` (§6.4.1).

    Output frame ``i`` is shown at time ``i / out_fps`` after the clip start and takes
    the source frame on screen at that time, ``start + floor(i * fps / out_fps)`` (frame
    rounding down). With the defaults this is the 16-frame, 8-fps, 2-second clip of
    §6.4.1; ``n / out_fps`` must equal ``seconds``.
    """
    if not np.isclose(n / out_fps, seconds):
        raise ValueError(f"n / out_fps = {n / out_fps} s does not match seconds = {seconds}")
    # The small epsilon keeps exact products (e.g. 25 * 8 / 8) from flooring one frame low.
    return int(start) + np.floor(np.arange(n) * (fps / out_fps) + 1e-9).astype(np.int64)


def soft_labels(offset_frames: np.ndarray | int, *, task: str = "start") -> np.ndarray:
    """Smoothed labels of §6.4.1 for clip boundaries ``offset_frames`` frames from a cut.

    ``offset_frames`` is the clip boundary minus the cut frame: the clip start for the
    start task, the clip window end (``start + n_src``) for the end task. "For start (and
    similarly end) tasks, we assign soft label values 0.5, 0.25, 0.125 to 3 frames after
    (before) the cut point": the cut itself (offset 0) is 1; for the start task offsets
    +1, +2, +3 get 0.5, 0.25, 0.125; for the end task offsets -1, -2, -3 do; every other
    offset (including the other side of the cut, where the clip would contain the cut) is 0.

    Returns ``float64`` of the shape of ``offset_frames``.
    """
    if task not in ("start", "end"):
        raise ValueError(f"task must be 'start' or 'end', got {task!r}")
    off = np.asarray(offset_frames)
    k = off if task == "start" else -off
    values = np.asarray(SOFT_LABEL_VALUES)
    inside = (k >= 0) & (k < len(values))
    return np.where(inside, values[np.clip(k, 0, len(values) - 1)], 0.0)


def _distance_to_cuts(frames: np.ndarray, cuts: np.ndarray) -> np.ndarray:
    """Distance in frames from each of ``frames`` to the nearest of the sorted ``cuts``."""
    right = np.clip(np.searchsorted(cuts, frames), 0, len(cuts) - 1)
    left = np.maximum(right - 1, 0)
    return np.minimum(np.abs(frames - cuts[left]), np.abs(frames - cuts[right]))


def sample_clips(
    n_frames: int,
    cuts: np.ndarray,
    fps: float,
    rng: np.random.Generator,
    *,
    n_negative: int,
    min_distance_s: float = 2.0,
    task: str = "start",
    seconds: float = 2.0,
    soft: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Positive and negative clip starts for the start or end task (Fig. 6.1, §6.4.1).

    Positives: one clip per cut that starts at the cut (``task="start"``) or ends at it
    (``task="end"``), kept only when its window lies inside the video and inside one shot
    (the model sees continuous, unedited clips, Fig. 6.5). With ``soft=True``, clips whose
    boundary is 1–3 frames past the cut on the clip's side are added with the soft labels
    of ``soft_labels``.

    Negatives: ``n_negative`` distinct clip starts drawn uniformly among windows inside
    the video whose start and window end are both at least ``min_distance_s`` seconds
    from every cut, and that contain no cut; label 0. Fewer are returned when fewer exist.

    Parameters
    ----------
    n_frames : int
        length of the video in frames.
    cuts : np.ndarray
        ``(K,)`` frame indices where shots start (as from ``detect_cuts``).
    fps : float
        frame rate of the video.
    rng : np.random.Generator
        source of randomness for the negatives.
    n_negative : int
        number of negatives wanted.
    min_distance_s : float, optional
        minimum distance of negative boundaries to cuts, in seconds (§6.4.1
        uses the clip length).
    task : str, optional
        "start" or "end".
    seconds : float, optional
        clip length.
    soft : bool, optional
        add soft-labelled near-cut positives.

    Returns
    -------
    tuple[np.ndarray, np.ndarray]
        ``(starts (M,) int64, labels (M,) float64)``, positives first, in cut order.
    """
    if task not in ("start", "end"):
        raise ValueError(f"task must be 'start' or 'end', got {task!r}")
    n_src = clip_length(fps, seconds)
    cuts = np.unique(np.asarray(cuts, np.int64))
    cand = np.arange(n_frames - n_src + 1, dtype=np.int64)

    def n_cuts_inside(starts: np.ndarray) -> np.ndarray:
        # Cuts c with start < c < start + n_src split the window into two shots.
        return np.searchsorted(cuts, starts + n_src, side="left") - np.searchsorted(cuts, starts, side="right")

    offsets = np.arange(len(SOFT_LABEL_VALUES) if soft else 1)
    if task == "start":
        pos = (cuts[:, None] + offsets[None, :]).ravel()
    else:
        pos = (cuts[:, None] - n_src - offsets[None, :]).ravel()
    lab = np.tile(np.asarray(SOFT_LABEL_VALUES)[offsets], len(cuts))
    ok = (pos >= 0) & (pos + n_src <= n_frames)
    ok[ok] &= n_cuts_inside(pos[ok]) == 0
    pos, lab = pos[ok], lab[ok]

    min_dist = min_distance_s * fps
    if len(cuts):
        far = _distance_to_cuts(cand, cuts) >= min_dist
        far &= _distance_to_cuts(cand + n_src, cuts) >= min_dist
        cand = cand[far & (n_cuts_inside(cand) == 0)]
    neg = np.sort(rng.choice(cand, size=min(n_negative, len(cand)), replace=False)) if len(cand) else cand
    starts = np.concatenate([pos, neg]).astype(np.int64)
    labels = np.concatenate([lab, np.zeros(len(neg))])
    return starts, labels


def random_frame_rate(n_src: int, n_out: int = 16, *, rng: np.random.Generator) -> np.ndarray:
    """Randomized frame-rate conversion of §6.4.3 (Fig. 6.4): indices ``(n_out,) int64``.

    Keeps the first (0) and last (``n_src - 1``) source frame and draws the other
    ``n_out - 2`` frames uniformly without repetition from the frames between, in
    ascending order, so indices are strictly increasing. Requires ``n_src >= n_out``.
    """
    if n_out < 2 or n_src < n_out:
        raise ValueError(f"need n_src >= n_out >= 2, got n_src={n_src}, n_out={n_out}")
    middle = np.sort(rng.choice(np.arange(1, n_src - 1), size=n_out - 2, replace=False))
    return np.concatenate([[0], middle, [n_src - 1]]).astype(np.int64)
