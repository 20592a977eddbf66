"""Chapter 6 cuts: the parameter schema of ``notebooks/ch6_cuts.ipynb``, the builders of its settings and its clip sets."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from semstruct.chapters.schema import ChapterParams, Probability, Seeds, training_seeds

if TYPE_CHECKING:
    import numpy as np

    from semstruct.methods.cuts.table import ClipSets, CutTrainSettings

__all__ = ["Ch6CutsParams", "clip_sets", "clips", "cut_train_settings", "row_workers", "seed_settings"]


class Ch6CutsParams(ChapterParams):
    """Chapter 6: learning where to cut from (simulated) edited videos."""

    n_videos: int = Field(108, ge=4, description="edited videos in the corpus, split into train and test by video")
    takes_per_video: int = Field(2, ge=1, description="raw takes the editor cuts each video from")
    take_seconds: float = Field(30.0, ge=10.0, description="length of a raw take, seconds")
    fps: float = Field(16.0, gt=8.0, le=60.0, description="frame rate of the footage (> 8 so TA can resample)")
    size: int = Field(32, ge=16, le=224, description="frame side in pixels (paper: 112)")
    actor_scale: float = Field(1.8, gt=0.0, description="actor height multiplier (closer shots)")
    clip_seconds: list[Annotated[float, Field(gt=0.0)]] = Field(
        default_factory=lambda: [4.0, 10.0], min_length=2, max_length=2, description="shot length range of the editor"
    )
    n_clips: list[Annotated[int, Field(ge=2)]] = Field(
        default_factory=lambda: [4, 6], min_length=2, max_length=2, description="shots per edited video"
    )
    editor_noise: Probability = Field(0.1, description="share of the editor's boundaries placed at random")
    test_fraction: float = Field(
        0.6, gt=0.0, lt=1.0, description="videos held out for testing (paper: 0.2; more at CPU scale, where scoring is cheap and training is not)"
    )
    val_fraction: float = Field(0.3, gt=0.0, lt=1.0, description="training videos used for early stopping")
    negatives_per_cut: float = Field(1.0, gt=0.0, description="negative clips per detected cut")
    negative_distance_s: float = Field(2.0, ge=0.0, description="negatives keep this far from cuts (N of §6.4.1)")
    soft_per_cut: int = Field(1, ge=0, le=3, description="soft-labelled neighbours (0.5/0.25/0.125) per cut")
    flow_method: Literal["farneback", "dis"] = "farneback"
    width: float = Field(0.25, gt=0.0, le=1.0, description="R3D-18 width multiplier (paper: 1)")
    stem_pool: bool = Field(True, description="max-pool after the R3D stem, giving Fig. 6.2's feature-map sizes")
    rgb_input: Literal["pixels", "differences"] = Field(
        "differences", description="RGB as pixel values (§6.4.1) or as the first frame and frame-to-frame differences"
    )
    mask_input: Literal["labels", "differences"] = Field(
        "differences", description="projected labels per frame (§6.4.1) or as the first frame and frame-to-frame differences"
    )
    seeds: Seeds = 2
    workers: int = Field(
        0, ge=0, description="processes training Table 6.1's models side by side, one torch thread each; 0: one per CPU core"
    )
    epochs: int = Field(6, ge=1, description="epoch budget; the learning rate warms up over the first and decays to 0 at the last")
    patience: int = Field(3, ge=1, description="early stopping patience (§6.4.3)")
    batch_size: int = Field(16, ge=2)
    lr: float = Field(0.001, gt=0.0, description="peak learning rate (paper: SGD at 0.1)")
    momentum: float = Field(0.9, ge=0.0, lt=1.0, description="SGD momentum, or AdamW's first beta")
    optimizer: Literal["sgd", "adamw"] = Field("adamw", description="§6.4.3's SGD with momentum, or AdamW (the CPU profiles)")
    temperature: float = Field(0.07, gt=0.0, description="τ of Eq. (6.1)")
    projection_dim: int = Field(64, ge=2, description="width of the contrastive projection head")
    curriculum: list[Annotated[int, Field(ge=1)]] = Field(
        default_factory=lambda: [1, 2, 4], max_length=3, description="epochs at which Fig. 6.3's sampling gets harder"
    )
    n_raw_takes: int = Field(6, ge=1, description="held-out raw takes for the agreement study (§6.5.3)")
    peak: Probability = Field(0.9, description="a predicted peak is a local maximum above this")
    valley: Probability = Field(0.1, description="a predicted valley is a local minimum below this")
    n_pairs: int = Field(20, ge=1, description="pairs per task and raw take")
    stride: int = Field(2, ge=1, description="score every n-th window of a curve")
    min_gap_s: float = Field(1.0, ge=0.0, description="minimum gap between suggested cut points, seconds")

    @field_validator("curriculum")
    @classmethod
    def _increasing(cls, v: list[int]) -> list[int]:
        if any(b <= a for a, b in zip(v, v[1:])):
            raise ValueError("must be strictly increasing epochs")
        return v

    @model_validator(mode="after")
    def _ordered_ranges(self) -> Ch6CutsParams:
        if self.clip_seconds[0] > self.clip_seconds[1]:
            raise ValueError(f"clip_seconds must be [shortest, longest], got {self.clip_seconds}")
        if self.n_clips[0] > self.n_clips[1]:
            raise ValueError(f"n_clips must be [fewest, most], got {self.n_clips}")
        if self.clip_seconds[1] * self.n_clips[0] > self.take_seconds * self.takes_per_video:
            raise ValueError("takes are too short for the shots the editor must cut")
        if self.valley >= self.peak:
            raise ValueError(f"valley ({self.valley}) must be below peak ({self.peak})")
        return self


# Builders: the one place where a Chapter 6 parameter becomes a setting of the library.
# The library's settings classes carry no default for these fields. The method imports
# sit inside the builders so that validating parameters (config, the CLIs) loads no torch.


def cut_train_settings(params: Ch6CutsParams) -> CutTrainSettings:
    """The optimisation every row of Table 6.1 shares (§6.4.3): R3D-18 ``width``, ``stem_pool``, ``rgb_input``
    and ``mask_input``, SGD (``lr``, ``momentum``, ``batch_size``), ``epochs`` with early stopping after ``patience``, Eq. (6.1)'s ``temperature`` and
    ``projection_dim``, Fig. 6.3's ``curriculum`` and the ``seed``."""
    from semstruct.methods.cuts.table import CutTrainSettings

    return CutTrainSettings(
        width=params.width,
        stem_pool=params.stem_pool,
        rgb_input=params.rgb_input,
        mask_input=params.mask_input,
        epochs=params.epochs,
        lr=params.lr,
        momentum=params.momentum,
        optimizer=params.optimizer,
        batch_size=params.batch_size,
        patience=params.patience,
        temperature=params.temperature,
        projection_dim=params.projection_dim,
        curriculum=tuple(params.curriculum),
        seed=params.seed,
    )


