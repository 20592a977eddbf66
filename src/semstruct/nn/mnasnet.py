"""MnasNet 2D backbone of UniPlane / PlanarRecon (§2.3.1), in torchvision's module layout.

The blocks, indices and parameter names follow ``torchvision.models.mnasnet.MNASNet``
(version 2: the stem is depth-scaled too), so that ``layers.*`` tensors of a local
torchvision checkpoint (e.g. ``mnasnet1_0`` ImageNet weights) load one to one. Like
NeuralRecon / PlanarRecon's ``MnasMulti``, the network is truncated after a low stage:
``layers[0..8]`` end at stride 4, ``layers[0..9]`` at stride 8. A 1 × 1 convolution maps
the last stage to ``out_channels``.

BatchNorm momentum: torchvision uses TensorFlow's 0.9997 (``momentum = 3e-4`` in PyTorch),
tuned for ImageNet-length training; this backbone is trained from scratch in a few hundred
steps, so the default is PyTorch's 0.1 (running statistics only, no key changes).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from semstruct.core.checkpoint import load_checkpoint

__all__ = ["MnasNetBackbone", "mnasnet_depths", "load_mnasnet_weights"]

# (kernel, stride, expansion, repeats) of torchvision's six inverted-residual stacks, layers[8..13].
_STACKS = [(3, 2, 3, 3), (5, 2, 3, 3), (5, 2, 6, 3), (3, 1, 6, 2), (5, 2, 6, 4), (3, 1, 6, 1)]
# Index of the last ``layers`` entry kept for each output stride.
_LAST_LAYER = {4: 8, 8: 9, 16: 11}


def _round_to_multiple_of(val: float, divisor: int, round_up_bias: float = 0.9) -> int:
    """torchvision's asymmetric rounding: round to a multiple of ``divisor``, up unless within 10 %."""
    new_val = max(divisor, int(val + divisor / 2) // divisor * divisor)
    return new_val if new_val >= round_up_bias * val else new_val + divisor


def mnasnet_depths(alpha: float) -> list[int]:
    """The 8 channel widths (stem conv, stem projection, six stacks) at depth multiplier ``alpha``."""
    if alpha <= 0:
        raise ValueError(f"alpha must be positive, got {alpha}")
    return [_round_to_multiple_of(d * alpha, 8) for d in (32, 16, 24, 40, 80, 96, 192, 320)]


class _InvertedResidual(nn.Module):
    """MnasNet block: 1 × 1 expand, k × k depthwise (stride), 1 × 1 linear projection; residual if shapes agree."""

    def __init__(self, in_ch: int, out_ch: int, kernel_size: int, stride: int, expansion: int, bn_momentum: float):
        super().__init__()
        mid = in_ch * expansion
        self.apply_residual = in_ch == out_ch and stride == 1
        self.layers = nn.Sequential(
            nn.Conv2d(in_ch, mid, 1, bias=False),
            nn.BatchNorm2d(mid, momentum=bn_momentum),
            nn.ReLU(inplace=True),
            nn.Conv2d(mid, mid, kernel_size, padding=kernel_size // 2, stride=stride, groups=mid, bias=False),
            nn.BatchNorm2d(mid, momentum=bn_momentum),
            nn.ReLU(inplace=True),
            nn.Conv2d(mid, out_ch, 1, bias=False),
            nn.BatchNorm2d(out_ch, momentum=bn_momentum),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers(x) + x if self.apply_residual else self.layers(x)


def _stack(in_ch: int, out_ch: int, kernel_size: int, stride: int, expansion: int, repeats: int, bn_momentum: float) -> nn.Sequential:
    first = _InvertedResidual(in_ch, out_ch, kernel_size, stride, expansion, bn_momentum)
    rest = [_InvertedResidual(out_ch, out_ch, kernel_size, 1, expansion, bn_momentum) for _ in range(repeats - 1)]
    return nn.Sequential(first, *rest)


def _layers(alpha: float, last: int, bn_momentum: float) -> list[nn.Module]:
    d = mnasnet_depths(alpha)
    stem: list[nn.Module] = [
        nn.Conv2d(3, d[0], 3, padding=1, stride=2, bias=False),
        nn.BatchNorm2d(d[0], momentum=bn_momentum),
        nn.ReLU(inplace=True),
        nn.Conv2d(d[0], d[0], 3, padding=1, stride=1, groups=d[0], bias=False),
        nn.BatchNorm2d(d[0], momentum=bn_momentum),
        nn.ReLU(inplace=True),
        nn.Conv2d(d[0], d[1], 1, padding=0, stride=1, bias=False),
        nn.BatchNorm2d(d[1], momentum=bn_momentum),
    ]
    stacks = [_stack(d[i + 1], d[i + 2], *_STACKS[i], bn_momentum) for i in range(last - 7)]
    return stem + stacks


class MnasNetBackbone(nn.Module):
    """Truncated MnasNet: normalised images ``(B, 3, H, W)`` → features ``(B, out_channels, H/s, W/s)``.

    Parameters
    ----------
    alpha : float, optional
        depth multiplier (torchvision ``mnasnet0_5`` … ``mnasnet1_3``).
    out_channels : int, optional
        channels of the 1 × 1 output convolution.
    stride : int, optional
        output stride, 4 (``layers[0..8]``, NeuralRecon's ``conv0``), 8 or 16.
    bn_momentum : float, optional
        BatchNorm momentum (see module docstring).
    """

    def __init__(self, alpha: float = 0.5, out_channels: int = 16, stride: int = 4, *, bn_momentum: float = 0.1):
        super().__init__()
        if stride not in _LAST_LAYER:
            raise ValueError(f"stride must be one of {sorted(_LAST_LAYER)}, got {stride}")
        self.alpha, self.stride = alpha, stride
        self.layers = nn.Sequential(*_layers(alpha, _LAST_LAYER[stride], bn_momentum))
        self.out = nn.Conv2d(mnasnet_depths(alpha)[_LAST_LAYER[stride] - 6], out_channels, 1)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.out(self.layers(images))


def load_mnasnet_weights(backbone: MnasNetBackbone, path: str | Path) -> MnasNetBackbone:
    """Copy every ``layers.*`` tensor of the truncated backbone from a torchvision MnasNet state dict.

    The file is a plain ``state_dict`` (``torch.save(model.state_dict())``, as torchvision's
    released ``.pth`` files are); keys the backbone lacks (deeper stages, ``classifier.*``)
    are ignored, the 1 × 1 output convolution keeps its initialisation.

    Raises
    ------
    FileNotFoundError
        if ``path`` does not exist.
    ValueError
        naming the file, when it is not a readable state dict
        (:class:`~semstruct.core.checkpoint.CheckpointError`), and the first missing key or
        the first key whose shape differs (a checkpoint of another depth multiplier ``alpha``).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no MnasNet checkpoint at {path}")
    source = load_checkpoint(path, "torchvision MnasNet state dict")
    # Older releases were saved before BatchNorm had ``num_batches_tracked``; that counter may be absent.
    own = {k: v for k, v in backbone.state_dict().items() if k.startswith("layers.")}
    own = {k: v for k, v in own.items() if k in source or not k.endswith("num_batches_tracked")}
    for key, tensor in own.items():
        if key not in source:
            raise ValueError(f"{path}: checkpoint has no key {key!r} (expected shape {tuple(tensor.shape)})")
        if source[key].shape != tensor.shape:
            raise ValueError(
                f"{path}: {key!r} has shape {tuple(source[key].shape)} in the checkpoint but {tuple(tensor.shape)} "
                f"in the backbone (alpha={backbone.alpha}); the checkpoint is of another depth multiplier"
            )
    backbone.load_state_dict({k: source[k] for k in own}, strict=False)
    return backbone
