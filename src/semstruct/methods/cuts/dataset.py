"""The Chapter 6 training corpus: edited videos, their detected cuts and the clips around them.

§6.3.1 collects edited videos, finds their cuts with a shot detector and breaks them into
clips (Fig. 6.1). Here the edited videos come from the simulated editor
(:mod:`semstruct.data.synth.editor`) over procedural raw takes (:mod:`semstruct.data.synth.footage`).
Each one goes through the same path a downloaded video would take: written to mp4, decoded
again, cut-detected by PySceneDetect (:func:`semstruct.data.formats.video.detect_cuts`), then turned
into optical flow and label maps. The planted cut frames are kept only to report how well
detection worked; training uses the detected cuts.

* :func:`make_edited_corpus` films the takes and edits them, one list of takes per video.
* :func:`prepare_video` turns an edited video (or any decoded mp4 with class maps) into a
  :class:`CutVideo` with flow, labels and detected cuts.
* :func:`task_clips` and :func:`three_way_clips` sample the clips of §6.4.1 (start/end
  binary tasks, and the 3-way variant of Table 6.1).
* :func:`split_by_video` is the 80/20 split by video.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from semstruct.core.progress import tqdm

from semstruct.data.formats.video import detect_cuts, read_video, write_mp4
from semstruct.data.synth.editor import EditedVideo, simulate_edit
from semstruct.data.synth.footage import RawFootage, generate_footage
from semstruct.methods.cuts.clip_sampling import sample_clips
from semstruct.methods.cuts.features import OracleLabels, make_clip, optical_flow

__all__ = [
    "THREE_WAY_CLASSES",
    "CutVideo",
    "make_edited_corpus",
    "prepare_video",
    "cut_detection_scores",
    "task_clips",
    "three_way_clips",
    "split_by_video",
]

THREE_WAY_CLASSES = ("none", "start", "end")
"""Classes of the 3-way model of Table 6.1 (index = logit)."""


@dataclass(frozen=True)
class CutVideo:
    """A decoded video with everything the cut model needs.

    Attributes
    ----------
    name : str
        identifier (file stem).
    frames : np.ndarray
        ``(T, H, W, 3) uint8`` RGB frames as decoded from the mp4.
    fps : float
        frame rate.
    flow : np.ndarray
        ``(T, H, W, 2) float32`` optical flow (:func:`optical_flow`).
    labels : np.ndarray
        ``(T, H, W) int64`` per-pixel labels in the 81-class COCO space.
    cuts : np.ndarray
        ``(K,) int64`` cuts detected by PySceneDetect (shot starts, excluding 0).
    true_cuts : np.ndarray
        ``(K',) int64`` planted cuts, when known (else empty).
    """

    name: str
    frames: np.ndarray
    fps: float
    flow: np.ndarray
    labels: np.ndarray
    cuts: np.ndarray
    true_cuts: np.ndarray


def make_edited_corpus(
    rng: np.random.Generator,
    n_videos: int,
    *,
    fps: float,
    size: int,
    take_seconds: float,
    takes_per_video: int,
    clip_seconds: tuple[float, float],
    n_clips: tuple[int, int],
    editor_noise: float,
    actor_scale: float = 1.0,
    progress: bool = True,
) -> list[tuple[EditedVideo, list[RawFootage]]]:
    """Film ``takes_per_video`` raw takes per video and edit them into one video each (§6.3.1).

    Every take is ``take_seconds`` long, ``size × size`` pixels at ``fps``, with actors
    ``actor_scale`` times the generator's default height; the editor
    (:func:`simulate_edit`) joins ``n_clips`` clips of ``clip_seconds`` with hard cuts at
    moments of high suitability, spreading ``editor_noise`` of its choices at random.
    Returns ``(edited video, its takes)`` pairs.
    """
    if n_videos < 1:
        raise ValueError(f"n_videos must be at least 1, got {n_videos}")
    n_frames = round(take_seconds * fps)
    corpus = []
    for _ in tqdm(range(n_videos), desc="edited videos", disable=not progress, leave=False):
        takes = [generate_footage(rng, n_frames=n_frames, width=size, height=size, fps=fps, actor_scale=actor_scale) for _ in range(takes_per_video)]
        edit = simulate_edit(takes, rng, n_clips=n_clips, clip_seconds=clip_seconds, editor_noise=editor_noise)
        corpus.append((edit, takes))
    return corpus


def prepare_video(
    name: str,
    frames: np.ndarray,
    fps: float,
    class_maps: np.ndarray,
    *,
    true_cuts: np.ndarray | None = None,
    mp4_dir: str | Path | None = None,
    flow_method: str = "farneback",
) -> CutVideo:
    """Round-trip a video through mp4, detect its cuts and compute flow and labels.

    With ``mp4_dir`` the frames are written to ``mp4_dir/<name>.mp4`` and decoded again,
    so the model sees compressed frames, as it will on a user's file; the cuts are then
    detected on that file. Without it the frames are used as they are. Labels are the
    footage's class maps as oracle Mask R-CNN labels (:class:`OracleLabels`).
    """
    if mp4_dir is not None:
        path = write_mp4(Path(mp4_dir) / f"{name}.mp4", frames, fps)
        frames, fps = read_video(path)
        cuts = detect_cuts(path)
    else:
        cuts = detect_cuts(frames, fps=fps)
    if len(frames) != len(class_maps):
        raise ValueError(f"{name}: {len(frames)} decoded frames but {len(class_maps)} class maps")
    return CutVideo(
        name=name,
        frames=frames,
        fps=float(fps),
        flow=optical_flow(frames, method=flow_method),
        labels=OracleLabels(class_maps).labels(frames),
        cuts=cuts,
        true_cuts=np.asarray([] if true_cuts is None else true_cuts, np.int64),
    )


def cut_detection_scores(videos: Sequence[CutVideo], *, tolerance: int = 1) -> dict[str, float]:
    """Precision and recall of detected against planted cuts, matched within ``tolerance`` frames."""
    n_true = n_detected = n_hit_true = n_hit_detected = 0
    for v in videos:
        dist = np.abs(v.cuts[:, None] - v.true_cuts[None, :])  # (detected, planted)
        n_true += len(v.true_cuts)
        n_detected += len(v.cuts)
        if dist.size:
            n_hit_true += int((dist.min(axis=0) <= tolerance).sum())
            n_hit_detected += int((dist.min(axis=1) <= tolerance).sum())
    return {
        "precision": n_hit_detected / n_detected if n_detected else 1.0,
        "recall": n_hit_true / n_true if n_true else 1.0,
        "n_true": n_true,
        "n_detected": n_detected,
    }


def task_clips(
    video: CutVideo,
    task: str,
    rng: np.random.Generator,
    *,
    negatives_per_cut: float,
    min_distance_s: float = 2.0,
    soft_per_cut: int = 0,
    keep_source: bool = False,
    only_negatives: bool = False,
) -> list[dict]:
    """Clips of one video for the start or end task (Fig. 6.1, §6.4.1) as :func:`make_clip` dicts.

    Positives start (end) at a detected cut. ``soft_per_cut`` (0–3) adds that many of the
    soft-labelled clips 1–3 frames after (before) each cut, drawn at random: "a small
    degree of label smoothing". All three would outnumber the hard positive, and a model
    that cannot tell 1/16 s apart would then score every clip near a cut below 0.5.
    ``negatives_per_cut × len(cuts)`` negatives (rounded, at least one) keep
    ``min_distance_s`` from every cut. ``only_negatives`` drops the
    positives (for the per-difficulty negative pools of the Fig. 6.3 curriculum). Each
    clip also records ``"video"`` and ``"start"`` (its first source frame).
    """
    n_negative = max(1, round(negatives_per_cut * len(video.cuts)))
    starts, targets = sample_clips(
        len(video.frames),
        video.cuts,
        video.fps,
        rng,
        n_negative=n_negative,
        min_distance_s=min_distance_s,
        task=task,
        soft=soft_per_cut > 0,
    )
    if not 0 <= soft_per_cut <= 3:
        raise ValueError(f"soft_per_cut must lie in 0…3, got {soft_per_cut}")
    soft = np.flatnonzero((targets > 0) & (targets < 1))
    drop = set() if not len(soft) else set(soft.tolist())
    if len(soft):
        # The soft clips of one cut start within 3 frames of each other; cuts are further apart.
        groups = np.split(soft, np.flatnonzero(np.abs(np.diff(starts[soft])) > 3) + 1)
        for g in groups:
            drop -= set(rng.choice(g, size=min(soft_per_cut, len(g)), replace=False).tolist())
    clips = []
    for k, (start, target) in enumerate(zip(starts, targets)):
        if k in drop or (only_negatives and target > 0):
            continue
        clip = make_clip(video.frames, video.flow, video.labels, int(start), video.fps, float(target), keep_source=keep_source)
        clip["video"], clip["start"] = video.name, int(start)
        clips.append(clip)
    return clips


def three_way_clips(start_clips: Sequence[dict], end_clips: Sequence[dict]) -> list[dict]:
    """The training set of the 3-way model (Table 6.1): (none, start, end) distributions.

    A start clip with soft label s becomes ``[1 − s, s, 0]``, an end clip ``[1 − e, 0, e]``;
    negatives of either task are ``[1, 0, 0]``. Tensors are shared with the inputs.
    """
    out = []
    for clips, k in ((start_clips, 1), (end_clips, 2)):
        for c in clips:
            target = np.zeros(len(THREE_WAY_CLASSES))
            target[0], target[k] = 1.0 - c["target"], c["target"]
            out.append({**c, "target": target})
    return out


def split_by_video(names: Sequence[str], test_fraction: float, rng: np.random.Generator) -> tuple[list[str], list[str]]:
    """Shuffle video names and split them into (train, test), ``test_fraction`` of them (at least one) for test."""
    if not 0 < test_fraction < 1:
        raise ValueError(f"test_fraction must lie in (0, 1), got {test_fraction}")
    if len(names) < 2:
        raise ValueError(f"need at least 2 videos to split, got {len(names)}")
    order = list(rng.permutation(list(names)))
    n_test = min(len(order) - 1, max(1, round(test_fraction * len(order))))
    return sorted(order[n_test:]), sorted(order[:n_test])
