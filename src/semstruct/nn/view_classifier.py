"""In-domain view classifier: which side of which object an image shows (Ch. 4 evaluator stand-in).

§4.4 evaluates generated images and 3D objects with networks pretrained on real photos:
Inception-v3 features for FID and class probabilities for IS (§4.4.5), AlexNet features
for (A-)LPIPS (§4.4.4) and, for the Janus count (Table 4.2), a human looking for a second
face. None of those weights can be loaded here, so this small CNN, trained on renders of
the procedural objects (:mod:`semstruct.data.synth.objects`), stands in for all of them **in
the domain of those renders**: its category head gives the class probabilities of IS, its
penultimate features the embedding of FID, its convolutional stages the feature maps of
the LPIPS-style distance (:func:`semstruct.metrics.image_generation.perceptual_distance`),
and its azimuth head tells :func:`semstruct.methods.orientdream.janus.count_janus` where the object's
front is. Numbers computed with it are comparable between methods evaluated with the
same classifier, never with the dissertation's Inception/AlexNet values.

Azimuth is the camera's azimuth relative to the object's front, as
:func:`~semstruct.render.object_views.orbit_pose` defines it (0 = the front view, 90 =
the object's left side, 180 = its back), quantised into ``n_bins`` bins of
``360 / n_bins`` degrees with bin 0 centred on the front.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F
from torch import nn
from semstruct.core.progress import tqdm

from semstruct.nn.training_run import TrainingRun
from semstruct.types.procedural_object import CATEGORIES

__all__ = [
    "ViewClassifierConfig",
    "ConvEncoder",
    "ViewClassifier",
    "unit_images",
    "azimuth_bins",
    "bin_centres_deg",
    "train_view_classifier",
    "predict_views",
]


@dataclass(frozen=True, kw_only=True)
class ViewClassifierConfig:
    """Architecture and training settings of the view classifier.

    Attributes
    ----------
    n_bins : int
        Azimuth bins (8: 45° each, bin 0 centred on the front, ``[−22.5°, 22.5°)``).
    n_categories : int
        Classes of the category head (``len(CATEGORIES)``).
    channels : tuple of int
        Widths of the convolutional stages; each stage is two 3×3 conv + BatchNorm + ReLU
        layers followed by 2×2 max pooling, so an ``H × W`` image ends at
        ``H / 2^n × W / 2^n``.
    feature_dim : int
        Width of the penultimate layer (the FID / IS embedding).
    epochs, batch_size : int
        Passes over the training set and images per Adam step (shuffled each epoch).
    lr, weight_decay : float
        AdamW settings; ``lr`` is the peak of a one-cycle schedule (warm-up, then cosine
        decay), which converges in the few epochs these small sets afford.
    seed : int
        Seeds the initialisation and the batch order.
    """

    n_bins: int = 8
    n_categories: int = len(CATEGORIES)
    channels: tuple[int, ...] = (16, 32, 64)
    feature_dim: int = 128
    epochs: int
    batch_size: int = 64
    lr: float = 4e-3
    weight_decay: float = 1e-4
    seed: int

    def __post_init__(self) -> None:
        for name in ("n_bins", "n_categories", "feature_dim", "epochs", "batch_size"):
            _check_positive_int(getattr(self, name), f"ViewClassifierConfig.{name}")
        if self.n_bins < 2:
            raise ValueError(f"ViewClassifierConfig.n_bins must be at least 2, got {self.n_bins!r}")
        if not self.channels:
            raise ValueError("ViewClassifierConfig.channels must name at least one stage, got ()")
        for c in self.channels:
            _check_positive_int(c, "ViewClassifierConfig.channels entries")
        if not (np.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"ViewClassifierConfig.lr must be positive, got {self.lr!r}")
        if not (np.isfinite(self.weight_decay) and self.weight_decay >= 0):
            raise ValueError(f"ViewClassifierConfig.weight_decay must be non-negative, got {self.weight_decay!r}")


def _check_positive_int(value, name: str) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def unit_images(images) -> torch.Tensor:
    """Float32 images ``(N, 3, H, W)`` in ``[0, 1]`` from uint8 renders ``(N, H, W, 3 or 4)`` or floats ``(N, 3, H, W)``.

    uint8 input is scaled by 1/255 (alpha dropped: renders are already composited onto
    their background); float input must already lie in ``[0, 1]``.
    """
    if isinstance(images, np.ndarray) and images.dtype == np.uint8:
        if images.ndim != 4 or images.shape[-1] not in (3, 4):
            raise ValueError(f"uint8 images must have shape (N, H, W, 3 or 4), got {images.shape}")
        return torch.from_numpy(images[..., :3].astype(np.float32) / 255.0).permute(0, 3, 1, 2).contiguous()
    x = torch.as_tensor(images)
    if not x.is_floating_point() or x.ndim != 4 or x.shape[1] != 3:
        raise ValueError(f"images must be uint8 (N, H, W, 3 or 4) or floats (N, 3, H, W) in [0, 1], got {x.dtype} {tuple(x.shape)}")
    if x.numel() and (float(x.min()) < 0.0 or float(x.max()) > 1.0):
        raise ValueError(f"float images must lie in [0, 1], got [{float(x.min()):.3g}, {float(x.max()):.3g}]")
    return x.float()


def bin_centres_deg(n_bins: int) -> np.ndarray:
    """Centres ``(n_bins,)`` of the azimuth bins in degrees: ``k · 360 / n_bins`` (bin 0 on the front)."""
    n_bins = _check_positive_int(n_bins, "n_bins")
    return np.arange(n_bins) * (360.0 / n_bins)


def azimuth_bins(azimuth_deg, n_bins: int = 8) -> np.ndarray:
    """Bin index ``(N,)`` int64 of azimuths (degrees, any range): ``round(a · n_bins / 360) mod n_bins``.

    Bin ``k`` covers ``[k · w − w/2, k · w + w/2)``, ``w = 360 / n_bins``, so bin 0 is
    centred on the front view.
    """
    n_bins = _check_positive_int(n_bins, "n_bins")
    a = np.asarray(azimuth_deg, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError("azimuth_deg must be finite")
    return (np.floor(np.mod(a, 360.0) * n_bins / 360.0 + 0.5).astype(np.int64)) % n_bins


class ConvEncoder(nn.Module):
    """Convolutional stages and an MLP to a feature vector: ``(B, 3, H, W)`` in ``[0, 1]`` → ``(B, feature_dim)``.

    Each stage is (3×3 conv, BatchNorm, ReLU) × 2 then 2×2 max pooling. After the last
    stage an adaptive average pool to 2 × 2 keeps the coarse layout (where in the image
    the head or the tail is, which a global pool would lose) and works at any input size
    ``≥ 2^len(channels)``; a linear layer + ReLU gives the features. Inputs are mapped to
    ``[−1, 1]`` first. Also the image tower of
    :class:`~semstruct.nn.contrastive_clip.ContrastiveClip`.
    """

    def __init__(self, channels: Sequence[int] = (16, 32, 64), feature_dim: int = 128) -> None:
        super().__init__()
        stages, c_in = [], 3
        for c in channels:
            stages.append(
                nn.Sequential(
                    nn.Conv2d(c_in, c, 3, padding=1, bias=False), nn.BatchNorm2d(c), nn.ReLU(inplace=True),
                    nn.Conv2d(c, c, 3, padding=1, bias=False), nn.BatchNorm2d(c), nn.ReLU(inplace=True),
                )
            )
            c_in = c
        self.stages = nn.ModuleList(stages)
        self.head = nn.Sequential(nn.Flatten(), nn.Linear(4 * c_in, feature_dim), nn.ReLU(inplace=True))

    def stage_features(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Output of every stage before its pooling: ``[(B, C_l, H / 2^l, W / 2^l)]``, ``l = 0 … L − 1``."""
        h, out = 2.0 * x - 1.0, []
        for i, stage in enumerate(self.stages):
            h = stage(h if i == 0 else F.max_pool2d(h, 2))
            out.append(h)
        return out

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        last = F.max_pool2d(self.stage_features(x)[-1], 2)
        return self.head(F.adaptive_avg_pool2d(last, 2))


