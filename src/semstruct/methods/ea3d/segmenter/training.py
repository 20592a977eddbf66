"""Training of the segmenter and the grounder in one loop: :class:`SegmenterSettings` and :func:`train_part_segmenter`.

Besides the prompted mask, every step also trains the segmenter's embeddings to group the
pixels of *every* part of each view (a prototype cross-entropy), so one prompt per view is
not the only signal: on one CPU thread this is what lets single clicks work after a minute
of training.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
from scipy import ndimage
from semstruct.core.progress import tqdm

from semstruct.methods.ea3d.segmenter._checks import _channels, _is_int, _positive_int
from semstruct.methods.ea3d.segmenter.images import _check_images, _resize_images, _resize_labels, _unit_images
from semstruct.methods.ea3d.segmenter.losses import _grouping_loss, _mask_loss
from semstruct.methods.ea3d.segmenter.networks import PartSegmenter, TextGrounder
from semstruct.nn.training_run import TrainingRun

__all__ = ["SegmenterSettings", "train_part_segmenter"]


@dataclass(frozen=True)
class SegmenterSettings:
    """Architecture and training settings of :func:`train_part_segmenter`.

    Attributes
    ----------
    steps : int
        AdamW steps; both networks step together. The default trains in about a minute
        on one CPU thread.
    batch_size : int
        Examples per step at ``image_size``; a step at size ``r`` takes
        ``round(batch_size · (image_size / r)²)`` examples, so every step sees the same
        number of pixels.
    lr, weight_decay : float
        AdamW settings; ``lr`` is the peak of a one-cycle schedule.
    image_size : int
        Reference resolution of ``batch_size`` (64, the resolution the chapter's
        ablation calls reasonable).
    train_sizes : tuple of int
        Step ``t`` resizes its images to ``train_sizes[t mod len]`` (scale augmentation,
        so the resolution ablation of Fig. 5.6 tests a network that has seen every scale).
    channels, embed_dim, point_sigma, context_sigma : see :class:`PartSegmenter`
    grounder_channels, grounder_embed_dim, grounder_size : see :class:`TextGrounder`
        (``channels``, ``embed_dim``, ``input_size``).
    box_jitter : float
        Box prompts move each edge by up to ``box_jitter · r`` pixels (at least 1).
    click_margin : int
        Training clicks keep this many pixels away from the part's outline where the part
        is thick enough (a user clicks inside a part, not on its border).
    prompt_mix : (float, float, float)
        Probabilities that an example is a point, a box or a text prompt; point and box
        examples train the segmenter, text examples the grounder.
    grouping_weight : float
        Weight of the segmenter's embedding loss over all parts of each view.
    min_part_pixels : int
        Parts smaller than this in a view at a step's size are not prompted.
    seed : int
        Seeds initialisation, sampling and prompts.
    """

    steps: int = 320
    batch_size: int = 8
    lr: float = 6e-3
    weight_decay: float = 1e-4
    image_size: int = 64
    train_sizes: tuple[int, ...] = (32, 64, 128)
    channels: tuple[int, ...] = (8, 16, 32, 64)
    embed_dim: int = 16
    point_sigma: float = 0.03
    context_sigma: float = 0.2
    grounder_channels: tuple[int, ...] = (8, 16, 32, 64)
    grounder_embed_dim: int = 16
    grounder_size: int = 32
    box_jitter: float = 0.03
    click_margin: int = 1
    prompt_mix: tuple[float, float, float] = (0.55, 0.2, 0.25)
    grouping_weight: float = 1.0
    min_part_pixels: int = 4
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "image_size", "embed_dim", "grounder_embed_dim", "grounder_size", "min_part_pixels"):
            _positive_int(getattr(self, name), f"SegmenterSettings.{name}")
        if not _is_int(self.click_margin) or self.click_margin < 0:
            raise ValueError(f"SegmenterSettings.click_margin must be a non-negative integer, got {self.click_margin!r}")
        sizes = self.train_sizes
        if not isinstance(sizes, tuple) or not sizes or not all(_is_int(r) and r >= 8 for r in sizes):
            raise ValueError(f"SegmenterSettings.train_sizes must be a non-empty tuple of integer sizes >= 8, got {sizes!r}")
        _channels(self.channels, "SegmenterSettings.channels")
        _channels(self.grounder_channels, "SegmenterSettings.grounder_channels")
        for name in ("lr", "point_sigma", "context_sigma"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"SegmenterSettings.{name} must be positive, got {getattr(self, name)!r}")
        for name in ("weight_decay", "box_jitter", "grouping_weight"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"SegmenterSettings.{name} must be non-negative, got {getattr(self, name)!r}")
        mix = np.asarray(self.prompt_mix, dtype=float)
        if mix.shape != (3,) or (mix < 0).any() or not np.isclose(mix.sum(), 1.0):
            raise ValueError(
                "SegmenterSettings.prompt_mix must be three non-negative probabilities (point, box, text) "
                f"summing to 1, got {self.prompt_mix!r}"
            )


def train_part_segmenter(
    images,
    part_ids,
    part_nouns: Sequence[Sequence[str]],
    settings: SegmenterSettings = SegmenterSettings(),
    progress: bool = True,
) -> tuple[PartSegmenter, TextGrounder, pd.DataFrame]:
    """Train a :class:`PartSegmenter` (point and box prompts) and a :class:`TextGrounder` (noun prompts) in one loop.

    Step ``t`` resizes its views to ``r × r``, ``r = train_sizes[t mod len]`` (images
    bilinear with antialiasing, part ids nearest), and draws per example a view, a part
    visible in it and a prompt kind: a random pixel of the part (point), its bounding box
    with each edge jittered (box) or its noun (text). Losses, summed into one AdamW step:

    * segmenter: binary cross-entropy plus soft Dice of the mask logits against the part
      mask, plus ``grouping_weight`` × the cross-entropy of classifying every pixel's
      embedding among the normalised mean embeddings of the view's parts and background
      (cosine / 0.1), which supervises every part of the view, not only the prompted one;
    * grounder: binary cross-entropy plus soft Dice of the relevance logits against the
      mask of the noun's part.

    Parameters
    ----------
    images : (N, H, W, 3) uint8
    part_ids : (N, H, W) int
        Part index of each pixel, −1 for background.
    part_nouns : sequence of N sequences of str
        ``part_nouns[k][j]`` is the noun of part ``j`` in view ``k`` (e.g.
        ``composite.obj.part_names``); the grounder's vocabulary is every noun.
    settings : SegmenterSettings
    progress : bool
        Show a tqdm bar over steps.

    Returns
    -------
    segmenter : PartSegmenter
    grounder : TextGrounder
        Both in eval mode.
    history : DataFrame
        One row per step: ``step``, ``size``, ``segmenter_loss`` (mask loss, without the
        grouping term), ``grounder_loss`` (NaN when the step had no example of that
        kind), ``seconds`` since the start.
    """
    images = _check_images(images)
    part_ids = np.asarray(part_ids)
    n = len(images)
    if part_ids.shape != images.shape[:3] or not np.issubdtype(part_ids.dtype, np.integer):
        raise ValueError(f"part_ids must be integers of shape {images.shape[:3]}, got {part_ids.dtype} {part_ids.shape}")
    if isinstance(part_nouns, str) or len(part_nouns) != n:
        raise ValueError(f"part_nouns must hold one list of nouns per view ({n}), got {len(part_nouns)}")
    vocabulary = sorted({str(w) for nouns in part_nouns for w in nouns})
    if not vocabulary:
        raise ValueError("part_nouns names no part")
    for k, nouns in enumerate(part_nouns):
        if part_ids[k].max(initial=-1) >= len(nouns):
            raise ValueError(f"view {k} has part id {int(part_ids[k].max())} but part_nouns[{k}] lists {len(nouns)} noun(s)")
    if part_ids.min(initial=-1) < -1:
        raise ValueError(f"part_ids must be >= -1 (background), got {int(part_ids.min())}")

    torch.manual_seed(settings.seed)
    segmenter = PartSegmenter(settings.channels, settings.embed_dim, settings.point_sigma, settings.context_sigma)
    grounder = TextGrounder(vocabulary, settings.grounder_channels, settings.grounder_embed_dim, settings.grounder_size)
    # Pixels labelled by the grounder's word id of their noun, so a part mask is
    # "labels == id" whatever a view's own part order.
    labels = np.full(part_ids.shape, -1, dtype=np.int64)
    for k, nouns in enumerate(part_nouns):
        hit = part_ids[k] >= 0
        if hit.any():
            labels[k][hit] = grounder.word_ids([str(w) for w in nouns]).numpy()[part_ids[k][hit]]

    sizes = tuple(int(r) for r in settings.train_sizes)
    x_full = _unit_images(images)
    data = {}
    for r in sizes:
        lab = torch.from_numpy(_resize_labels(labels, r))
        present = []
        for k in range(n):
            ids, counts = torch.unique(lab[k], return_counts=True)
            present.append(ids[(ids >= 0) & (counts >= settings.min_part_pixels)].tolist())
        usable = [k for k in range(n) if present[k]]
        if not usable:
            raise ValueError(f"no view has a part of at least {settings.min_part_pixels} pixels at size {r}")
        data[r] = (_resize_images(x_full, (r, r)), lab, present, usable)

    params = [*segmenter.parameters(), *grounder.parameters()]
    opt = torch.optim.AdamW(params, lr=settings.lr, weight_decay=settings.weight_decay)
    schedule = torch.optim.lr_scheduler.OneCycleLR(opt, settings.lr, total_steps=settings.steps, pct_start=0.15)
    rng = np.random.default_rng(settings.seed)
    # Its batches mix point, box and text prompts over two losses, which have no exact split
    # over processes: under torchrun every rank trains the same model whole (rank 0 writes it).
    run = TrainingRun("part_segmenter", settings, (images, part_ids, [list(map(str, p)) for p in part_nouns]), code=__name__)
    run.track(modules={"segmenter": segmenter, "grounder": grounder}, optimizers={"adamw": opt}, schedulers={"one_cycle": schedule},
              numpy_rngs={"batches": rng})
    status, done, saved = run.restore()
    rows = [tuple(r) for r in saved] if saved is not None else []
    if status != "finished":
        _fit(run, segmenter, grounder, opt, schedule, rng, data, sizes, settings, done, rows, progress)
        run.finish(settings.steps - 1, rows)
    segmenter.eval()
    grounder.eval()
    history = pd.DataFrame(rows, columns=["step", "size", "segmenter_loss", "grounder_loss", "seconds"])
    return segmenter, grounder, history


def _fit(run, segmenter, grounder, opt, schedule, rng, data, sizes, settings, done, rows, progress) -> None:
    """Steps ``done + 1 …`` of :func:`train_part_segmenter`, appending their history rows to ``rows``."""
    device = run.device
    segmenter.to(device).train()
    grounder.to(device).train()
    start = time.perf_counter() - (rows[-1][-1] if rows else 0.0)
    for step in tqdm(range(done + 1, settings.steps), desc="part segmenter", disable=not progress):
        r = sizes[step % len(sizes)]
        x_r, lab_r, present, usable = data[r]
        b = max(1, round(settings.batch_size * (settings.image_size / r) ** 2))
        views = rng.choice(usable, size=b)
        nouns = torch.tensor([rng.choice(present[k]) for k in views])
        masks = (lab_r[views] == nouns[:, None, None]).float()
        kinds = rng.choice(3, size=b, p=settings.prompt_mix)
        point, box, text = (np.flatnonzero(kinds == i) for i in range(3))
        loss = seg_loss = grd_loss = torch.zeros((), device=device)
        with run.autocast():
            if len(point) + len(box):
                prompts = []
                if len(point):
                    clicks = _random_pixels(masks[point], settings.click_margin, rng)
                    prompts.append(segmenter.encode_prompts((r, r), points=clicks.to(device)))
                if len(box):
                    jitter = max(1, round(settings.box_jitter * r))
                    boxes = _mask_boxes(masks[box]) + torch.from_numpy(rng.integers(-jitter, jitter + 1, (len(box), 4))).float()
                    prompts.append(segmenter.encode_prompts((r, r), boxes=boxes.clamp(0, r - 1).to(device)))
                seg = np.concatenate([point, box])
                logits, embedding = segmenter.features(x_r[views[seg]].to(device), torch.cat(prompts))
                seg_loss = _mask_loss(logits.float(), masks[seg].to(device))
                loss = seg_loss + settings.grouping_weight * _grouping_loss(embedding.float(), lab_r[views[seg]].to(device))
            if len(text):
                grd_loss = _mask_loss(grounder(x_r[views[text]].to(device), nouns[text].to(device)).float(), masks[text].to(device))
                loss = loss + grd_loss
        run.step(loss, opt)
        schedule.step()
        rows.append((
            step, r,
            seg_loss.item() if len(point) + len(box) else np.nan,
            grd_loss.item() if len(text) else np.nan,
            time.perf_counter() - start,
        ))
        run.checkpoint(step, rows)


def _random_pixels(masks: torch.Tensor, margin: int, rng: np.random.Generator) -> torch.Tensor:
    """One uniformly random ``(x, y)`` of each non-empty mask ``(B, H, W)``, ``margin`` pixels inside it where it is thick enough."""
    out = []
    for m in masks.numpy() > 0:
        inner = ndimage.binary_erosion(m, iterations=margin) if margin else m
        rows, cols = np.nonzero(inner if inner.any() else m)
        i = rng.integers(len(rows))
        out.append((cols[i], rows[i]))
    return torch.tensor(out, dtype=torch.float32)


def _mask_boxes(masks: torch.Tensor) -> torch.Tensor:
    """``(x0, y0, x1, y1)`` ``(B, 4)`` of non-empty masks ``(B, H, W)``."""
    h, w = masks.shape[-2:]
    cols, rows = masks.amax(1) > 0, masks.amax(2) > 0
    ar_w, ar_h = torch.arange(w), torch.arange(h)
    big = max(h, w)
    return torch.stack([
        torch.where(cols, ar_w, big).amin(1), torch.where(rows, ar_h, big).amin(1),
        torch.where(cols, ar_w, -1).amax(1), torch.where(rows, ar_h, -1).amax(1),
    ], 1).float()
