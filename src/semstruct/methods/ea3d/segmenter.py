"""Promptable 2D part segmenter and text-to-box grounder: the SAM and Grounding DINO stand-ins of Ch. 5.

§5.3.1 renders ``N`` views ``I_i`` of the object and asks the Segment Anything Model for a
binary mask ``S_i`` of the part a user prompt ``p`` names; a point or a box goes to SAM
directly, text goes through Grounding DINO first, which turns it into a box (§5.4.1). SAM's
weights cannot be loaded here (:mod:`semstruct.methods.ea3d.sam_adapter` runs a real local
checkpoint when there is one), so the default is trained inside the pipeline on part-id
renders of the composite objects (:mod:`semstruct.data.synth.composite_objects`):

* :class:`PartSegmenter`, a small UNet that takes the RGB image and prompt channels (a
  Gaussian heat map at the clicked point, at a narrow and a wide scale, and a filled box)
  at every level, and gives mask logits at the input resolution. Like SAM's mask decoder,
  which ends in a dot product between per-pixel embeddings and the prompt's output token,
  it also predicts unit per-pixel embeddings and scores each pixel by its cosine to the
  embedding under the click;
* :class:`TextGrounder`, a UNet whose per-pixel features are scored against a learned
  embedding of the prompt's noun; the box is the bounding box of the largest connected
  component of the relevance map above 0.5.

:func:`train_part_segmenter` trains both in one loop. Besides the prompted mask, every
step also trains the segmenter's embeddings to group the pixels of *every* part of each
view (a prototype cross-entropy), so one prompt per view is not the only signal: on one
CPU thread this is what lets single clicks work after a minute of training.

:func:`segment` is the inference path for all three prompt kinds, with the chapter's
resolution ablation (Fig. 5.6): the image is resized to ``r × r``, segmented, and the mask
logits are resized back. :func:`project_point_prompt` and :func:`project_box_prompt` turn a
3D point or 3D box prompt into per-view 2D prompts.

Pixel conventions: pixel centres at integer coordinates (OpenCV, as
:mod:`semstruct.render.raycast`); a point is ``(x, y)``; a box ``(x0, y0, x1, y1)`` covers
the pixels whose centres satisfy ``x0 ≤ x ≤ x1`` and ``y0 ≤ y ≤ y1`` (the box of a mask is
its min/max column and row). Resizing an ``H × W`` image to ``h × w`` maps ``x`` to
``(x + ½)·w/W − ½``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F
from scipy import ndimage
from torch import nn
from tqdm.auto import tqdm

from semstruct.core.checkpoint import checkpoint_contents, load_checkpoint
from semstruct.nn.text_encoder import SPECIAL_TOKENS, CaptionTokenizer

__all__ = [
    "PartSegmenter",
    "TextGrounder",
    "SegmenterSettings",
    "train_part_segmenter",
    "segment",
    "SegmentPrompts",
    "prepare_prompts",
    "ground_boxes",
    "relevance_boxes",
    "project_point_prompt",
    "project_box_prompt",
    "save_segmenter",
    "load_segmenter",
]

_FORMAT = "semstruct.part_segmenter/1"
_GROUPING_TEMPERATURE = 0.1


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _positive_int(value, name: str) -> int:
    if not _is_int(value) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _channels(channels, name: str) -> tuple[int, ...]:
    channels = tuple(channels)
    if len(channels) < 2:
        raise ValueError(f"{name} must list at least two UNet levels, got {channels!r}")
    for c in channels:
        _positive_int(c, f"{name} entries")
    return tuple(int(c) for c in channels)


class _UNet(nn.Module):
    """Encoder–decoder with skip connections: ``(B, in, H, W)`` → ``(B, out, H, W)`` for any ``H, W``.

    Level ``l`` works at ``H / 2^l`` with ``channels[l]`` features, two 3×3 conv + ReLU
    layers per level (He initialisation: without normalisation layers the default init
    shrinks the signal layer by layer and training stalls); the decoder upsamples
    bilinearly to the skip's size (so odd sizes work) and fuses by concatenation.
    ``guide`` maps ``(B, G, H, W)`` (the prompt) are max-pooled to every level and
    concatenated to each block's input, so deep layers see the prompt directly.
    """

    def __init__(self, in_channels: int, out_channels: int, channels: Sequence[int], guide_channels: int = 0) -> None:
        super().__init__()

        def block(c_in: int, c_out: int) -> nn.Sequential:
            return nn.Sequential(
                nn.Conv2d(c_in + guide_channels, c_out, 3, padding=1), nn.ReLU(inplace=True),
                nn.Conv2d(c_out, c_out, 3, padding=1), nn.ReLU(inplace=True),
            )

        self.down = nn.ModuleList()
        c = in_channels
        for width in channels:
            self.down.append(block(c, width))
            c = width
        self.up = nn.ModuleList()
        for width in reversed(channels[:-1]):
            self.up.append(block(c + width, width))
            c = width
        self.head = nn.Conv2d(c, out_channels, 1)
        for m in self.modules():
            if isinstance(m, nn.Conv2d) and m is not self.head:
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
                nn.init.zeros_(m.bias)

    def forward(self, x: torch.Tensor, guide: torch.Tensor | None = None) -> torch.Tensor:
        guides = [guide]
        for _ in self.down[1:]:
            guides.append(None if guide is None else F.max_pool2d(guides[-1], 2, ceil_mode=True))

        def with_guide(h: torch.Tensor, level: int) -> torch.Tensor:
            return h if guide is None else torch.cat([h, guides[level]], 1)

        skips = []
        for level, block in enumerate(self.down):
            x = block(with_guide(x if level == 0 else F.max_pool2d(x, 2, ceil_mode=True), level))
            skips.append(x)
        for level, block, skip in zip(range(len(skips) - 2, -1, -1), self.up, reversed(skips[:-1])):
            x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            x = block(with_guide(torch.cat([x, skip], 1), level))
        return self.head(x)


class PartSegmenter(nn.Module):
    """Promptable segmenter: RGB in ``[−1, 1]`` plus prompt channels → mask logits at the input resolution.

    Parameters
    ----------
    channels : sequence of int
        UNet widths per level (the default has ~0.13 M parameters).
    embed_dim : int
        ``D`` of the per-pixel embeddings.
    point_sigma, context_sigma : float
        Standard deviations of the narrow and the wide point heat map, as fractions of
        the image side ``(H + W) / 2``, so a click means the same at every resolution.

    The UNet gives a local logit ``l(u)`` and an embedding ``ê(u)`` (unit ``D``-vector) per
    pixel; for a point prompt the query ``q̂`` is the normalised heat-map-weighted mean of
    ``ê`` (the embedding under the click) and the logit is ``l(u) + a·⟨ê(u), q̂⟩ + b`` with
    learned ``a, b``; a box prompt has no query (``q̂ = 0``, logit ``l(u) + b``).

    Shapes: ``forward(images (B, 3, H, W), prompts (B, 3, H, W))`` → ``logits (B, H, W)``.
    """

    prompt_channels = 3
    """Narrow point heat map, wide point heat map, box mask."""

    def __init__(
        self,
        channels: Sequence[int] = (8, 16, 32, 64),
        embed_dim: int = 16,
        point_sigma: float = 0.03,
        context_sigma: float = 0.2,
    ) -> None:
        super().__init__()
        self.channels = _channels(channels, "channels")
        self.embed_dim = _positive_int(embed_dim, "embed_dim")
        for name, value in (("point_sigma", point_sigma), ("context_sigma", context_sigma)):
            if not (np.isfinite(value) and 0 < value < 1):
                raise ValueError(f"{name} must lie in (0, 1) (a fraction of the image side), got {value!r}")
        self.point_sigma, self.context_sigma = float(point_sigma), float(context_sigma)
        self.net = _UNet(3, 1 + self.embed_dim, self.channels, guide_channels=self.prompt_channels)
        self.query_scale = nn.Parameter(torch.tensor(10.0))
        self.query_offset = nn.Parameter(torch.tensor(-5.0))

    def features(self, images: torch.Tensor, prompts: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Mask logits ``(B, H, W)`` and unit pixel embeddings ``(B, D, H, W)``."""
        if images.ndim != 4 or images.shape[1] != 3 or prompts.shape != (images.shape[0], self.prompt_channels, *images.shape[2:]):
            raise ValueError(
                f"images must be (B, 3, H, W) and prompts (B, {self.prompt_channels}, H, W), "
                f"got {tuple(images.shape)} and {tuple(prompts.shape)}"
            )
        out = self.net(images, prompts)
        embedding = F.normalize(out[:, 1:], dim=1)
        pooled = (embedding * prompts[:, :1]).sum((2, 3))
        similarity = torch.einsum("bdhw,bd->bhw", embedding, F.normalize(pooled, dim=1))
        return out[:, 0] + self.query_scale * similarity + self.query_offset, embedding

    def forward(self, images: torch.Tensor, prompts: torch.Tensor) -> torch.Tensor:
        return self.features(images, prompts)[0]

    def encode_prompts(self, size: tuple[int, int], points: torch.Tensor | None = None, boxes: torch.Tensor | None = None) -> torch.Tensor:
        """Prompt channels ``(B, 3, H, W)`` of ``B`` points ``(B, 2)`` or ``B`` boxes ``(B, 4)`` in ``size = (H, W)`` pixels.

        Channels 0 and 1 are ``exp(−‖u − p‖² / 2σ²)`` with ``σ = point_sigma · (H + W) / 2``
        and ``context_sigma · (H + W) / 2``, zero for box prompts; channel 2 is 1 inside
        the box, zero for point prompts. A box too thin to hold a pixel centre still marks
        the pixel nearest to its centre.
        """
        if (points is None) == (boxes is None):
            raise ValueError("encode_prompts needs exactly one of points or boxes")
        h, w = size
        v, u = torch.meshgrid(torch.arange(h, dtype=torch.float32), torch.arange(w, dtype=torch.float32), indexing="ij")
        if points is not None:
            points = points.float()
            d2 = (u - points[:, 0, None, None]) ** 2 + (v - points[:, 1, None, None]) ** 2
            side = (h + w) / 2
            heat = [torch.exp(-d2 / (2 * (sigma * side) ** 2)) for sigma in (self.point_sigma, self.context_sigma)]
            return torch.stack([*heat, torch.zeros_like(d2)], 1)
        boxes = boxes.float()
        cx, cy = ((boxes[:, 0] + boxes[:, 2]) / 2).round(), ((boxes[:, 1] + boxes[:, 3]) / 2).round()
        x0, x1 = torch.minimum(boxes[:, 0], cx), torch.maximum(boxes[:, 2], cx)
        y0, y1 = torch.minimum(boxes[:, 1], cy), torch.maximum(boxes[:, 3], cy)
        inside = (
            (u >= x0[:, None, None]) & (u <= x1[:, None, None]) & (v >= y0[:, None, None]) & (v <= y1[:, None, None])
        ).float()
        return torch.stack([torch.zeros_like(inside), torch.zeros_like(inside), inside], 1)


