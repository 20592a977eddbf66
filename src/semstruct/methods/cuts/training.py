"""Training of the cut classifier (§6.4.1–§6.4.3): cross-entropy, supervised contrastive, curriculum.

* :class:`CutModel` wires Fig. 6.2: optional :class:`MaskProjection` of the Mask R-CNN
  labels, concatenation with RGB and flow, and a 3D ResNet-18.
* :func:`train_classifier` is the cross-entropy baseline of §6.4.1 (soft labels, SGD with
  momentum at learning rate 0.1, early stopping after 3 epochs without a lower validation
  loss, restoring the best weights; §6.4.3).
* :func:`train_contrastive` is the supervised contrastive training of §6.4.2 (Eq. (6.1))
  with optional temporal augmentation (§6.4.3, Fig. 6.4), followed by a linear classifier
  on the frozen embedding.
* :func:`curriculum` gives the sampling difficulty of Fig. 6.3 for an epoch.

Clips are plain dicts as built by :func:`semstruct.methods.cuts.features.make_clip`:
``"rgb" [3, T, H, W]``, ``"flow" [2, T, H, W]``, ``"labels" [T, H, W]`` (the modalities
the model uses), ``"target"`` (soft probability of the positive class) and, for temporal
augmentation, ``"source"`` (the same modalities at every source frame of the window).
"""

from __future__ import annotations

import bisect
import copy
import dataclasses
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn
from semstruct.core.progress import tqdm

from semstruct.methods.cuts.clip_sampling import random_frame_rate
from semstruct.methods.cuts.features import (
    CHANNELS,
    DENSE_CHANNELS,
    MASK_INPUTS,
    MASK_OUT_CHANNELS,
    N_COCO_CLASSES,
    RGB_INPUTS,
    assemble_inputs,
    canonical_channels,
    collate,
    expand_source,
    frame_differences,
    input_channels,
    to_device,
)
from semstruct.nn.losses import soft_cross_entropy, supcon_loss
from semstruct.nn.r3d import R3D18, MaskProjection, ProjectionHead
from semstruct.nn.training_run import TrainingRun

__all__ = [
    "DIFFICULTIES",
    "MIN_DISTANCE_S",
    "CutModel",
    "TrainHistory",
    "ContrastiveHistory",
    "accuracy",
    "correctness",
    "train_classifier",
    "train_contrastive",
    "curriculum",
    "lr_factor",
    "make_optimizer",
    "OPTIMIZERS",
]

Clip = dict
ClipSource = Sequence[Clip] | Callable[[int], Sequence[Clip]]

DIFFICULTIES = ("easy", "medium", "hard", "very_hard")
"""The sampling schemes of Fig. 6.3, in curriculum order."""

MIN_DISTANCE_S = {"easy": 4.0, "medium": 2.0, "hard": 1.0, "very_hard": 0.25}
"""Minimum distance in seconds of a negative clip's boundaries to any cut, per difficulty.

Fig. 6.3 moves the negative ever closer to the anchor (a clip starting at a cut): from
another video (easy), to another shot of the same video (medium), into the anchor's shot
(hard) and right next to the anchor (very hard). Within one edited video this is the
distance a negative keeps from cuts, the ``min_distance_s`` of
:func:`semstruct.methods.cuts.clip_sampling.sample_clips`: 2 s (the clip length) is the §6.4.1
default, twice that keeps negatives deep inside shots, and 0.25 s (2 frames at 8 fps)
makes them nearly indistinguishable from positives. Fig. 6.3's other change, drawing
the positive from another video, needs no scheme here: Eq. (6.1) already treats every
positive in the batch as the anchor's positive.
"""

# Light photometric jitter applied to every contrastive view: gain and offset ranges.
_JITTER_GAIN = 0.1
_JITTER_OFFSET = 0.05
# Soft targets at or above this count as positives for accuracy and contrastive labels.
_POSITIVE_THRESHOLD = 0.5


