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

import torch

from semstruct.methods.cuts.dataset import THREE_WAY_CLASSES, three_way_clips
from semstruct.methods.cuts.training import (
    MIN_DISTANCE_S,
    ContrastiveHistory,
    CutModel,
    TrainHistory,
    accuracy,
    curriculum,
    train_classifier,
    train_contrastive,
)

__all__ = ["TASKS", "RowSpec", "TABLE_6_1", "CutTrainSettings", "ClipSets", "RowResult", "train_row"]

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
    epochs: int
    lr: float
    momentum: float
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

    ``history[task]`` is the :class:`TrainHistory` of a cross-entropy model or the
    :class:`ContrastiveHistory` (SupCon losses, then the linear probe) of a contrastive one.
    """

    spec: RowSpec
    models: dict[str, CutModel]
    accuracy: dict[tuple[str, str], float]
    history: dict[str, TrainHistory | ContrastiveHistory]
    seconds: float


def _curriculum_clips(sets: ClipSets, task: str, schedule: Sequence[int]):
    positives = [c for c in sets.fit[task] if c["target"] > 0]

    def clips_for(epoch: int) -> list[dict]:
        return positives + sets.negatives[task][curriculum(epoch, schedule)]

    return clips_for


def _train_binary(
    spec: RowSpec, sets: ClipSets, task: str, s: CutTrainSettings, progress: bool
) -> tuple[CutModel, TrainHistory | ContrastiveHistory]:
    torch.manual_seed(s.seed)
    model = CutModel(spec.channels, width=s.width)
    common = dict(epochs=s.epochs, lr=s.lr, momentum=s.momentum, batch_size=s.batch_size, patience=s.patience, seed=s.seed, progress=progress)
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


def train_row(spec: RowSpec, sets: ClipSets, settings: CutTrainSettings, *, progress: bool = True) -> RowResult:
    """Train one row of Table 6.1 and measure its train and test accuracy on both tasks."""
    if spec.loss not in ("xe", "3way", "ct"):
        raise ValueError(f"{spec.name}: loss must be 'xe', '3way' or 'ct', got {spec.loss!r}")
    t0 = time.perf_counter()
    models: dict[str, CutModel] = {}
    history: dict[str, TrainHistory | ContrastiveHistory] = {}
    if spec.loss == "3way":
        torch.manual_seed(settings.seed)
        model = CutModel(spec.channels, width=settings.width, n_outputs=len(THREE_WAY_CLASSES))
        model, history_3way = train_classifier(
            model,
            three_way_clips(sets.fit["start"], sets.fit["end"]),
            three_way_clips(sets.val["start"], sets.val["end"]),
            epochs=settings.epochs,
            lr=settings.lr,
            momentum=settings.momentum,
            batch_size=settings.batch_size,
            patience=settings.patience,
            seed=settings.seed,
            progress=progress,
        )
        models = {task: model for task in TASKS}
        history = {task: history_3way for task in TASKS}
    else:
        for task in TASKS:
            models[task], history[task] = _train_binary(spec, sets, task, settings, progress)
    acc = {}
    for task in TASKS:
        positive_class = THREE_WAY_CLASSES.index(task) if spec.loss == "3way" else 1
        for split, clips in (("train", sets.train_eval[task]), ("test", sets.test[task])):
            acc[(task, split)] = accuracy(models[task], clips, batch_size=2 * settings.batch_size, positive_class=positive_class)
    return RowResult(spec=spec, models=models, accuracy=acc, history=history, seconds=time.perf_counter() - t0)