class TextGrounder(nn.Module):
    """Text → relevance map → box: the Grounding DINO stand-in (§5.4.1).

    Parameters
    ----------
    vocabulary : sequence of str
        The part nouns it knows (word ids from
        :class:`~semstruct.nn.text_encoder.CaptionTokenizer`).
    channels : sequence of int
        UNet widths per level.
    embed_dim : int
        ``D``: the UNet gives ``D`` features per pixel and each noun a learned ``D``-vector.
    input_size : int
        Larger images are resized to ``input_size × input_size`` before the UNet and the
        relevance logits resized back: a box needs less resolution than a mask, and the
        grounder then costs a quarter of the segmenter at 64 px.

    The relevance logit of pixel ``u`` for noun ``n`` is ``⟨f(u), e_n⟩ / √D + b``.
    Shapes: ``forward(images (B, 3, H, W) in [−1, 1], word_ids (B,))`` → ``logits (B, H, W)``.
    """

    def __init__(
        self, vocabulary: Sequence[str], channels: Sequence[int] = (8, 16, 32, 64), embed_dim: int = 16, input_size: int = 32
    ) -> None:
        super().__init__()
        if isinstance(vocabulary, str) or not len(vocabulary):
            raise ValueError(f"vocabulary must be a non-empty list of nouns, got {vocabulary!r}")
        self.tokenizer = CaptionTokenizer(list(vocabulary), max_length=16)
        self.channels = _channels(channels, "channels")
        self.embed_dim = _positive_int(embed_dim, "embed_dim")
        self.input_size = _positive_int(input_size, "input_size")
        self.net = _UNet(3, self.embed_dim, self.channels)
        self.embedding = nn.Embedding(self.tokenizer.vocab_size, self.embed_dim)
        self.bias = nn.Parameter(torch.zeros(()))

    @property
    def vocabulary(self) -> tuple[str, ...]:
        return self.tokenizer.vocabulary

    def word_ids(self, texts: Sequence[str]) -> torch.Tensor:
        """Id ``(B,)`` of the one known noun in each text (``"hat"``, ``"the red hat"``)."""
        ids = self.tokenizer.encode(list(texts))
        out = []
        for text, row in zip(texts, ids.tolist()):
            known = sorted({i for i in row if i >= len(SPECIAL_TOKENS)})
            if len(known) != 1:
                raise ValueError(f"text must name exactly one of the nouns {self.vocabulary}, got {text!r}")
            out.append(known[0])
        return torch.tensor(out, dtype=torch.long)

    def forward(self, images: torch.Tensor, word_ids: torch.Tensor) -> torch.Tensor:
        if images.ndim != 4 or images.shape[1] != 3 or word_ids.shape != (images.shape[0],):
            raise ValueError(f"images must be (B, 3, H, W) and word_ids (B,), got {tuple(images.shape)} and {tuple(word_ids.shape)}")
        size = images.shape[-2:]
        if max(size) > self.input_size:
            images = _resize_images(images, (self.input_size, self.input_size))
        features = self.net(images)
        logits = torch.einsum("bdhw,bd->bhw", features, self.embedding(word_ids)) / self.embed_dim**0.5 + self.bias
        if logits.shape[-2:] != size:
            logits = F.interpolate(logits[:, None], size=size, mode="bilinear", align_corners=False)[:, 0]
        return logits