class CutModel(nn.Module):
    """The cut classifier of Fig. 6.2 over a selection of input modalities (§6.4.1).

    ``channels`` picks from ``("rgb", "flow", "mask")`` (the ablations of Table 6.1). The
    mask labels go through a :class:`MaskProjection` (81 classes → 3 channels), then RGB,
    flow and projected mask are concatenated, in that order, into the
    ``3·rgb + 2·flow + 3·mask`` input channels of an :class:`R3D18` (8 for all three).
    ``rgb_input`` is how the RGB frames enter (:data:`~semstruct.methods.cuts.features.RGB_INPUTS`):
    pixel values, or the first frame and the frame-to-frame differences after it; ``mask_input``
    (:data:`~semstruct.methods.cuts.features.MASK_INPUTS`) the same for the projected labels.

    Shapes:
        ``forward``: dict batch (``"rgb" [B, 3, T, H, W]``, ``"flow" [B, 2, T, H, W]``,
        ``"labels" [B, T, H, W]``, as selected) ``→ [B, n_outputs]`` logits.
        ``embed``: the same batch ``→ [B, feat_dim]`` pooled features.
    """

    def __init__(
        self,
        channels: Sequence[str] = CHANNELS,
        *,
        width: float = 1.0,
        n_outputs: int = 2,
        n_classes: int = N_COCO_CLASSES,
        stem_pool: bool = False,
        rgb_input: str = "pixels",
        mask_input: str = "labels",
    ) -> None:
        super().__init__()
        if rgb_input not in RGB_INPUTS:
            raise ValueError(f"rgb_input must be one of {RGB_INPUTS}, got {rgb_input!r}")
        if mask_input not in MASK_INPUTS:
            raise ValueError(f"mask_input must be one of {MASK_INPUTS}, got {mask_input!r}")
        self.channels = canonical_channels(channels)
        self.rgb_input = rgb_input
        self.mask_input = mask_input
        self.mask_projection = None
        if "mask" in self.channels:
            self.mask_projection = MaskProjection(n_classes, MASK_OUT_CHANNELS)
            # Unit-variance columns: the projected labels enter at the scale of the standardised RGB and flow.
            nn.init.normal_(self.mask_projection.conv.weight)
            nn.init.zeros_(self.mask_projection.conv.bias)
        n_dense = sum(DENSE_CHANNELS[c] for c in self.channels if c in DENSE_CHANNELS)
        # Per-channel standardisation of RGB and flow, set from training clips by fit_input_normalization;
        # with RGB differences the first frame (pixel values) has statistics of its own.
        self.register_buffer("dense_mean", torch.zeros(n_dense))
        self.register_buffer("dense_std", torch.ones(n_dense))
        self.register_buffer("first_frame_mean", torch.zeros(DENSE_CHANNELS["rgb"]))
        self.register_buffer("first_frame_std", torch.ones(DENSE_CHANNELS["rgb"]))
        # with label differences, the scale of the projected changes (one pixel in a hundred changes label).
        self.register_buffer("mask_change_std", torch.ones(()))
        self.r3d = R3D18(in_channels=input_channels(self.channels), width=width, n_outputs=n_outputs, stem_pool=stem_pool)

    @property
    def _split_first_frame(self) -> bool:
        return self.rgb_input == "differences" and "rgb" in self.channels

    @property
    def _mask_differences(self) -> bool:
        return self.mask_input == "differences" and self.mask_projection is not None

    @torch.no_grad()
    def fit_input_normalization(self, clips: Sequence[Clip], *, max_clips: int = 256) -> None:
        """Set the per-channel mean and standard deviation of the RGB and flow input from clips.

        RGB lies in [0, 1] while flow is a fraction of a pixel per frame at small frame
        sizes; concatenated raw, RGB would dominate the first convolution (Fig. 6.2), so
        each dense channel is standardised with statistics of (the first ``max_clips`` of)
        the training clips, as image models normalise with dataset statistics. With RGB
        differences, the differences and the first frame (pixel values, some ten times
        larger) are standardised separately. With label differences, the projected changes
        are divided by their standard deviation under the projection's initial weights (the
        projection is learned, so only their scale is fixed, not their mean). The values are
        buffers, saved and loaded with the weights.
        """
        if not clips:
            return
        parts = assemble_inputs(collate(list(clips[:max_clips])), self.channels, rgb_input=self.rgb_input)
        if self._mask_differences:
            changes = frame_differences(self.mask_projection(parts.labels))[:, :, 1:]
            if changes.shape[2]:
                self.mask_change_std.copy_(changes.std().clamp(min=1e-6))
        if parts.dense is None:
            return
        dense = parts.dense
        self.dense_mean.copy_(dense.mean(dim=(0, 2, 3, 4)))
        self.dense_std.copy_(dense.std(dim=(0, 2, 3, 4)).clamp(min=1e-6))
        if self._split_first_frame:
            first, changes = dense[:, : DENSE_CHANNELS["rgb"], 0], dense[:, : DENSE_CHANNELS["rgb"], 1:]
            self.first_frame_mean.copy_(first.mean(dim=(0, 2, 3)))
            self.first_frame_std.copy_(first.std(dim=(0, 2, 3)).clamp(min=1e-6))
            if changes.shape[2]:
                self.dense_mean[: DENSE_CHANNELS["rgb"]] = changes.mean(dim=(0, 2, 3, 4))
                self.dense_std[: DENSE_CHANNELS["rgb"]] = changes.std(dim=(0, 2, 3, 4)).clamp(min=1e-6)

    def inputs(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The concatenated network input ``[B, C, T, H, W]`` of Fig. 6.2 (RGB and flow standardised, then the projected labels)."""
        parts = assemble_inputs(batch, self.channels, rgb_input=self.rgb_input)
        tensors = []
        if parts.dense is not None:
            dense = (parts.dense - self.dense_mean[:, None, None, None]) / self.dense_std[:, None, None, None]
            if self._split_first_frame:
                n_rgb = DENSE_CHANNELS["rgb"]
                first = (parts.dense[:, :n_rgb, :1] - self.first_frame_mean[:, None, None, None]) / self.first_frame_std[:, None, None, None]
                dense = torch.cat([torch.cat([first, dense[:, :n_rgb, 1:]], dim=2), dense[:, n_rgb:]], dim=1)
            tensors.append(dense)
        if self.mask_projection is not None:
            mask = self.mask_projection(parts.labels)
            if self._mask_differences:
                changes = frame_differences(mask)
                mask = torch.cat([changes[:, :, :1], changes[:, :, 1:] / self.mask_change_std], dim=2)
            tensors.append(mask)
        return torch.cat(tensors, dim=1)

    def embed(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.r3d.embed(self.inputs(batch))

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.r3d.fc(self.embed(batch))


@dataclass
class TrainHistory:
    """Per-epoch losses and accuracies of a supervised run, and the epoch whose weights were kept."""

    train_loss: list[float] = field(default_factory=list)
    train_acc: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    val_acc: list[float] = field(default_factory=list)
    best_epoch: int = -1


@dataclass
class ContrastiveHistory:
    """Per-epoch SupCon losses (Eq. (6.1)), the kept epoch, and the linear classifier's history."""

    train_loss: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    best_epoch: int = -1
    probe: TrainHistory = field(default_factory=TrainHistory)


def curriculum(epoch: int, schedule: Sequence[int]) -> str:
    """Sampling difficulty of Fig. 6.3 at ``epoch`` (0-based) for a curriculum ``schedule``.

    ``schedule`` lists the (strictly increasing, at most 3) epochs at which the difficulty
    steps up: with ``[2, 4, 6]`` epochs 0–1 are "easy", 2–3 "medium", 4–5 "hard" and 6 on
    "very_hard". Fewer boundaries stop the curriculum earlier (``[]`` stays "easy").
    Look up the negatives' distance to cuts in :data:`MIN_DISTANCE_S`.
    """
    schedule = list(schedule)
    if len(schedule) > len(DIFFICULTIES) - 1 or any(b >= a for b, a in zip(schedule, schedule[1:])):
        raise ValueError(f"schedule must hold at most 3 strictly increasing epochs, got {schedule}")
    if epoch < 0:
        raise ValueError(f"epoch must be non-negative, got {epoch}")
    return DIFFICULTIES[bisect.bisect_right(schedule, epoch)]


def _batches(n: int, batch_size: int, generator: torch.Generator | None) -> Iterator[list[int]]:
    order = torch.randperm(n, generator=generator) if generator is not None else torch.arange(n)
    for i in range(0, n, batch_size):
        yield order[i : i + batch_size].tolist()


def _target_probs(target: torch.Tensor) -> torch.Tensor:
    """``[B]`` positive-class probabilities → ``[B, 2]`` (negative, positive) distributions;
    ``[B, K]`` class distributions (the 3-way model) pass through."""
    return target if target.ndim == 2 else torch.stack([1 - target, target], dim=1)


def _is_positive(target: torch.Tensor) -> torch.Tensor:
    return target >= _POSITIVE_THRESHOLD


def _correct(logits: torch.Tensor, target: torch.Tensor, positive_class: int) -> int:
    """Correct predictions in a batch. Binary targets ``[B]``: the clip is predicted positive
    when the argmax is ``positive_class`` and is positive when its target is at least 0.5.
    Distributions ``[B, K]``: the argmax of the logits must equal that of the target."""
    predicted = logits.argmax(1)
    if target.ndim == 2:
        return int((predicted == target.argmax(1)).sum())
    return int(((predicted == positive_class) == _is_positive(target)).sum())


@torch.no_grad()
def _embed_clips(model: CutModel, clips: Sequence[Clip], batch_size: int) -> list[dict]:
    """``{"features" [feat_dim], "target"}`` per clip from the frozen backbone in eval mode."""
    model.eval()
    device = next(model.parameters()).device
    items: list[dict] = []
    for idx in _batches(len(clips), batch_size, None):
        features = model.embed(to_device(collate([clips[i] for i in idx]), device)).cpu()
        items += [{"features": f, "target": clips[i]["target"]} for f, i in zip(features, idx)]
    return items


@torch.no_grad()
def _evaluate(
    logits_fn: Callable, model: CutModel, items: Sequence[dict], batch_size: int, positive_class: int = 1
) -> tuple[float, float]:
    """Mean soft cross-entropy and accuracy (see :func:`_correct`) of ``logits_fn`` over ``items``, in eval mode."""
    model.eval()
    device = next(model.parameters()).device
    loss_sum, correct = 0.0, 0
    for idx in _batches(len(items), batch_size, None):
        batch = to_device(collate([items[i] for i in idx]), device)
        logits = logits_fn(batch)
        target = batch["target"]
        probs = _target_probs(target)
        # A 3-way model scored on a binary task has no matching loss, only an accuracy.
        if probs.shape[1] == logits.shape[1]:
            loss_sum += soft_cross_entropy(logits, probs).item() * len(idx)
        correct += _correct(logits, target, positive_class)
    return loss_sum / len(items), correct / len(items)


@torch.no_grad()
def correctness(model: CutModel, clips: Sequence[Clip], *, batch_size: int = 16, positive_class: int = 1) -> np.ndarray:
    """Per-clip correctness ``(len(clips),) bool`` of ``model`` (eval mode): the predicted class
    (argmax of the logits) matches the target, a clip counting as positive when its soft
    target is at least 0.5. See :func:`accuracy` for ``positive_class``."""
    model.eval()
    device = next(model.parameters()).device
    out = np.zeros(len(clips), bool)
    for idx in _batches(len(clips), batch_size, None):
        batch = to_device(collate([clips[i] for i in idx]), device)
        logits, target = model(batch), batch["target"]
        predicted = logits.argmax(1)
        hit = predicted == target.argmax(1) if target.ndim == 2 else (predicted == positive_class) == _is_positive(target)
        out[idx] = hit.cpu().numpy()
    return out


def accuracy(model: CutModel, clips: Sequence[Clip], *, batch_size: int = 16, positive_class: int = 1) -> float:
    """Fraction of ``clips`` whose predicted class (argmax of the logits, eval mode) matches
    the target, a clip counting as positive when its soft target is at least 0.5 (Table 6.1).

    For a 3-way model scored on one binary task, ``positive_class`` is that task's logit
    (:data:`semstruct.methods.cuts.dataset.THREE_WAY_CLASSES`): the clip is predicted
    positive when that class wins the argmax.
    """
    return _evaluate(model, model, clips, batch_size, positive_class)[1]


def _early_stopping_step(val_loss: float, best: float, wait: int) -> tuple[bool, int]:
    """(improved, epochs without improvement) after an epoch (§6.4.3)."""
    return (True, 0) if val_loss < best else (False, wait + 1)


def lr_factor(step: int, total_steps: int, warmup_steps: int) -> float:
    """Learning-rate multiplier at optimiser ``step`` (0-based) of ``total_steps``: a linear warm-up
    over ``warmup_steps``, then a half-cosine decay to zero at ``total_steps``.

    From scratch, a batch-normalised 3D ResNet takes the full rate badly in its first
    steps (eval-mode losses in the hundreds while the running statistics chase the
    weights); the decay lets the last epochs settle, so early stopping compares the
    validation losses of converging weights instead of noisy ones.
    """
    if total_steps <= 0:
        return 1.0
    if step < warmup_steps:
        return (step + 1) / warmup_steps
    progress = (step - warmup_steps) / max(1, total_steps - warmup_steps)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


OPTIMIZERS = ("sgd", "adamw")
"""Optimisers of :func:`train_classifier` and :func:`train_contrastive`."""


def make_optimizer(name: str, params, *, lr: float, momentum: float) -> torch.optim.Optimizer:
    """SGD with momentum (§6.4.3) or AdamW (``betas=(momentum, 0.999)``, weight decay 0.01).

    §6.4.3 trains with SGD at learning rate 0.1 on 2.85 M clips. At a few hundred clips and
    a few hundred steps, SGD's fitting loss here stays at or above chance (0.75–0.9 at
    0.01 with momentum 0.9) and its eval-mode loss blows up at 0.05; AdamW's per-weight
    step sizes fit in the same steps, which is what the CPU profiles use.
    """
    params = list(params)
    if name == "sgd":
        return torch.optim.SGD(params, lr=lr, momentum=momentum)
    if name == "adamw":
        return torch.optim.AdamW(params, lr=lr, betas=(momentum, 0.999), weight_decay=0.01)
    raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {name!r}")


def _set_lr(optimizer: torch.optim.Optimizer, lr: float) -> None:
    for group in optimizer.param_groups:
        group["lr"] = lr


def train_classifier(
    model: CutModel,
    train_clips: Sequence[Clip],
    val_clips: Sequence[Clip],
    *,
    epochs: int,
    lr: float = 0.1,
    momentum: float = 0.9,
    optimizer: str = "sgd",
    batch_size: int = 8,
    patience: int = 3,
    seed: int = 0,
    linear_probe: bool = False,
    progress: bool = True,
) -> tuple[CutModel, TrainHistory]:
    """Cross-entropy training against soft labels with early stopping (§6.4.1, §6.4.3).

    Minimises :func:`soft_cross_entropy` between the logits and (1 − target, target) with
    SGD with momentum. After each epoch the validation loss is measured in eval mode;
    training stops once it has not decreased for ``patience`` epochs, and the weights of
    the epoch with the lowest validation loss are restored ("we then recovered the lowest
    validation loss weight"). ``train_acc`` is the accuracy of the training-mode
    predictions made during the epoch.

    With ``linear_probe=True`` only the final linear layer ``model.r3d.fc`` is trained on
    the frozen embedding, the classifier stage of :func:`train_contrastive`: the backbone
    embeds every clip once in eval mode (batch-norm statistics stay fixed) and the epochs
    run on the cached features.

    Returns the model (modified in place) and its :class:`TrainHistory`.
    """
    if not train_clips or not val_clips:
        raise ValueError("train_clips and val_clips must be non-empty")
    params = model.r3d.fc.parameters() if linear_probe else model.parameters()
    opt_name, optimizer = optimizer, make_optimizer(optimizer, params, lr=lr, momentum=momentum)
    generator = torch.Generator().manual_seed(seed)
    config = {"epochs": epochs, "lr": lr, "momentum": momentum, "optimizer": opt_name, "batch_size": batch_size, "patience": patience,
              "seed": seed, "linear_probe": linear_probe, "rgb_input": model.rgb_input,
              "mask_input": model.mask_input}
    # The key takes the weights before the input statistics are fitted and the clips before the
    # probe embeds them: both are float reductions whose last bits follow the thread count.
    run = TrainingRun("cut_probe" if linear_probe else "cut_xe", config, (train_clips, val_clips), code=__name__)
    run.track(modules={"model": model}, optimizers={"sgd": optimizer}, generators={"batches": generator})
    status, last_epoch, saved = run.restore()
    history = TrainHistory(**saved["history"]) if saved else TrainHistory()
    if status == "finished":
        return model, history
    if not linear_probe and status == "fresh":
        model.fit_input_normalization(train_clips)
    if linear_probe:
        train_clips = _embed_clips(model, train_clips, batch_size)
        val_clips = _embed_clips(model, val_clips, batch_size)
        logits_fn: Callable = lambda batch: model.r3d.fc(batch["features"])  # noqa: E731
    else:
        logits_fn = model
    best_loss, wait = (saved["best_loss"], saved["wait"]) if saved else (float("inf"), 0)
    best_state = saved["best_state"] if saved else copy.deepcopy(model.state_dict())
    trained = run.distributed(model.r3d.fc if linear_probe else model)
    forward: Callable = (lambda batch: trained(batch["features"])) if linear_probe else trained  # noqa: E731
    device = run.device
    bar = tqdm(range(last_epoch + 1, epochs), desc="probe" if linear_probe else "xe", disable=not progress, leave=False)
    steps_per_epoch = math.ceil(len(train_clips) / batch_size)
    for epoch in bar:
        model.eval() if linear_probe else model.train()
        loss_sum, correct = 0.0, 0
        for k, idx in enumerate(_batches(len(train_clips), batch_size, generator)):
            _set_lr(optimizer, lr * lr_factor(epoch * steps_per_epoch + k, epochs * steps_per_epoch, steps_per_epoch))
            mine = idx[run.shard(len(idx))]
            batch = to_device(collate([train_clips[i] for i in mine]), device)
            with run.autocast():
                logits = forward(batch).float()
                loss = soft_cross_entropy(logits, _target_probs(batch["target"]))
            run.step(loss * run.weight(len(idx)), optimizer)
            loss_sum += run.total(loss.item() * len(mine))
            correct += int(run.total(_correct(logits.detach(), batch["target"], 1)))
        val_loss, val_acc = _evaluate(logits_fn, model, val_clips, batch_size)
        history.train_loss.append(loss_sum / len(train_clips))
        history.train_acc.append(correct / len(train_clips))
        history.val_loss.append(val_loss)
        history.val_acc.append(val_acc)
        bar.set_postfix(train_loss=history.train_loss[-1], val_loss=val_loss, val_acc=val_acc)
        improved, wait = _early_stopping_step(val_loss, best_loss, wait)
        if improved:
            best_loss, history.best_epoch, best_state = val_loss, epoch, copy.deepcopy(model.state_dict())
        stop = not improved and wait >= patience
        saved = {"history": dataclasses.asdict(history), "best_loss": best_loss, "wait": wait, "best_state": best_state}
        if not stop:
            run.checkpoint(epoch, saved)
        else:
            break
    model.load_state_dict(best_state)
    run.finish(epochs - 1, {"history": dataclasses.asdict(history)})
    return model, history


def _jitter(rgb: torch.Tensor, rng: np.random.Generator) -> torch.Tensor:
    gain = 1 + rng.uniform(-_JITTER_GAIN, _JITTER_GAIN)
    offset = rng.uniform(-_JITTER_OFFSET, _JITTER_OFFSET)
    return (rgb * gain + offset).clamp(0, 1)


def _resample(source: dict[str, torch.Tensor], indices: np.ndarray) -> dict[str, torch.Tensor]:
    """Take frames ``indices`` of a clip's source window (time is axis 1 of rgb/flow, 0 of labels)."""
    idx = torch.as_tensor(indices)
    return expand_source({k: v.index_select(0 if k == "labels" else 1, idx) for k, v in source.items()})


def _view(clip: Clip, rng: np.random.Generator, resample: bool) -> dict[str, torch.Tensor]:
    """One augmented view of a clip: optional randomized frame rate (§6.4.3), then photometric jitter."""
    if resample:
        if "source" not in clip:
            raise KeyError("temporal augmentation needs clips made with make_clip(..., keep_source=True)")
        n_out = next(v for k, v in clip.items() if k in ("rgb", "flow", "labels")).shape[-3]
        n_src = next(iter(clip["source"].values())).shape[-3]
        view = _resample(clip["source"], random_frame_rate(n_src, n_out, rng=rng))
    else:
        view = {k: v for k, v in clip.items() if k in ("rgb", "flow", "labels")}
    if "rgb" in view:
        view["rgb"] = _jitter(view["rgb"], rng)
    return view


class _Projection(nn.Module):
    """Backbone embedding then projection head: the module DDP wraps for SupCon training."""

    def __init__(self, model: CutModel, head: ProjectionHead) -> None:
        super().__init__()
        self.model, self.head = model, head

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.head(self.model.embed(batch))


def _supcon_batch(
    project: nn.Module,
    clips: list[Clip],
    rng: np.random.Generator,
    temporal_augmentation: bool,
    temperature: float,
    run: TrainingRun | None = None,
) -> torch.Tensor:
    """Eq. (6.1) over two views per clip: the clip's own frames and, with TA, a resampled window.

    ``project`` maps a collated batch to projections (:class:`_Projection`, maybe in DDP).
    With a ``run`` of several processes each rank projects its shard of the clips and the
    projections of every rank are gathered with their gradients before the loss, so the
    loss sees the whole batch's positives and negatives.
    """
    first = [_view(c, rng, resample=False) for c in clips]
    second = [_view(c, rng, resample=temporal_augmentation) for c in clips]
    labels = _is_positive(torch.tensor([float(c["target"]) for c in clips])).long()
    world = 1 if run is None else run.world_size
    mine = slice(0, len(clips)) if world == 1 else run.shard(len(clips))
    device = next(project.parameters()).device
    # Both views go through the network together so batch norm sees one batch.
    z = project(to_device(collate(first[mine] + second[mine]), device))
    k = mine.stop - mine.start
    features = torch.stack([z[:k], z[k:]], dim=1)  # [B, 2, dim]
    if world > 1:
        from torch.distributed.nn.functional import all_gather

        features = torch.cat(all_gather(features))  # every rank's shard in rank order: the global batch
    return supcon_loss(features, labels.to(device), temperature=temperature)


@torch.no_grad()
def _supcon_eval(
    project: nn.Module,
    clips: Sequence[Clip],
    batch_size: int,
    seed: int,
    temporal_augmentation: bool,
    temperature: float,
) -> float:
    """Mean validation SupCon loss (Eq. (6.1)) in eval mode."""
    project.eval()
    # The same views every epoch, so validation losses are comparable across epochs.
    rng = np.random.default_rng(seed)
    total = 0.0
    for idx in _batches(len(clips), batch_size, None):
        batch = [clips[i] for i in idx]
        total += _supcon_batch(project, batch, rng, temporal_augmentation, temperature).item() * len(idx)
    return total / len(clips)


def _distinct_pools(clips_for: Callable[[int], Sequence[Clip]], epochs: int) -> list[Sequence[Clip]]:
    """The distinct clip lists a curriculum hands out over ``epochs`` (each hashed once for the key)."""
    pools: dict[tuple[int, ...], Sequence[Clip]] = {}
    for epoch in range(max(epochs, 1)):
        clips = clips_for(epoch)
        pools.setdefault(tuple(map(id, clips)), clips)
    return list(pools.values())


def train_contrastive(
    model: CutModel,
    train_clips: ClipSource,
    val_clips: Sequence[Clip],
    *,
    epochs: int,
    lr: float = 0.1,
    momentum: float = 0.9,
    optimizer: str = "sgd",
    batch_size: int = 8,
    patience: int = 3,
    seed: int = 0,
    temperature: float = 0.07,
    projection_dim: int = 128,
    temporal_augmentation: bool = True,
    probe_epochs: int | None = None,
    progress: bool = True,
) -> tuple[CutModel, ContrastiveHistory]:
    """Supervised contrastive training (§6.4.2, Eq. (6.1)), then a linear classifier.

    Stage 1: the backbone (mask projection and R3D-18 body) and a :class:`ProjectionHead`
    minimise :func:`supcon_loss` on the L2-normalised projections of ``model.embed`` with
    two views per clip, labels = target ≥ 0.5. View 1 is the clip as sampled (frame
    rounding); view 2 is, with ``temporal_augmentation``, the randomized frame-rate
    conversion of §6.4.3 (Fig. 6.4) of the clip's 2-second source window
    (``clip["source"]``), and without it the same frames as view 1. Both views get an
    independent light photometric jitter (gain 1 ± 0.1, offset ± 0.05 on RGB), so the
    augmentation ablation of Table 6.1 differs only in the frame sampling. SGD with
    momentum; early stopping on the validation SupCon loss as in :func:`train_classifier`,
    restoring the best backbone. The projection head is discarded afterwards.

    Stage 2: :func:`train_classifier` with ``linear_probe=True`` trains ``model.r3d.fc``
    with cross-entropy on the frozen embedding for ``probe_epochs`` (default ``epochs``).

    ``train_clips`` is a list of clips or a function ``epoch → clips``, so that negatives
    can be re-sampled per epoch by the :func:`curriculum` of Fig. 6.3; the probe uses the
    clips of the last contrastive epoch.

    Returns the model (modified in place) and its :class:`ContrastiveHistory`.
    """
    clips_for: Callable[[int], Sequence[Clip]] = train_clips if callable(train_clips) else (lambda _: train_clips)
    head = ProjectionHead(model.r3d.feat_dim, projection_dim)
    params = [p for name, p in model.named_parameters() if not name.startswith("r3d.fc.")]
    opt_name, optimizer = optimizer, make_optimizer(optimizer, [*params, *head.parameters()], lr=lr, momentum=momentum)
    generator = torch.Generator().manual_seed(seed)
    rng = np.random.default_rng(seed)
    config = {"epochs": epochs, "lr": lr, "momentum": momentum, "optimizer": opt_name, "batch_size": batch_size, "patience": patience, "seed": seed,
              "temperature": temperature, "projection_dim": projection_dim, "temporal_augmentation": temporal_augmentation,
              "rgb_input": model.rgb_input, "mask_input": model.mask_input}
    run = TrainingRun("cut_supcon", config, (_distinct_pools(clips_for, epochs), val_clips), code=__name__)
    run.track(modules={"model": model, "head": head}, optimizers={"sgd": optimizer}, generators={"batches": generator},
              numpy_rngs={"views": rng})
    status, last_epoch, saved = run.restore()
    history = _contrastive_history(saved["history"]) if saved else ContrastiveHistory()
    if status == "fresh":  # after the key: see train_classifier
        model.fit_input_normalization(clips_for(0))
    if status == "finished":
        clips = clips_for(max(last_epoch, 0))
    else:
        last_epoch, clips = _fit_contrastive(run, model, head, optimizer, generator, rng, clips_for, val_clips, history, saved,
                                      epochs=epochs, batch_size=batch_size, lr=lr, patience=patience, seed=seed,
                                      temporal_augmentation=temporal_augmentation, temperature=temperature,
                                      progress=progress, start=last_epoch + 1)
        run.finish(last_epoch, {"history": dataclasses.asdict(history)})
    model, history.probe = train_classifier(
        model,
        clips,
        val_clips,
        epochs=epochs if probe_epochs is None else probe_epochs,
        lr=lr,
        momentum=momentum,
        optimizer=opt_name,
        batch_size=batch_size,
        patience=patience,
        seed=seed,
        linear_probe=True,
        progress=progress,
    )
    return model, history


def _contrastive_history(saved: dict) -> ContrastiveHistory:
    """A :class:`ContrastiveHistory` from its checkpointed ``dataclasses.asdict`` form."""
    return ContrastiveHistory(**{**saved, "probe": TrainHistory(**saved["probe"])})


def _fit_contrastive(run, model, head, optimizer, generator, rng, clips_for, val_clips, history, saved, *, epochs, batch_size, lr,
                     patience, seed, temporal_augmentation, temperature, progress, start) -> tuple[int, Sequence[Clip]]:
    """Epochs ``start …`` of :func:`train_contrastive`'s stage 1; restores the best backbone.

    Returns the last epoch run and its clips (the linear probe trains on them).
    """
    best_loss, wait = (saved["best_loss"], saved["wait"]) if saved else (float("inf"), 0)
    best_state = saved["best_state"] if saved else copy.deepcopy(model.state_dict())
    project = _Projection(model, head)
    trained = run.distributed(project, find_unused_parameters=True)  # r3d.fc: the classifier, not in the embedding
    last_epoch, clips = start - 1, clips_for(max(start - 1, 0))
    for epoch in tqdm(range(start, epochs), desc="supcon", disable=not progress, leave=False):
        clips = clips_for(epoch)
        project.train()
        loss_sum = 0.0
        steps_per_epoch = math.ceil(len(clips) / batch_size)
        for k, idx in enumerate(_batches(len(clips), batch_size, generator)):
            _set_lr(optimizer, lr * lr_factor(epoch * steps_per_epoch + k, epochs * steps_per_epoch, steps_per_epoch))
            with run.autocast():
                loss = _supcon_batch(trained, [clips[i] for i in idx], rng, temporal_augmentation, temperature, run)
            run.step(loss, optimizer)
            loss_sum += loss.item() * len(idx)
        val_loss = _supcon_eval(project, val_clips, batch_size, seed + 1, temporal_augmentation, temperature)
        history.train_loss.append(loss_sum / len(clips))
        history.val_loss.append(val_loss)
        last_epoch = epoch
        improved, wait = _early_stopping_step(val_loss, best_loss, wait)
        if improved:
            best_loss, history.best_epoch = val_loss, epoch
            best_state = copy.deepcopy(model.state_dict())
        elif wait >= patience:
            break
        state = {"history": dataclasses.asdict(history), "best_loss": best_loss, "wait": wait, "best_state": best_state}
        run.checkpoint(epoch, state)
    model.load_state_dict(best_state)
    return last_epoch, clips
