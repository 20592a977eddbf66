"""The ten rows of Table 6.1: which inputs, which loss, and how each row is trained and scored.

Every row trains a start and an end model (the 3-way row one model for both tasks) on the
same clips and reports the accuracy on the training videos and on the held-out test
videos. Contrastive rows (§6.4.2) re-draw their negatives each epoch from the pool of the
Fig. 6.3 curriculum's current difficulty; cross-entropy rows use the §6.4.1 negatives.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from semstruct.core.forked import forked_map
from semstruct.methods.cuts.dataset import THREE_WAY_CLASSES, three_way_clips
from semstruct.methods.cuts.training import (
    MIN_DISTANCE_S,
    ContrastiveHistory,
    CutModel,
    TrainHistory,
    correctness,
    curriculum,
    train_classifier,
    train_contrastive,
)

__all__ = ["TASKS", "RowSpec", "TABLE_6_1", "CutTrainSettings", "ClipSets", "RowResult", "train_row", "train_rows"]

TASKS = ("start", "end")


@dataclass(frozen=True)
class RowSpec:
    """One row of Table 6.1: its label, input channels, loss ("xe", "3way", "ct") and TA."""

    name: str
    channels: tuple[str, ...]
    loss: str
    temporal_augmentation: bool = False


TABLE_6_1 = (
    RowSpec("RGB XE (baseline)", ("rgb",), "xe"),
    RowSpec("RGB 3-way XE", ("rgb",), "3way"),
    RowSpec("RGB CT w/ TA", ("rgb",), "ct", True),
    RowSpec("RGB CT w/o TA", ("rgb",), "ct", False),
    RowSpec("Optical flow XE", ("flow",), "xe"),
    RowSpec("Mask R-CNN labels XE", ("mask",), "xe"),
    RowSpec("RGB+flow XE", ("rgb", "flow"), "xe"),
    RowSpec("RGB+mask XE", ("rgb", "mask"), "xe"),
    RowSpec("RGB+flow+mask XE", ("rgb", "flow", "mask"), "xe"),
    RowSpec("RGB+flow+mask CT w/ TA (proposed)", ("rgb", "flow", "mask"), "ct", True),
)
"""Table 6.1 in the dissertation's order; the last row is the proposed model."""


@dataclass(frozen=True, kw_only=True)
class CutTrainSettings:
    """Optimisation settings shared by every row (§6.4.3).

    Chapter 6's come from :func:`semstruct.chapters.ch6_cuts.cut_train_settings`.
    """

    width: float
    stem_pool: bool
    rgb_input: str
    mask_input: str
    epochs: int
    lr: float
    momentum: float
    optimizer: str
    batch_size: int
    patience: int
    temperature: float
    projection_dim: int
    curriculum: tuple[int, ...]
    seed: int


@dataclass
class ClipSets:
    """Clips per task (``"start"``, ``"end"``), as built by :func:`semstruct.methods.cuts.dataset.task_clips`.

    Attributes
    ----------
    fit : dict[str, list[dict]]
        training clips with soft labels (and ``"source"`` windows for TA).
    val : dict[str, list[dict]]
        clips of the early-stopping videos (hard labels).
    train_eval : dict[str, list[dict]]
        hard-labelled clips of the training videos, for the Train columns.
    test : dict[str, list[dict]]
        hard-labelled clips of the test videos.
    negatives : dict[str, dict[str, list[dict]]]
        per difficulty of :data:`MIN_DISTANCE_S`, negative clips of the training
        videos at that distance from cuts (the Fig. 6.3 curriculum pools).
    """

    fit: dict[str, list[dict]]
    val: dict[str, list[dict]]
    train_eval: dict[str, list[dict]]
    test: dict[str, list[dict]]
    negatives: dict[str, dict[str, list[dict]]] = field(default_factory=dict)


@dataclass
class RowResult:
    """Trained models, accuracies (``accuracy[(task, "train"|"test")]``) and training histories of one row.

    ``correct[(task, split)]`` holds the per-clip 0/1 correctness behind each accuracy, in the
    order of ``ClipSets.train_eval`` / ``ClipSets.test``, so that two rows can be compared
    clip by clip on the same test clips (a paired comparison). ``history[task]`` is the
    :class:`TrainHistory` of a cross-entropy model or the :class:`ContrastiveHistory`
    (SupCon losses, then the linear probe) of a contrastive one. ``seconds`` is the
    training and scoring time summed over the row's models (the wall time when they ran
    one after the other).
    """

    spec: RowSpec
    models: dict[str, CutModel]
    accuracy: dict[tuple[str, str], float]
    history: dict[str, TrainHistory | ContrastiveHistory]
    seconds: float
    correct: dict[tuple[str, str], np.ndarray] = field(default_factory=dict)


def _curriculum_clips(sets: ClipSets, task: str, schedule: Sequence[int]):
    positives = [c for c in sets.fit[task] if c["target"] > 0]

    def clips_for(epoch: int) -> list[dict]:
        return positives + sets.negatives[task][curriculum(epoch, schedule)]

    return clips_for


def _fit_options(s: CutTrainSettings, progress: bool) -> dict:
    """The optimisation keywords every Table 6.1 model trains with (cross-entropy and SupCon alike)."""
    return dict(epochs=s.epochs, lr=s.lr, momentum=s.momentum, optimizer=s.optimizer, batch_size=s.batch_size,
                patience=s.patience, seed=s.seed, progress=progress)