def relevance_boxes(logits: torch.Tensor) -> np.ndarray:
    """Boxes ``(B, 4)`` of relevance logits ``(B, H, W)``; NaN rows where nothing is relevant.

    The box of a map is the bounding box of its largest 8-connected component with
    sigmoid > 0.5 (logit > 0).
    """
    boxes = np.full((len(logits), 4), np.nan)
    for b, above in enumerate((logits > 0).cpu().numpy()):
        labels, n = ndimage.label(above, structure=np.ones((3, 3)))
        if n == 0:
            continue
        largest = np.argmax(np.bincount(labels.ravel())[1:]) + 1
        rows, cols = np.nonzero(labels == largest)
        boxes[b] = cols.min(), rows.min(), cols.max(), rows.max()
    return boxes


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


def _unit_images(images: np.ndarray) -> torch.Tensor:
    """uint8 ``(N, H, W, 3)`` → float ``(N, 3, H, W)`` in ``[−1, 1]``."""
    return torch.from_numpy(images).permute(0, 3, 1, 2).float() / 127.5 - 1.0


def _resize_images(x: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    if tuple(x.shape[-2:]) == tuple(size):
        return x
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False, antialias=True)


def _resize_labels(labels: np.ndarray, size: int) -> np.ndarray:
    """Nearest-neighbour resize of ``(N, H, W)`` labels to ``size × size`` (the source pixel under each target centre)."""
    n, h, w = labels.shape
    rows = np.minimum(((np.arange(size) + 0.5) * h / size).astype(int), h - 1)
    cols = np.minimum(((np.arange(size) + 0.5) * w / size).astype(int), w - 1)
    return labels[:, rows][:, :, cols]


