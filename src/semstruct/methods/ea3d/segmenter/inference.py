"""Masks of a prompted part in every view (§5.3.1): :func:`segment`, for point, box and text prompts.

With the chapter's resolution ablation (Fig. 5.6): the image is resized to ``r × r``,
segmented, and the mask logits are resized back.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from semstruct.methods.ea3d.segmenter.images import _check_images, _resize_images, _unit_images
from semstruct.methods.ea3d.segmenter.networks import PartSegmenter, TextGrounder
from semstruct.methods.ea3d.segmenter.prompts import prepare_prompts

__all__ = ["segment"]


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
    device = next(segmenter.parameters()).device
    for start in range(0, len(idx), 64):
        chunk = idx[start : start + 64]
        coords = torch.from_numpy(prompts.coords[chunk]).float().to(device)
        channels = segmenter.encode_prompts(prompts.size, **{prompts.kind: coords})
        logits = segmenter(x[chunk].to(device), channels)[:, None].cpu()
        if prompts.size != (h, w):
            logits = F.interpolate(logits, size=(h, w), mode="bilinear", align_corners=False)
        masks[chunk] = (logits[:, 0] > 0).numpy()
    return masks
