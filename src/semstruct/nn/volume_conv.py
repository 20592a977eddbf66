"""A 'same'-padded 3D convolution that keeps a single volume on PyTorch's fast CPU kernel.

PyTorch's CPU dispatch sends an unstrided, undilated 3D convolution of a batch of one to its
reference kernel (``_ConvBackend.Slow3d``, im2col + GEMM) and a batch of two or more to
oneDNN. For UniPlane's trunk (one fragment volume per step, 3 × 3 × 3 kernels, 16–32
channels, about 30 × 20 × 12 voxels) forward and backward together are about 2.5× faster
on one thread this way (``benchmarks/bench_volume_conv.py``).
:class:`VolumeConv3d` therefore convolves a batch of one as two halves of the volume along
its first spatial axis, each with the ``k − 1`` voxels of zero-padded context the kernel
needs: the output is the one-volume convolution's, up to float rounding.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["VolumeConv3d"]


class VolumeConv3d(nn.Conv3d):
    """``nn.Conv3d(in_channels, out_channels, kernel_size, padding=kernel_size // 2)`` for volumes ``(B, C, D, H, W)``.

    Same parameters and state dict as that ``nn.Conv3d``; ``kernel_size`` is odd, stride and
    dilation 1. A CPU batch of one with ``D >= 2`` runs as two overlapping halves (see the module).
    """

    def __init__(self, in_channels: int, out_channels: int, kernel_size: int, *, bias: bool = True) -> None:
        if kernel_size < 1 or kernel_size % 2 == 0:
            raise ValueError(f"VolumeConv3d needs an odd kernel_size, got {kernel_size}")
        super().__init__(in_channels, out_channels, kernel_size, padding=kernel_size // 2, bias=bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        depth = x.shape[2]
        if x.shape[0] != 1 or x.device.type != "cpu" or depth < 2:
            return super().forward(x)
        p = self.padding[0]
        padded = F.pad(x, (p,) * 6)
        half = (depth + 1) // 2  # output planes of each half; they share 2·half − depth when depth is odd
        halves = torch.cat([padded[:, :, : half + 2 * p], padded[:, :, depth - half :]])
        y = F.conv3d(halves, self.weight, self.bias)
        return torch.cat([y[:1], y[1:, :, 2 * half - depth :]], dim=2)