def _train_binary(
    spec: RowSpec, sets: ClipSets, task: str, s: CutTrainSettings, progress: bool
) -> tuple[CutModel, TrainHistory | ContrastiveHistory]:
    torch.manual_seed(s.seed)
    model = CutModel(spec.channels, width=s.width, stem_pool=s.stem_pool, rgb_input=s.rgb_input, mask_input=s.mask_input)
    common = _fit_options(s, progress)
    if spec.loss == "xe":
        return train_classifier(model, sets.fit[task], sets.val[task], **common)
    missing = set(MIN_DISTANCE_S) - set(sets.negatives.get(task, {}))
    if missing:
        raise ValueError(f"contrastive rows need curriculum negatives for every difficulty; missing {sorted(missing)}")
    return train_contrastive(
        model,
        _curriculum_clips(sets, task, s.curriculum),
        sets.val[task],
        temperature=s.temperature,
        projection_dim=s.projection_dim,
        temporal_augmentation=spec.temporal_augmentation,
        **common,
    )


def _check(spec: RowSpec) -> None:
    if spec.loss not in ("xe", "3way", "ct"):
        raise ValueError(f"{spec.name}: loss must be 'xe', '3way' or 'ct', got {spec.loss!r}")


def _train_3way(spec: RowSpec, sets: ClipSets, s: CutTrainSettings, progress: bool) -> tuple[CutModel, TrainHistory]:
    torch.manual_seed(s.seed)
    model = CutModel(spec.channels, width=s.width, n_outputs=len(THREE_WAY_CLASSES), stem_pool=s.stem_pool, rgb_input=s.rgb_input,
                     mask_input=s.mask_input)
    return train_classifier(
        model,
        three_way_clips(sets.fit["start"], sets.fit["end"]),
        three_way_clips(sets.val["start"], sets.val["end"]),
        **_fit_options(s, progress),
    )


def _jobs(specs: Sequence[RowSpec]) -> list[tuple[int, str]]:
    """The independent trainings of ``specs``: ``(row index, task)``, ``"both"`` for the 3-way model."""
    return [(i, task) for i, spec in enumerate(specs) for task in (("both",) if spec.loss == "3way" else TASKS)]


def _run_job(spec: RowSpec, task: str, sets: ClipSets, s: CutTrainSettings, progress: bool) -> dict:
    """Train one model of a row and score it on the train-evaluation and test clips of its task(s)."""
    t0 = time.perf_counter()
    if task == "both":
        model, history = _train_3way(spec, sets, s, progress)
    else:
        model, history = _train_binary(spec, sets, task, s, progress)
    correct = {}
    for t in TASKS if task == "both" else (task,):
        positive_class = THREE_WAY_CLASSES.index(t) if spec.loss == "3way" else 1
        for split, clips in (("train", sets.train_eval[t]), ("test", sets.test[t])):
            correct[(t, split)] = correctness(model, clips, batch_size=2 * s.batch_size, positive_class=positive_class)
    return {"model": model, "history": history, "correct": correct, "seconds": time.perf_counter() - t0}


def _assemble(spec: RowSpec, done: dict[str, dict]) -> RowResult:
    models, history, correct = {}, {}, {}
    for task in TASKS:
        job = done["both" if "both" in done else task]
        models[task], history[task] = job["model"], job["history"]
        correct[(task, "train")], correct[(task, "test")] = job["correct"][(task, "train")], job["correct"][(task, "test")]
    return RowResult(spec=spec, models=models, accuracy={k: float(v.mean()) for k, v in correct.items()}, history=history,
                     seconds=sum(job["seconds"] for job in done.values()), correct=correct)


def train_row(spec: RowSpec, sets: ClipSets, settings: CutTrainSettings, *, progress: bool = True) -> RowResult:
    """Train one row of Table 6.1 and measure its train and test accuracy on both tasks."""
    _check(spec)
    done = {task: _run_job(spec, task, sets, settings, progress) for _, task in _jobs([spec])}
    return _assemble(spec, done)


def _cost(spec: RowSpec, task: str) -> float:
    """Relative cost of a job, to start the longest first: two views for SupCon, twice the clips for 3-way."""
    return (2.5 if spec.loss == "ct" else 2.0 if task == "both" else 1.0) * (1.2 if "mask" in spec.channels else 1.0)


def train_rows(
    specs: Sequence[RowSpec], sets: ClipSets, settings: CutTrainSettings, *, workers: int = 1, threads: int = 1,
    progress: bool = True,
) -> dict[str, RowResult]:
    """Train several rows of Table 6.1, ``{row name: RowResult}`` in the order of ``specs``.

    The start and end models of a row (and every row) are independent trainings. With
    ``workers > 1`` they run in that many forked processes with ``threads`` torch threads
    each, longest first: on a CPU, several one-thread trainings side by side give more
    throughput than one training on every core, and far more than several multi-threaded
    ones competing for the same cores. A job trains the same way in any process (same seed,
    same clips), so the rows do not depend on which worker ran them; its numbers can differ
    in the last bits from a run with another thread count. ``workers=1`` trains in this
    process with its thread setting, one job after the other.
    """
    specs = list(specs)
    for spec in specs:
        _check(spec)
    jobs = sorted(_jobs(specs), key=lambda j: -_cost(specs[j[0]], j[1]))
    finished = forked_map(lambda job: _run_job(specs[job[0]], job[1], sets, settings, False), jobs, workers=workers, threads=threads,
                          desc="Table 6.1 models" if progress else None)
    done: dict[int, dict[str, dict]] = {i: {} for i in range(len(specs))}
    for (i, task), result in zip(jobs, finished):
        done[i][task] = result
    return {spec.name: _assemble(spec, done[i]) for i, spec in enumerate(specs)}
