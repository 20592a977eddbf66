"""In-domain CLIP: a contrastive image–text model trained on the procedural renders (Ch. 4 evaluator stand-in).

§4.4 scores text–image agreement with a pretrained CLIP: the CLIP score of Table 4.4
(§4.4.5) and the CLIP R-Precision of Table 4.1 (§4.4.4, DreamFusion's retrieval
metric). CLIP's weights cannot be loaded here, so :class:`ContrastiveClip` is CLIP's
recipe at the size of this domain: an image tower
(:class:`~semstruct.nn.view_classifier.ConvEncoder`), a text tower
(:class:`~semstruct.nn.text_encoder.TextEncoder`, pooled at the ``EOS`` token as
CLIP's is), linear projections to a joint space, a learnable temperature and the
symmetric InfoNCE loss, trained on renders and their captions. Its scores are in-domain
numbers comparable between methods scored by the same model, not CLIP ViT values.
:class:`~semstruct.nn.pretrained_adapters.OpenClipScorer` loads a real CLIP from a
local checkpoint behind the same interface (``encode_images``, ``encode_texts``), so
:func:`clip_score` and :func:`r_precision` take either.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F
from torch import nn
from semstruct.core.progress import tqdm

from semstruct.nn.text_encoder import CaptionTokenizer, TextEncoder
from semstruct.nn.training_run import TrainingRun
from semstruct.nn.view_classifier import ConvEncoder, unit_images

__all__ = ["ClipConfig", "ContrastiveClip", "contrastive_loss", "train_clip", "clip_score", "r_precision"]

_MAX_LOGIT_SCALE = math.log(100.0)  # CLIP clamps the learned inverse temperature at 100


@dataclass(frozen=True, kw_only=True)
class ClipConfig:
    """Architecture and training settings of :class:`ContrastiveClip`.

    Attributes
    ----------
    embed_dim : int
        Width of the joint embedding.
    channels, image_feature_dim
        The image tower (:class:`~semstruct.nn.view_classifier.ConvEncoder`).
    text_dim, text_layers, text_heads
        The text tower (:class:`~semstruct.nn.text_encoder.TextEncoder`).
    init_temperature : float
        Initial softmax temperature ``τ`` (CLIP: 0.07); ``log(1/τ)`` is learned and
        clamped so that ``1/τ ≤ 100``.
    epochs, batch_size : int
        Passes over the pairs and pairs per AdamW step (shuffled each epoch).
    lr, weight_decay : float
    seed : int
        Seeds the initialisation and the batch order.
    """

    embed_dim: int = 64
    channels: tuple[int, ...] = (16, 32, 64)
    image_feature_dim: int = 128
    text_dim: int
    text_layers: int = 2
    text_heads: int = 4
    init_temperature: float = 0.07
    epochs: int
    batch_size: int = 64
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int

    def __post_init__(self) -> None:
        for name in ("embed_dim", "image_feature_dim", "text_dim", "text_layers", "text_heads", "epochs", "batch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"ClipConfig.{name} must be a positive integer, got {value!r}")
        if self.batch_size < 2:
            raise ValueError(f"ClipConfig.batch_size must be at least 2 (a contrastive batch needs negatives), got {self.batch_size!r}")
        if not 0.01 <= self.init_temperature <= 1.0:
            raise ValueError(f"ClipConfig.init_temperature must be in [0.01, 1], got {self.init_temperature!r}")
        if not (np.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"ClipConfig.lr must be positive, got {self.lr!r}")
        if not (np.isfinite(self.weight_decay) and self.weight_decay >= 0):
            raise ValueError(f"ClipConfig.weight_decay must be non-negative, got {self.weight_decay!r}")


class ContrastiveClip(nn.Module):
    """Image and text towers with linear projections to a unit-norm joint space and a learned temperature.

    Shapes: :meth:`encode_images` ``(B, 3, H, W)`` in ``[0, 1]`` → ``(B, embed_dim)``;
    :meth:`encode_texts` ``B`` strings → ``(B, embed_dim)``; both unit-norm.
    ``logit_scale`` is ``log(1/τ)``.
    """

    def __init__(self, tokenizer: CaptionTokenizer, config: ClipConfig) -> None:
        super().__init__()
        self.config = config
        self.tokenizer = tokenizer
        self.image_encoder = ConvEncoder(config.channels, config.image_feature_dim)
        self.text_encoder = TextEncoder(tokenizer, config.text_dim, config.text_layers, config.text_heads)
        self.image_projection = nn.Linear(config.image_feature_dim, config.embed_dim, bias=False)
        self.text_projection = nn.Linear(config.text_dim, config.embed_dim, bias=False)
        self.logit_scale = nn.Parameter(torch.tensor(math.log(1.0 / config.init_temperature)))

    def embed_images(self, x: torch.Tensor) -> torch.Tensor:
        """Unit-norm embeddings ``(B, E)`` of images ``(B, 3, H, W)`` in ``[0, 1]`` (differentiable)."""
        return F.normalize(self.image_projection(self.image_encoder(x)), dim=-1)

    def embed_ids(self, ids: torch.Tensor) -> torch.Tensor:
        """Unit-norm embeddings ``(B, E)`` of token ids ``(B, L)``: the text tower's output at ``EOS`` (differentiable)."""
        tokens, _ = self.text_encoder(ids)
        eos = (ids == self.tokenizer.eos_id).int().argmax(1)  # every encoded caption has exactly one EOS
        return F.normalize(self.text_projection(tokens[torch.arange(len(ids)), eos]), dim=-1)

    @torch.no_grad()
    def encode_images(self, images) -> torch.Tensor:
        """Eval-mode :meth:`embed_images` of uint8 renders ``(N, H, W, 3 or 4)`` or floats ``(N, 3, H, W)`` in ``[0, 1]``."""
        self.eval()
        return self.embed_images(unit_images(images).to(self.logit_scale.device))

    @torch.no_grad()
    def encode_texts(self, texts: Sequence[str]) -> torch.Tensor:
        """Eval-mode :meth:`embed_ids` of ``texts``."""
        self.eval()
        return self.embed_ids(self.tokenizer.encode(list(texts)).to(self.logit_scale.device))


