"""Training losses of the segmenter and the grounder: mask BCE + soft Dice, and the segmenter's prototype grouping loss."""

from __future__ import annotations

import torch
import torch.nn.functional as F

_GROUPING_TEMPERATURE = 0.1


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