def _check_images(images) -> np.ndarray:
    images = np.asarray(images)
    if images.dtype != np.uint8 or images.ndim != 4 or images.shape[-1] != 3 or min(images.shape[1:3]) < 4:
        raise ValueError(f"images must be uint8 (N, H, W, 3) with H, W >= 4, got {images.dtype} {images.shape}")
    return images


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
    rows, start = [], time.perf_counter()
    segmenter.train()
    grounder.train()
    for step in tqdm(range(settings.steps), desc="part segmenter", disable=not progress):
        r = sizes[step % len(sizes)]
        x_r, lab_r, present, usable = data[r]
        b = max(1, round(settings.batch_size * (settings.image_size / r) ** 2))
        views = rng.choice(usable, size=b)
        nouns = torch.tensor([rng.choice(present[k]) for k in views])
        masks = (lab_r[views] == nouns[:, None, None]).float()
        kinds = rng.choice(3, size=b, p=settings.prompt_mix)
        point, box, text = (np.flatnonzero(kinds == i) for i in range(3))
        loss = seg_loss = grd_loss = torch.zeros(())
        if len(point) + len(box):
            prompts = []
            if len(point):
                clicks = _random_pixels(masks[point], settings.click_margin, rng)
                prompts.append(segmenter.encode_prompts((r, r), points=clicks))
            if len(box):
                jitter = max(1, round(settings.box_jitter * r))
                boxes = _mask_boxes(masks[box]) + torch.from_numpy(rng.integers(-jitter, jitter + 1, (len(box), 4))).float()
                prompts.append(segmenter.encode_prompts((r, r), boxes=boxes.clamp(0, r - 1)))
            seg = np.concatenate([point, box])
            logits, embedding = segmenter.features(x_r[views[seg]], torch.cat(prompts))
            seg_loss = _mask_loss(logits, masks[seg])
            loss = seg_loss + settings.grouping_weight * _grouping_loss(embedding, lab_r[views[seg]])
        if len(text):
            grd_loss = _mask_loss(grounder(x_r[views[text]], nouns[text]), masks[text])
            loss = loss + grd_loss
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        schedule.step()
        rows.append((
            step, r,
            seg_loss.item() if len(point) + len(box) else np.nan,
            grd_loss.item() if len(text) else np.nan,
            time.perf_counter() - start,
        ))
    segmenter.eval()
    grounder.eval()
    history = pd.DataFrame(rows, columns=["step", "size", "segmenter_loss", "grounder_loss", "seconds"])
    return segmenter, grounder, history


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