class ViewClassifier(nn.Module):
    """:class:`ConvEncoder` with an azimuth-bin head and a category head.

    Shapes: ``forward(x (B, 3, H, W) in [0, 1])`` → ``(azimuth logits (B, n_bins),
    category logits (B, n_categories), features (B, feature_dim))``.
    """

    def __init__(self, config: ViewClassifierConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = ConvEncoder(config.channels, config.feature_dim)
        self.azimuth_head = nn.Linear(config.feature_dim, config.n_bins)
        self.category_head = nn.Linear(config.feature_dim, config.n_categories)

    def conv_features(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Feature maps of the convolutional stages (the LPIPS layers), see :meth:`ConvEncoder.stage_features`; ``x`` moves to the model's device."""
        return self.encoder.stage_features(x.to(next(self.parameters()).device))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        features = self.encoder(x)
        return self.azimuth_head(features), self.category_head(features), features


def train_view_classifier(
    images,
    azimuths,
    categories,
    settings: ViewClassifierConfig,
    *,
    progress: bool = True,
) -> tuple[ViewClassifier, pd.DataFrame]:
    """Train a :class:`ViewClassifier` with the sum of the two heads' cross-entropies.

    Parameters
    ----------
    images : (N, H, W, 3 or 4) uint8 renders or (N, 3, H, W) floats in [0, 1]
    azimuths : (N,) float
        Camera azimuth of each image relative to the object's front, degrees.
    categories : (N,) int or str
        Category index into :data:`CATEGORIES` (or any ``0 … n_categories − 1`` labelling),
        or the category names.
    settings : ViewClassifierConfig
    progress : bool
        Show a tqdm bar over epochs.

    Returns
    -------
    model : ViewClassifier
        In eval mode.
    history : DataFrame
        One row per epoch: ``epoch``, ``loss`` (mean over the epoch's batches),
        ``azimuth_accuracy`` and ``category_accuracy`` (training batches, train mode) and
        ``seconds`` since the start.
    """
    x_all = unit_images(images)
    n = x_all.shape[0]
    bins = torch.from_numpy(azimuth_bins(np.asarray(azimuths, dtype=np.float64).reshape(-1), settings.n_bins))
    labels = _category_labels(categories, settings.n_categories)
    if n == 0 or len(bins) != n or len(labels) != n:
        raise ValueError(
            "need at least one image and one azimuth and category per image, "
            f"got {n} images, {len(bins)} azimuths, {len(labels)} categories"
        )

    torch.manual_seed(settings.seed)
    model = ViewClassifier(settings)
    opt = torch.optim.AdamW(model.parameters(), lr=settings.lr, weight_decay=settings.weight_decay)
    steps_per_epoch = -(-n // settings.batch_size)
    schedule = torch.optim.lr_scheduler.OneCycleLR(opt, settings.lr, total_steps=settings.epochs * steps_per_epoch)
    gen = torch.Generator().manual_seed(settings.seed)
    run = TrainingRun("view_classifier", settings, (x_all, bins, labels), code=__name__)
    run.track(modules={"model": model}, optimizers={"adamw": opt}, schedulers={"one_cycle": schedule}, generators={"batches": gen})
    status, last_epoch, saved = run.restore()
    rows = [tuple(r) for r in saved] if saved is not None else []
    if status != "finished":
        trained, device = run.distributed(model), run.device
        start = time.perf_counter() - (rows[-1][-1] if rows else 0.0)
        model.train()
        for epoch in tqdm(range(last_epoch + 1, settings.epochs), desc="view classifier", disable=not progress):
            order = torch.randperm(n, generator=gen)
            totals = np.zeros(3)
            for idx in order.split(settings.batch_size):
                mine = idx[run.shard(len(idx))]
                x, az_true, cat_true = x_all[mine].to(device), bins[mine].to(device), labels[mine].to(device)
                with run.autocast():
                    az_logits, cat_logits, _ = trained(x)
                    loss = F.cross_entropy(az_logits.float(), az_true) + F.cross_entropy(cat_logits.float(), cat_true)
                run.step(loss * run.weight(len(idx)), opt)
                schedule.step()
                totals += (
                    run.total(loss.item() * len(mine)),
                    run.total((az_logits.argmax(1) == az_true).sum().item()),
                    run.total((cat_logits.argmax(1) == cat_true).sum().item()),
                )
            rows.append((epoch, *(totals / n), time.perf_counter() - start))
            run.checkpoint(epoch, rows)
        run.finish(settings.epochs - 1, rows)
    model.eval()
    return model, pd.DataFrame(rows, columns=["epoch", "loss", "azimuth_accuracy", "category_accuracy", "seconds"])


def _category_labels(categories, n_categories: int) -> torch.Tensor:
    values = list(np.asarray(categories).reshape(-1))
    if values and isinstance(values[0], str):
        unknown = sorted({v for v in values if v not in CATEGORIES})
        if unknown:
            raise ValueError(f"categories must be names from {CATEGORIES} or integer labels, got unknown names {unknown}")
        labels = np.array([CATEGORIES.index(v) for v in values], dtype=np.int64)
    else:
        labels = np.asarray(values, dtype=np.int64)
    if labels.size and (labels.min() < 0 or labels.max() >= n_categories):
        raise ValueError(f"category labels must lie in [0, {n_categories}), got [{labels.min()}, {labels.max()}]")
    return torch.from_numpy(labels)


@torch.no_grad()
def predict_views(model: ViewClassifier, images, batch_size: int = 256) -> dict[str, np.ndarray]:
    """Azimuth and category predictions of a trained :class:`ViewClassifier`.

    Parameters
    ----------
    model : ViewClassifier
        Used in eval mode.
    images : (N, H, W, 3 or 4) uint8 or (N, 3, H, W) floats in [0, 1]
    batch_size : int

    Returns
    -------
    dict of arrays
        ``azimuth_probs`` (N, n_bins) softmax of the azimuth head; ``azimuth_deg`` (N,)
        in ``[0, 360)``, the circular mean ``arg Σ_k p_k e^{iθ_k}`` of the bin centres
        ``θ_k`` weighted by their probabilities (finer than the bin grid, and defined
        across the 0/360 seam); ``front_prob`` (N,) the probability of bin 0 (the front
        is in view); ``category_probs`` (N, n_categories); ``features`` (N, feature_dim),
        the penultimate layer (FID / IS embedding).
    """
    x_all = unit_images(images)
    _check_positive_int(batch_size, "batch_size")
    if len(x_all) == 0:
        raise ValueError("images must hold at least one image, got 0")
    model.eval()
    device = next(model.parameters()).device
    az, cat, feats = (torch.cat(parts).cpu() for parts in zip(*(model(x.to(device)) for x in x_all.split(batch_size))))
    az_probs = az.softmax(1).double().numpy()
    theta = np.radians(bin_centres_deg(model.config.n_bins))
    mean = np.mod(np.degrees(np.arctan2(az_probs @ np.sin(theta), az_probs @ np.cos(theta))), 360.0)
    return {
        "azimuth_probs": az_probs,
        "azimuth_deg": np.where(mean >= 360.0, 0.0, mean),  # np.mod(−1e−17, 360) is 360
        "front_prob": az_probs[:, 0],
        "category_probs": cat.softmax(1).double().numpy(),
        "features": feats.double().numpy(),
    }
