"""Text → boxes with a :class:`~semstruct.methods.ea3d.segmenter.networks.TextGrounder` (§5.4.1): relevance maps to boxes, in the images' pixels."""

from __future__ import annotations

import numpy as np
import torch
from scipy import ndimage

from semstruct.methods.ea3d.segmenter.images import _check_images, _resize_images, _to_working, _unit_images, _working_size
from semstruct.methods.ea3d.segmenter.networks import TextGrounder

__all__ = ["relevance_boxes", "ground_boxes"]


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
    device = next(grounder.parameters()).device
    return np.concatenate([relevance_boxes(grounder(xb.to(device), ib.to(device))) for xb, ib in zip(x.split(64), ids.split(64))])
