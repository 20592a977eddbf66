"""The two networks of the segmenter: :class:`PartSegmenter` (the SAM stand-in) and :class:`TextGrounder` (the Grounding DINO stand-in).

* :class:`PartSegmenter`, a small UNet that takes the RGB image and prompt channels (a
  Gaussian heat map at the clicked point, at a narrow and a wide scale, and a filled box)
  at every level, and gives mask logits at the input resolution. Like SAM's mask decoder,
  which ends in a dot product between per-pixel embeddings and the prompt's output token,
  it also predicts unit per-pixel embeddings and scores each pixel by its cosine to the
  embedding under the click;
* :class:`TextGrounder`, a UNet whose per-pixel features are scored against a learned
  embedding of the prompt's noun; the box is the bounding box of the largest connected
  component of the relevance map above 0.5 (:func:`~semstruct.methods.ea3d.segmenter.grounding.relevance_boxes`).

Both are built on :class:`semstruct.nn.unet.UNet`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from semstruct.methods.ea3d.segmenter._checks import _channels, _positive_int
from semstruct.methods.ea3d.segmenter.images import _resize_images
from semstruct.nn.text_encoder import SPECIAL_TOKENS, CaptionTokenizer
from semstruct.nn.unet import UNet

__all__ = ["PartSegmenter", "TextGrounder"]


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
        self.net = UNet(3, 1 + self.embed_dim, self.channels, guide_channels=self.prompt_channels)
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
        device = (points if points is not None else boxes).device
        axis = lambda n: torch.arange(n, dtype=torch.float32, device=device)  # noqa: E731
        v, u = torch.meshgrid(axis(h), axis(w), indexing="ij")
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
        self.net = UNet(3, self.embed_dim, self.channels)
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