def seed_settings(params: Ch6CutsParams) -> list[CutTrainSettings]:
    """:func:`cut_train_settings` once per training of Table 6.1: ``seeds`` of them, with seeds ``seed``, ``seed + 1``, …"""
    from dataclasses import replace

    first = cut_train_settings(params)
    return [replace(first, seed=seed) for seed in training_seeds(params)]


def row_workers(params: Ch6CutsParams) -> int:
    """Processes that train Table 6.1's models at once: ``workers``, or with 0 one per CPU core this
    process may use (each trains with one torch thread)."""
    import os

    if params.workers:
        return params.workers
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def clips(params: Ch6CutsParams, videos: Mapping[str, Any], names: Sequence[str], task: str, rng: np.random.Generator, **kw: Any) -> list[dict]:
    """Every clip of the videos ``names`` (keys of ``videos``) for ``task``, ``negatives_per_cut`` negatives per cut;
    ``kw`` goes to :func:`~semstruct.methods.cuts.dataset.task_clips`. Draws from ``rng`` video by video."""
    from semstruct.methods.cuts.dataset import task_clips

    return [c for n in names for c in task_clips(videos[n], task, rng, negatives_per_cut=params.negatives_per_cut, **kw)]


def clip_sets(
    params: Ch6CutsParams, videos: Mapping[str, Any], fit: Sequence[str], val: Sequence[str], test: Sequence[str], rng: np.random.Generator
) -> ClipSets:
    """§6.4.1's clips per task: soft-labelled fit clips (``soft_per_cut``), validation, train-evaluation and test
    clips, negatives ``negative_distance_s`` from cuts, and Fig. 6.3's negative pools per difficulty."""
    from semstruct.methods.cuts.table import TASKS, ClipSets
    from semstruct.methods.cuts.training import MIN_DISTANCE_S

    far = params.negative_distance_s
    sets = ClipSets(fit={}, val={}, train_eval={}, test={}, negatives={})
    for task in TASKS:
        sets.fit[task] = clips(params, videos, fit, task, rng, min_distance_s=far, soft_per_cut=params.soft_per_cut, keep_source=True)
        sets.val[task] = clips(params, videos, val, task, rng, min_distance_s=far, keep_source=True)
        sets.train_eval[task] = clips(params, videos, fit, task, rng, min_distance_s=far)
        sets.test[task] = clips(params, videos, test, task, rng, min_distance_s=far)
        sets.negatives[task] = {
            d: clips(params, videos, fit, task, rng, min_distance_s=s, keep_source=True, only_negatives=True) for d, s in MIN_DISTANCE_S.items()
        }
    return sets
