"""Image tensors and pixel frames of the segmenter: uint8 views in, ``[−1, 1]`` tensors at a working size.

Pixel conventions: pixel centres at integer coordinates (OpenCV, as
:mod:`semstruct.render.raycast`); a point is ``(x, y)``; a box ``(x0, y0, x1, y1)`` covers
the pixels whose centres satisfy ``x0 ≤ x ≤ x1`` and ``y0 ≤ y ≤ y1`` (the box of a mask is
its min/max column and row). Resizing an ``H × W`` image to ``h × w`` maps ``x`` to
``(x + ½)·w/W − ½``.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from semstruct.methods.ea3d.segmenter._checks import _positive_int


def _check_images(images) -> np.ndarray:
    images = np.asarray(images)
    if images.dtype != np.uint8 or images.ndim != 4 or images.shape[-1] != 3 or min(images.shape[1:3]) < 4:
        raise ValueError(f"images must be uint8 (N, H, W, 3) with H, W >= 4, got {images.dtype} {images.shape}")
    return images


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


def _working_size(images: np.ndarray, resolution) -> tuple[int, int]:
    if resolution is None:
        return images.shape[1], images.shape[2]
    return (_positive_int(resolution, "resolution"),) * 2


def _to_working(coords: np.ndarray, src: tuple[int, int], dst: tuple[int, int]) -> np.ndarray:
    """Pixel coordinates ``(..., 2k)`` (x, y pairs) of an ``src = (H, W)`` image in a ``dst`` image."""
    scale = np.tile([dst[1] / src[1], dst[0] / src[0]], coords.shape[-1] // 2)
    return (coords + 0.5) * scale - 0.5
