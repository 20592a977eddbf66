"""The 3D ResNet-18 cut classifier of §6.4.1 (Fig. 6.2) and its input and projection heads.

Each clip is given as RGB (3 × 16 × 112 × 112), optical flow (2 channels) and Mask R-CNN
labels (81 classes) projected to 3 channels by a 1 × 1 × 1 convolution
(:class:`MaskProjection`); the 8 concatenated channels go through a 3D ResNet-18
(:class:`R3D18`) that does binary classification. For the contrastive training of §6.4.2
the pooled features pass through :class:`ProjectionHead`, whose unit-norm output feeds
:func:`semstruct.nn.losses.supcon_loss` (Eq. (6.1)).

torchvision's ``r3d_18`` does not import beside this torch build, so the network is written
here with the same layer list: BasicStem (3×7×7 convolution, stride (1, 2, 2)), four stages
of two BasicBlocks with full 3×3×3 convolutions, strides 1, 2, 2, 2 (in time and space),
BatchNorm3d, ReLU, global average pooling and a linear head. At ``width=1.0`` with 3 input
channels the body has 33,166,272 parameters, torchvision's count without its 400-way head.
``width`` scales every channel count (0.25 gives 16/32/64/128) so that the CPU can train it.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

# Channels of the stem and of stages 1–4 at width 1.0, and the stage strides.
_BASE_CHANNELS = (64, 128, 256, 512)
_STAGE_STRIDES = (1, 2, 2, 2)
_BLOCKS_PER_STAGE = 2


def _scaled(channels: int, width: float) -> int:
    return max(1, int(round(channels * width)))


class BasicStem(nn.Sequential):
    """Conv 3×7×7 (stride (1, 2, 2), padding (1, 3, 3)), BatchNorm3d, ReLU.

    Maps ``[B, in_channels, T, H, W]`` to ``[B, out_channels, T, ⌈H/2⌉, ⌈W/2⌉]``; the
    temporal resolution is kept, as in torchvision's R3D stem.
    """

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__(
            nn.Conv3d(in_channels, out_channels, (3, 7, 7), stride=(1, 2, 2), padding=(1, 3, 3), bias=False),
            nn.BatchNorm3d(out_channels),
            nn.ReLU(inplace=True),
        )


class BasicBlock(nn.Module):
    """Residual block of two 3×3×3 convolutions: relu(bn(conv(relu(bn(conv(x))))) + shortcut(x)).

    The first convolution carries ``stride`` in time and space; the shortcut is the identity,
    or a strided 1×1×1 convolution with BatchNorm3d when the shape changes.
    ``[B, in_channels, T, H, W] → [B, out_channels, ⌈T/s⌉, ⌈H/s⌉, ⌈W/s⌉]``.
    """

    def __init__(self, in_channels: int, out_channels: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv3d(in_channels, out_channels, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm3d(out_channels)
        self.conv2 = nn.Conv3d(out_channels, out_channels, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm3d(out_channels)
        if stride != 1 or in_channels != out_channels:
            self.shortcut: nn.Module = nn.Sequential(
                nn.Conv3d(in_channels, out_channels, 1, stride=stride, bias=False),
                nn.BatchNorm3d(out_channels),
            )
        else:
            self.shortcut = nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = F.relu(self.bn1(self.conv1(x)), inplace=True)
        out = self.bn2(self.conv2(out))
        return F.relu(out + self.shortcut(x), inplace=True)


class R3D18(nn.Module):
    """3D ResNet-18 classifier of §6.4.1 (Fig. 6.2).

    Shapes: ``forward``: ``[B, in_channels, T, H, W] → [B, n_outputs]`` logits.
    ``embed``: ``[B, in_channels, T, H, W] → [B, feat_dim]`` pooled features,
    ``feat_dim = round(512 · width)``.

    Parameters
    ----------
    in_channels : int, optional
        input channels; 8 for RGB + flow + projected mask (3 + 2 + 3).
    width : float, optional
        channel multiplier; 1.0 gives 64/128/256/512 channels, 0.25 gives 16/32/64/128.
    n_outputs : int, optional
        classes of the linear head (2 for the start / end cut tasks).
    stem_pool : bool, optional
        add a 3×3×3 max-pool of stride 2 after the stem. Off by default
        (torchvision's R3D); on, the feature maps have exactly the sizes printed in
        Fig. 6.2 (64×8×28×28 after stage 1 down to 512×1×4×4 for a 16×112×112 clip),
        as in the Kinetics 3D-ResNets the dissertation's figure follows. It adds no
        parameters.
    """

    def __init__(self, in_channels: int = 8, width: float = 1.0, n_outputs: int = 2, stem_pool: bool = False) -> None:
        super().__init__()
        if width <= 0:
            raise ValueError(f"width must be positive, got {width}")
        channels = [_scaled(c, width) for c in _BASE_CHANNELS]
        self.stem = BasicStem(in_channels, channels[0])
        self.pool = nn.MaxPool3d(3, stride=2, padding=1) if stem_pool else nn.Identity()
        stages = []
        previous = channels[0]
        for out_channels, stride in zip(channels, _STAGE_STRIDES):
            blocks = [BasicBlock(previous, out_channels, stride)]
            blocks += [BasicBlock(out_channels, out_channels) for _ in range(_BLOCKS_PER_STAGE - 1)]
            stages.append(nn.Sequential(*blocks))
            previous = out_channels
        self.layer1, self.layer2, self.layer3, self.layer4 = stages
        self.feat_dim = channels[-1]
        self.fc = nn.Linear(self.feat_dim, n_outputs)
        self._init_weights()

    def _init_weights(self) -> None:
        # torchvision's video ResNet initialisation, so training behaves like the reference.
        for module in self.modules():
            if isinstance(module, nn.Conv3d):
                nn.init.kaiming_normal_(module.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(module, nn.BatchNorm3d):
                nn.init.ones_(module.weight)
                nn.init.zeros_(module.bias)
            elif isinstance(module, nn.Linear):
                nn.init.normal_(module.weight, 0, 0.01)
                nn.init.zeros_(module.bias)

    def feature_maps(self, x: torch.Tensor) -> list[torch.Tensor]:
        """The stem output and the four stage outputs, ``[B, C_k, T_k, H_k, W_k]`` each (cf. Fig. 6.2)."""
        if x.dim() != 5:
            raise ValueError(f"x must be [B, C, T, H, W], got shape {tuple(x.shape)}")
        maps = [self.stem(x)]
        out = self.pool(maps[0])
        for stage in (self.layer1, self.layer2, self.layer3, self.layer4):
            out = stage(out)
            maps.append(out)
        return maps

    def embed(self, x: torch.Tensor) -> torch.Tensor:
        """Globally average-pooled last-stage features, ``[B, C, T, H, W] → [B, feat_dim]``."""
        return self.feature_maps(x)[-1].mean(dim=(2, 3, 4))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Class logits, ``[B, C, T, H, W] → [B, n_outputs]``."""
        return self.fc(self.embed(x))


class ProjectionHead(nn.Module):
    """MLP projection for contrastive training (§6.4.2): Linear, ReLU, Linear, L2-normalise.

    ``[B, in_dim] → [B, out_dim]`` with unit-norm rows, ready for
    :func:`semstruct.nn.losses.supcon_loss` (Eq. (6.1)). The hidden layer has
    ``hidden_dim`` units (default ``in_dim``, as in SupContrast's "mlp" head).
    """

    def __init__(self, in_dim: int, out_dim: int = 128, hidden_dim: int | None = None) -> None:
        super().__init__()
        hidden = in_dim if hidden_dim is None else hidden_dim
        self.mlp = nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, out_dim))

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.mlp(h), dim=1)