def contrastive_loss(image_emb: torch.Tensor, text_emb: torch.Tensor, caption_ids: torch.Tensor, logit_scale: torch.Tensor) -> torch.Tensor:
    """Symmetric InfoNCE of a batch, with repeated captions merged so that no caption is its own negative.

    Parameters
    ----------
    image_emb : (B, E) unit-norm
    text_emb : (B, E) unit-norm; row ``i`` is the caption of image ``i``
    caption_ids : (B,) int
        Equal ids mark equal captions (many renders share one caption).
    logit_scale : scalar tensor
        ``log(1/τ)``.

    Returns
    -------
    scalar tensor
        ``(CE_image→text + CE_text→image) / 2`` as in CLIP. Image → text: cross-entropy
        over the batch's ``U`` distinct captions. Text → image: each distinct caption
        against all ``B`` images, with the target spread uniformly over the images it
        describes (so with distinct captions both terms are CLIP's).
    """
    unique, inverse = torch.unique(caption_ids, return_inverse=True)
    # Equal captions have equal embeddings: the first occurrence stands for each.
    first = torch.full((len(unique),), len(inverse)).scatter_reduce_(0, inverse, torch.arange(len(inverse)), reduce="amin")
    logits = logit_scale.exp() * image_emb @ text_emb[first].T  # (B, U)
    image_to_text = F.cross_entropy(logits, inverse)
    targets = F.one_hot(inverse, len(unique)).T.float()  # (U, B)
    text_to_image = F.cross_entropy(logits.T, targets / targets.sum(1, keepdim=True))
    return (image_to_text + text_to_image) / 2


def train_clip(
    images,
    captions: Sequence[str],
    tokenizer: CaptionTokenizer,
    settings: ClipConfig,
    *,
    progress: bool = True,
) -> tuple[ContrastiveClip, pd.DataFrame]:
    """Train a :class:`ContrastiveClip` on image–caption pairs with :func:`contrastive_loss`.

    Parameters
    ----------
    images : (N, H, W, 3 or 4) uint8 renders or (N, 3, H, W) floats in [0, 1]
    captions : N strings
        Caption of each image (:attr:`~semstruct.types.procedural_object.ProceduralObject.caption`).
    tokenizer : CaptionTokenizer
        Its vocabulary should cover every caption that will be scored.
    settings : ClipConfig
    progress : bool
        Show a tqdm bar over epochs.

    Returns
    -------
    model : ContrastiveClip
        In eval mode.
    history : DataFrame
        One row per epoch: ``epoch``, ``loss`` (mean over batches), ``temperature``
        (``τ`` at the end of the epoch) and ``seconds`` since the start.
    """
    x_all = unit_images(images)
    n = x_all.shape[0]
    if isinstance(captions, str) or len(captions) != n or n < 2:
        raise ValueError(f"need at least two images and one caption per image, got {n} images and {len(captions)} captions")
    distinct = sorted(set(captions))
    caption_ids = torch.tensor([distinct.index(c) for c in captions])
    ids_all = tokenizer.encode(list(captions))

    torch.manual_seed(settings.seed)
    model = ContrastiveClip(tokenizer, settings)
    opt = torch.optim.AdamW(model.parameters(), lr=settings.lr, weight_decay=settings.weight_decay)
    gen = torch.Generator().manual_seed(settings.seed)
    run = TrainingRun("clip", settings, (x_all, list(captions)), code=__name__)
    run.track(modules={"model": model}, optimizers={"adamw": opt}, generators={"batches": gen})
    status, last_epoch, saved = run.restore()
    rows = [tuple(r) for r in saved] if saved is not None else []
    if status != "finished":
        pairs, device = run.distributed(_PairEmbedding(model)), run.device
        start = time.perf_counter() - (rows[-1][-1] if rows else 0.0)
        model.train()
        for epoch in tqdm(range(last_epoch + 1, settings.epochs), desc="clip", disable=not progress):
            order = torch.randperm(n, generator=gen)
            total, batches = 0.0, 0
            # A last batch of one pair has no negatives; it is dropped.
            for idx in (b for b in order.split(settings.batch_size) if len(b) > 1):
                mine = idx[run.shard(len(idx))]
                with run.autocast():
                    image_emb, text_emb = pairs(x_all[mine].to(device), ids_all[mine].to(device))
                    image_emb, text_emb = _gathered(run, image_emb.float()), _gathered(run, text_emb.float())
                    loss = contrastive_loss(image_emb, text_emb, caption_ids[idx].to(device), model.logit_scale)
                run.step(loss, opt)
                with torch.no_grad():
                    model.logit_scale.clamp_(0.0, _MAX_LOGIT_SCALE)
                total, batches = total + loss.item(), batches + 1
            rows.append((epoch, total / batches, math.exp(-model.logit_scale.item()), time.perf_counter() - start))
            run.checkpoint(epoch, rows)
        run.finish(settings.epochs - 1, rows)
    model.eval()
    return model, pd.DataFrame(rows, columns=["epoch", "loss", "temperature", "seconds"])


