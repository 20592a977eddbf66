"""The prompt rules shared by every segmenter behind :func:`~semstruct.methods.ea3d.segmenter.inference.segment`: one validated prompt per view, in the working frame."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from semstruct.methods.ea3d.segmenter.grounding import ground_boxes
from semstruct.methods.ea3d.segmenter.images import _to_working, _working_size
from semstruct.methods.ea3d.segmenter.networks import TextGrounder

__all__ = ["SegmentPrompts", "prepare_prompts"]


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
