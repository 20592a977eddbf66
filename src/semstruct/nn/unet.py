"""A small guided UNet: encoder–decoder with skip connections and a prompt map fed to every level.

Chapter 5's promptable part segmenter and text grounder
(:mod:`semstruct.methods.ea3d.segmenter`) are both built on it; it knows nothing of
prompts or parts, only images in and per-pixel outputs at the same size.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["UNet"]


class UNet(nn.Module):
    """Encoder–decoder with skip connections: ``(B, in, H, W)`` → ``(B, out, H, W)`` for any ``H, W``.

    Level ``l`` works at ``H / 2^l`` with ``channels[l]`` features, two 3×3 conv + ReLU
    layers per level (He initialisation: without normalisation layers the default init
    shrinks the signal layer by layer and training stalls); the decoder upsamples
    bilinearly to the skip's size (so odd sizes work) and fuses by concatenation.
    ``guide`` maps ``(B, G, H, W)`` (the prompt) are max-pooled to every level and
    concatenated to each block's input, so deep layers see the prompt directly.

    Parameters
    ----------
    in_channels : int
        Channels of the input image.
    out_channels : int
        Channels of the output map (a 1×1 convolution head).
    channels : sequence of int
        Widths per level, at least two.
    guide_channels : int, optional
        ``G``, the channels of the ``guide`` map; 0 for a UNet without one.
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