class _PairEmbedding(nn.Module):
    """Both towers of a :class:`ContrastiveClip` as one forward pass (the module DDP wraps)."""

    def __init__(self, model: ContrastiveClip) -> None:
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.model.embed_images(x), self.model.embed_ids(ids)


def _gathered(run: TrainingRun, rows: torch.Tensor) -> torch.Tensor:
    """Every rank's embeddings in rank order, with their gradients: the InfoNCE of the whole batch."""
    if run.world_size == 1:
        return rows
    from torch.distributed.nn.functional import all_gather

    return torch.cat(all_gather(rows))


def clip_score(model, images, captions: Sequence[str]) -> np.ndarray:
    """CLIP score ``max(100 · cos(E_I(x), E_T(c)), 0)`` of each image–caption pair, Table 4.4 (§4.4.5).

    The convention of torchmetrics' ``CLIPScore`` (the 100-scale on which Table 4.4's
    ~35 values lie); Hessel et al.'s CLIPScore is ``2.5 · max(cos, 0)`` instead.

    Parameters
    ----------
    model
        Anything with ``encode_images(images) → (N, E)`` and ``encode_texts(texts) → (N, E)``
        returning unit-norm rows: :class:`ContrastiveClip` or
        :class:`~semstruct.nn.pretrained_adapters.OpenClipScorer`.
    images : N images in the format ``model.encode_images`` takes
    captions : N strings, caption ``i`` scored against image ``i``

    Returns
    -------
    (N,) float array
        Report the mean ± std over pairs, as Table 4.4 does.
    """
    if isinstance(captions, str) or len(captions) != len(images):
        raise ValueError(f"captions must be a list with one string per image, got {len(captions)} for {len(images)} images")
    cos = (model.encode_images(images) * model.encode_texts(list(captions))).sum(-1)
    return np.maximum(100.0 * cos.double().cpu().numpy(), 0.0)


def r_precision(model, images, prompts_of_images: Sequence[str], prompt_set: Sequence[str]) -> float:
    """CLIP R-Precision (top-1) of DreamFusion, Table 4.1 (§4.4.4).

    Each image retrieves the prompt of ``prompt_set`` whose embedding has the largest
    cosine with its own; the score is the fraction of images that retrieve their own
    prompt. Chance is ``1 / len(prompt_set)``.

    Parameters
    ----------
    model
        As for :func:`clip_score`.
    images : N images in the format ``model.encode_images`` takes
        E.g. renders of generated objects, several views per prompt.
    prompts_of_images : N strings
        The prompt each image was generated from; each must be in ``prompt_set``.
    prompt_set : sequence of distinct strings
        The retrieval candidates (DreamFusion: all prompts of the benchmark).

    Returns
    -------
    float in [0, 1]
    """
    prompts = list(prompt_set)
    if isinstance(prompts_of_images, str) or len(prompts_of_images) != len(images):
        raise ValueError(f"prompts_of_images must be a list with one string per image, got {len(prompts_of_images)} for {len(images)} images")
    if len(set(prompts)) != len(prompts) or not prompts:
        raise ValueError(f"prompt_set must be a non-empty list of distinct prompts, got {len(prompts)} entries, {len(set(prompts))} distinct")
    missing = sorted(set(prompts_of_images) - set(prompts))
    if missing:
        raise ValueError(f"every prompt of prompts_of_images must be in prompt_set; missing {missing[:5]}")
    similarity = model.encode_images(images) @ model.encode_texts(prompts).T  # (N, P)
    truth = torch.tensor([prompts.index(p) for p in prompts_of_images])
    return float((similarity.argmax(1).cpu() == truth).double().mean())