def _grouping_loss(embedding: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Cross-entropy of each pixel's unit embedding ``(B, D, H, W)`` among its view's part prototypes.

    ``labels`` ``(B, H, W)`` are part labels, −1 background; the prototype of a label is
    the normalised mean embedding of its pixels, and the logits are cosines / 0.1.
    """
    ids = labels + 1
    onehot = F.one_hot(ids, int(ids.max()) + 1).permute(0, 3, 1, 2).float()
    prototypes = F.normalize(torch.einsum("bdhw,bkhw->bkd", embedding, onehot), dim=2)
    logits = torch.einsum("bdhw,bkd->bkhw", embedding, prototypes) / _GROUPING_TEMPERATURE
    absent = onehot.sum((2, 3)) == 0
    return F.cross_entropy(logits.masked_fill(absent[:, :, None, None], -1e4), ids)


def _mask_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy plus soft Dice, averaged over the batch."""
    bce = F.binary_cross_entropy_with_logits(logits, target)
    p = torch.sigmoid(logits)
    dice = 1 - (2 * (p * target).sum((1, 2)) + 1) / (p.sum((1, 2)) + target.sum((1, 2)) + 1)
    return bce + dice.mean()


def _working_size(images: np.ndarray, resolution) -> tuple[int, int]:
    if resolution is None:
        return images.shape[1], images.shape[2]
    return (_positive_int(resolution, "resolution"),) * 2


def _valid_points(points: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(N,) bool: the points ``(N, 2)`` are finite and on an image of ``size = (H, W)`` (inside its pixel area)."""
    h, w = size
    with np.errstate(invalid="ignore"):
        return np.isfinite(points).all(1) & (points >= -0.5).all(1) & (points[:, 0] < w - 0.5) & (points[:, 1] < h - 0.5)


def _valid_boxes(boxes: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Boxes ``(N, 4)`` clipped to the pixel centres of a ``size = (H, W)`` image, and (N,) bool: finite and not empty after clipping."""
    h, w = size
    with np.errstate(invalid="ignore"):
        clipped = np.stack([np.maximum(boxes[:, 0], 0), np.maximum(boxes[:, 1], 0),
                            np.minimum(boxes[:, 2], w - 1), np.minimum(boxes[:, 3], h - 1)], 1)
        valid = np.isfinite(clipped).all(1) & (clipped[:, 2] >= clipped[:, 0]) & (clipped[:, 3] >= clipped[:, 1])
    return clipped, valid


def _to_working(coords: np.ndarray, src: tuple[int, int], dst: tuple[int, int]) -> np.ndarray:
    """Pixel coordinates ``(..., 2k)`` (x, y pairs) of an ``src = (H, W)`` image in a ``dst`` image."""
    scale = np.tile([dst[1] / src[1], dst[0] / src[0]], coords.shape[-1] // 2)
    return (coords + 0.5) * scale - 0.5


@torch.no_grad()
def ground_boxes(grounder: TextGrounder, images, text: str, *, resolution: int | None = None) -> np.ndarray:
    """Boxes ``(N, 4)`` that ``grounder`` finds for the noun in ``text``, in the images' pixels; NaN rows where it finds nothing.

    With ``resolution=r`` the grounder sees the images resized to ``r × r``.
    """
    images = _check_images(images)
    src = images.shape[1:3]
    size = _working_size(images, resolution)
    boxes = _ground(grounder, _resize_images(_unit_images(images), size), text)
    return _to_working(boxes, size, src)


def _ground(grounder: TextGrounder, x: torch.Tensor, text: str) -> np.ndarray:
    if not isinstance(text, str):
        raise ValueError(f"text must be a string, got {type(text).__name__}")
    ids = grounder.word_ids([text]).expand(len(x))
    grounder.eval()
    if not len(x):
        return np.zeros((0, 4))
    return np.concatenate([relevance_boxes(grounder(xb, ib)) for xb, ib in zip(x.split(64), ids.split(64))])


class SegmentPrompts(NamedTuple):
    """One validated prompt per view, as :func:`prepare_prompts` gives it to a segmenter."""

    kind: str
    """``"points"`` or ``"boxes"`` (text prompts arrive as the grounder's boxes)."""
    coords: np.ndarray
    """(N, 2) ``(x, y)`` or (N, 4) ``(x0, y0, x1, y1)`` in the pixels of the working size."""
    valid: np.ndarray
    """(N,) bool: the views whose prompt is usable; the others get all-False masks."""
    size: tuple[int, int]
    """``(h, w)`` the images are segmented at (their own size, or ``resolution × resolution``)."""


def prepare_prompts(images: np.ndarray, *, points=None, boxes=None, text: str | None = None, grounder: TextGrounder | None = None,
                    resolution: int | None = None) -> SegmentPrompts:
    """The prompt rules shared by every segmenter behind :func:`segment` (here and in :mod:`~semstruct.methods.ea3d.sam_adapter`).

    ``images`` (N, H, W, 3) uint8 (checked by the caller). Exactly one of ``points`` (N, 2),
    ``boxes`` (N, 4) or ``text`` (turned into boxes by ``grounder``, which is then required).
    A point is usable when it is finite and on the image; a box is clipped to the image and
    usable when it is finite and not empty. Coordinates come back in the pixels of the
    working size (``resolution × resolution`` when given).
    """
    n, h, w = images.shape[:3]
    if sum(p is not None for p in (points, boxes, text)) != 1:
        raise ValueError("segment needs exactly one prompt kind: points, boxes or text")
    if text is not None:
        if grounder is None:
            raise ValueError("a text prompt needs a grounder (TextGrounder) to turn it into boxes")
        boxes = ground_boxes(grounder, images, text, resolution=resolution)
    size = _working_size(images, resolution)
    if points is not None:
        points = np.asarray(points, dtype=np.float64)
        if points.shape != (n, 2):
            raise ValueError(f"points must have shape ({n}, 2), got {points.shape}")
        return SegmentPrompts("points", _to_working(points, (h, w), size), _valid_points(points, (h, w)), size)
    boxes = np.asarray(boxes, dtype=np.float64)
    if boxes.shape != (n, 4):
        raise ValueError(f"boxes must have shape ({n}, 4), got {boxes.shape}")
    clipped, valid = _valid_boxes(boxes, (h, w))
    return SegmentPrompts("boxes", _to_working(clipped, (h, w), size), valid, size)


@torch.no_grad()
def segment(
    segmenter: PartSegmenter,
    images,
    *,
    points=None,
    boxes=None,
    text: str | None = None,
    grounder: TextGrounder | None = None,
    resolution: int | None = None,
) -> np.ndarray:
    """Binary masks ``S_i`` ``(N, H, W)`` bool of the prompted part in each view (§5.3.1).

    Parameters
    ----------
    segmenter : PartSegmenter
        Used in eval mode.
    images : (N, H, W, 3) uint8
    points : (N, 2) float, optional
        One ``(x, y)`` click per view (e.g. :func:`project_point_prompt`).
    boxes : (N, 4) float, optional
        One ``(x0, y0, x1, y1)`` box per view (e.g. :func:`project_box_prompt`).
    text : str, optional
        A noun the grounder knows (``"hat"``, ``"the red hat"``); ``grounder`` turns it into
        a box per view and the box goes to the segmenter, as Grounding DINO + SAM (§5.4.1).
    grounder : TextGrounder, optional
        Required with ``text``.
    resolution : int, optional
        ``r``: segment the images resized to ``r × r`` (prompts mapped along) and resize
        the mask logits back to ``H × W`` bilinearly (Fig. 5.6's ablation). Default: the
        images' own resolution.

    Exactly one of ``points``, ``boxes``, ``text``. A view whose point is off the image or
    not finite, whose box is empty, not finite or outside the image, or where the grounder
    finds nothing, gets an all-False mask (:func:`prepare_prompts`).
    """
    images = _check_images(images)
    n, h, w = images.shape[:3]
    prompts = prepare_prompts(images, points=points, boxes=boxes, text=text, grounder=grounder, resolution=resolution)
    x = _resize_images(_unit_images(images), prompts.size)
    masks = np.zeros((n, h, w), dtype=bool)
    idx = np.flatnonzero(prompts.valid)
    segmenter.eval()
    for start in range(0, len(idx), 64):
        chunk = idx[start : start + 64]
        channels = segmenter.encode_prompts(prompts.size, **{prompts.kind: torch.from_numpy(prompts.coords[chunk]).float()})
        logits = segmenter(x[chunk], channels)[:, None]
        if prompts.size != (h, w):
            logits = F.interpolate(logits, size=(h, w), mode="bilinear", align_corners=False)
        masks[chunk] = (logits[:, 0] > 0).numpy()
    return masks


def _camera_points(points: np.ndarray, poses: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels ``(N, P, 2)`` and z-depths ``(N, P)`` of world points ``(P, 3)`` in ``N`` cameras."""
    world_to_cam = np.linalg.inv(poses)
    cam = np.einsum("nij,pj->npi", world_to_cam[:, :3, :3], points) + world_to_cam[:, None, :3, 3]
    z = cam[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.einsum("ij,npj->npi", K, cam)[..., :2] / z[..., None]
    return uv, z


def _check_cameras(poses, K) -> tuple[np.ndarray, np.ndarray]:
    poses, K = np.asarray(poses, dtype=np.float64), np.asarray(K, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"poses must have shape (N, 4, 4), got {poses.shape}")
    if K.shape != (3, 3):
        raise ValueError(f"K must have shape (3, 3), got {K.shape}")
    return poses, K


def project_point_prompt(point, poses, K) -> np.ndarray:
    """Per-view click ``(N, 2)`` of a 3D point prompt ``(3,)``: its pinhole projection ``K [R|t]⁻¹ p``; NaN behind a camera.

    ``poses`` are camera-to-world ``(N, 4, 4)`` in the OpenCV frame, ``K`` the ``(3, 3)``
    intrinsics. Occlusion is not tested: a click on a hidden point lands on whatever
    covers it, as a user's click would.
    """
    poses, K = _check_cameras(poses, K)
    point = np.asarray(point, dtype=np.float64)
    if point.shape != (3,):
        raise ValueError(f"point must have shape (3,), got {point.shape}")
    uv, z = _camera_points(point[None], poses, K)
    return np.where((z > 0)[..., None], uv, np.nan)[:, 0]


def project_box_prompt(box_min, box_max, poses, K) -> np.ndarray:
    """Per-view box ``(N, 4)`` of a 3D axis-aligned box prompt: the 2D bounding box of its 8 projected corners.

    NaN rows for cameras that have a corner behind them (the projection of such a box is
    not bounded). Conventions as :func:`project_point_prompt`.
    """
    poses, K = _check_cameras(poses, K)
    lo, hi = np.asarray(box_min, dtype=np.float64), np.asarray(box_max, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or (lo > hi).any():
        raise ValueError(f"box_min and box_max must be (3,) with box_min <= box_max, got {lo} and {hi}")
    corners = np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    uv, z = _camera_points(corners, poses, K)
    box = np.concatenate([uv.min(1), uv.max(1)], 1)
    return np.where((z > 0).all(1)[:, None], box, np.nan)


def save_segmenter(path, segmenter: PartSegmenter, grounder: TextGrounder | None = None) -> Path:
    """Write ``segmenter`` and ``grounder`` (weights, architecture and vocabulary) to one torch file; returns the path."""
    path = Path(path)
    record = {
        "format": _FORMAT,
        "segmenter": {
            "channels": list(segmenter.channels),
            "embed_dim": segmenter.embed_dim,
            "point_sigma": segmenter.point_sigma,
            "context_sigma": segmenter.context_sigma,
            "state": segmenter.state_dict(),
        },
        "grounder": None if grounder is None else {
            "vocabulary": list(grounder.vocabulary),
            "channels": list(grounder.channels),
            "embed_dim": grounder.embed_dim,
            "input_size": grounder.input_size,
            "state": grounder.state_dict(),
        },
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(record, path)
    return path


def load_segmenter(path) -> tuple[PartSegmenter, TextGrounder | None]:
    """Read a file of :func:`save_segmenter`: ``(segmenter, grounder or None)``, in eval mode."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"part segmenter file not found: {str(path)!r}")
    what = "part segmenter file written by save_segmenter"
    record = load_checkpoint(path, what, fmt=_FORMAT, keys=("segmenter", "grounder"))
    with checkpoint_contents(path, what):
        s = record["segmenter"]
        segmenter = PartSegmenter(s["channels"], s["embed_dim"], s["point_sigma"], s["context_sigma"])
        segmenter.load_state_dict(s["state"])
        grounder = None
        if record["grounder"] is not None:
            g = record["grounder"]
            grounder = TextGrounder(g["vocabulary"], g["channels"], g["embed_dim"], g["input_size"])
            grounder.load_state_dict(g["state"])
            grounder.eval()
    return segmenter.eval(), grounder