class MaskProjection(nn.Module):
    """1×1×1 convolution from one-hot Mask R-CNN label maps to ``out_channels`` (§6.4.1).

    Applied to integer label maps ``[B, T, H, W]`` with values in ``[0, n_classes)``
    (81 COCO classes including background), returns ``[B, out_channels, T, H, W]`` equal to
    ``conv(one_hot(labels))`` with a ``Conv3d(n_classes, out_channels, 1)``. A 1×1×1
    convolution of a one-hot vector selects one column of its weight, so the column is
    gathered directly: the same values and gradients without materialising the 81-channel
    one-hot tensor (27× the memory of the output; 520 MB for a batch of 8 clips at
    16×112×112).
    """

    def __init__(self, n_classes: int = 81, out_channels: int = 3) -> None:
        super().__init__()
        self.n_classes = n_classes
        self.conv = nn.Conv3d(n_classes, out_channels, 1)

    def forward(self, labels: torch.Tensor) -> torch.Tensor:
        if labels.dim() != 4 or labels.dtype.is_floating_point:
            raise ValueError(f"labels must be an integer [B, T, H, W] map, got {labels.dtype} {tuple(labels.shape)}")
        if labels.numel() and (labels.min() < 0 or labels.max() >= self.n_classes):
            raise ValueError(f"labels must lie in [0, {self.n_classes})")
        columns = self.conv.weight.flatten(1).T  # [n_classes, out_channels]
        # index_select rather than F.embedding: the same rows, and its backward (an index_add) is ~6x
        # faster on the CPU than embedding's dense backward for these few classes over many pixels.
        projected = columns.index_select(0, labels.reshape(-1).long()).view(*labels.shape, -1) + self.conv.bias  # [B, T, H, W, out]
        return projected.permute(0, 4, 1, 2, 3).contiguous()
