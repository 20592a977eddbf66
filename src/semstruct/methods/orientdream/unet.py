"""A small text-conditioned UNet ``ε_θ(x_t, t, c)`` for 32×32 and 64×64 images (the SD 2.1 UNet stand-in, §4.4.1).

The layout is Stable Diffusion's at CPU scale (DDPM/ADM UNet): a sinusoidal timestep
embedding and MLP; per resolution level, residual blocks (GroupNorm, SiLU, 3×3
convolutions, the timestep embedding added in between) and, at the lower resolutions,
cross-attention of the image tokens to the text context (keys and values from the
context, padded tokens masked out), followed by a small feed-forward layer; stride-2
convolutions down, nearest-neighbour upsampling up, and one skip connection per level
(the level's last down feature map, concatenated into its first up block; the up block's
3×3 convolution also smooths the upsampled map). A middle block (residual block and
cross-attention) sits at the lowest resolution. It predicts the noise ``ε`` (Eq. (4.5)).
At the defaults (channels 32/48/64, cross-attention at 16×16 and 8×8 for a 32×32 input)
it has 0.68 M parameters; the layout is leaner than DDPM's (one skip per level instead of
one per block) to fit this CPU.

It runs in pixel space: the stand-in has no VAE, so Eq. (4.5)'s latent ``z = E(x)`` is
the image itself, scaled to ``[−1, 1]``.

An optional camera input (``UNetConfig.camera_dim``) goes through a
:class:`~semstruct.methods.orientdream.orientation_encoding.CameraEmbedding` whose output is added to
the timestep embedding, as MVDream conditions on the camera. OrientDream's own
conditioning enters through the context instead (``c′ = c + p``,
:class:`~semstruct.methods.orientdream.orientation_encoding.OrientationEmbedding`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from semstruct.methods.orientdream.orientation_encoding import CameraEmbedding

__all__ = ["UNetConfig", "ConditionalUNet", "timestep_embedding"]


@dataclass(frozen=True, kw_only=True)
class UNetConfig:
    """Hyper-parameters of :class:`ConditionalUNet`.

    Attributes
    ----------
    in_channels : int
        Image channels (3, RGB); the output has as many.
    channels : tuple of int
        Feature channels per resolution level; level ``l`` works at ``1 / 2**l`` of the
        input size, so inputs must be divisible by ``2**(len(channels) − 1)``.
    res_blocks : int
        Residual blocks per level, on the way down and on the way up.
    attention_levels : tuple of int
        Levels with cross-attention after every residual block (the middle block always
        has it). Default: the 16×16 and 8×8 levels of a 32×32 input.
    context_dim : int
        ``D`` of the text context (:class:`~semstruct.nn.text_encoder.TextEncoder` ``dim``).
    heads : int
        Attention heads; must divide the channels of every attention level.
    groups : int
        GroupNorm groups; must divide every level's channels.
    time_dim : int or None
        Width of the timestep embedding; None takes ``4 · channels[0]`` (DDPM).
    camera_dim : int or None
        Length of the optional camera vector (16 for a flattened 4×4 pose, MVDream); None
        for no camera input.
    dropout : float
        Dropout inside the residual blocks.
    """

    in_channels: int = 3
    channels: tuple[int, ...]
    res_blocks: int = 1
    attention_levels: tuple[int, ...] = (1, 2)
    context_dim: int
    heads: int
    groups: int
    time_dim: int | None = None
    camera_dim: int | None = None
    dropout: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(self.channels))
        object.__setattr__(self, "attention_levels", tuple(self.attention_levels))
        ints = {"in_channels": self.in_channels, "res_blocks": self.res_blocks, "context_dim": self.context_dim,
                "heads": self.heads, "groups": self.groups}
        if self.time_dim is not None:
            ints["time_dim"] = self.time_dim
        if self.camera_dim is not None:
            ints["camera_dim"] = self.camera_dim
        for name, value in ints.items():
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"UNetConfig.{name} must be a positive integer, got {value!r}")
        if not self.channels or any(isinstance(c, bool) or int(c) != c or c < 1 for c in self.channels):
            raise ValueError(f"UNetConfig.channels must be a non-empty tuple of positive integers, got {self.channels!r}")
        bad = [c for c in self.channels if c % self.groups]
        if bad:
            raise ValueError(f"UNetConfig.channels must be divisible by groups={self.groups}, got {self.channels!r}")
        if any(not 0 <= level < len(self.channels) for level in self.attention_levels):
            raise ValueError(
                f"UNetConfig.attention_levels must index channels (0 … {len(self.channels) - 1}), got {self.attention_levels!r}"
            )
        attn_channels = [self.channels[level] for level in self.attention_levels] + [self.channels[-1]]
        if any(c % self.heads for c in attn_channels):
            raise ValueError(f"UNetConfig.heads={self.heads} must divide the channels of every attention level, got {attn_channels}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"UNetConfig.dropout must be in [0, 1), got {self.dropout!r}")

    @property
    def time_embed_dim(self) -> int:
        """``time_dim``, or ``4 · channels[0]`` when it is None."""
        return self.time_dim if self.time_dim is not None else 4 * self.channels[0]


def timestep_embedding(t: torch.Tensor, dim: int, max_period: float = 10000.0) -> torch.Tensor:
    """Sinusoidal embedding ``(B, dim)`` of timesteps ``(B,)`` (ADM).

    ``[cos(t f_k), sin(t f_k)]`` with ``f_k = max_period**(−k / (dim / 2))``, ``k < dim / 2``.
    """
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32, device=t.device) / half)
    args = t.float()[:, None] * freqs[None]
    emb = torch.cat([torch.cos(args), torch.sin(args)], dim=-1)
    return F.pad(emb, (0, dim % 2))


class _ResBlock(nn.Module):
    """GroupNorm–SiLU–conv, + projected time embedding, GroupNorm–SiLU–dropout–conv (zero-initialised), + skip."""

    def __init__(self, c_in: int, c_out: int, time_dim: int, groups: int, dropout: float) -> None:
        super().__init__()
        self.norm1 = nn.GroupNorm(groups, c_in)
        self.conv1 = nn.Conv2d(c_in, c_out, 3, padding=1)
        self.time = nn.Linear(time_dim, c_out)
        self.norm2 = nn.GroupNorm(groups, c_out)
        self.dropout = nn.Dropout(dropout)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1)
        nn.init.zeros_(self.conv2.weight)
        nn.init.zeros_(self.conv2.bias)
        self.skip = nn.Conv2d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x: torch.Tensor, emb: torch.Tensor) -> torch.Tensor:
        h = self.conv1(F.silu(self.norm1(x)))
        h = h + self.time(F.silu(emb))[:, :, None, None]
        h = self.conv2(self.dropout(F.silu(self.norm2(h))))
        return self.skip(x) + h


class _CrossAttention(nn.Module):
    """Image tokens attend to the context (padding masked), then a feed-forward layer; zero-initialised output projection."""

    def __init__(self, channels: int, context_dim: int, heads: int, groups: int) -> None:
        super().__init__()
        self.norm = nn.GroupNorm(groups, channels)
        self.ln_attn = nn.LayerNorm(channels)
        self.attn = nn.MultiheadAttention(channels, heads, kdim=context_dim, vdim=context_dim, batch_first=True)
        self.ln_ff = nn.LayerNorm(channels)
        self.ff = nn.Sequential(nn.Linear(channels, 2 * channels), nn.GELU(), nn.Linear(2 * channels, channels))
        self.proj_out = nn.Linear(channels, channels)
        nn.init.zeros_(self.proj_out.weight)
        nn.init.zeros_(self.proj_out.bias)

    def forward(self, x: torch.Tensor, context: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        b, c, hgt, wid = x.shape
        h = self.norm(x).flatten(2).transpose(1, 2)  # (B, HW, C)
        q = self.ln_attn(h)
        h = h + self.attn(q, context, context, key_padding_mask=mask, need_weights=False)[0]
        h = h + self.ff(self.ln_ff(h))
        return x + self.proj_out(h).transpose(1, 2).reshape(b, c, hgt, wid)


class _Block(nn.Module):
    """A residual block, followed by cross-attention where the level has it."""

    def __init__(self, res: _ResBlock, attn: _CrossAttention | None) -> None:
        super().__init__()
        self.res = res
        self.attn = attn

    def forward(self, x, emb, context, mask):
        x = self.res(x, emb)
        return x if self.attn is None else self.attn(x, context, mask)


class ConditionalUNet(nn.Module):
    """Noise predictor ``ε_θ(x_t, t, c[, camera])`` (Eq. (4.5)); see the module docstring for the layout.

    Shapes: ``forward(x (B, C, H, W), t (B,) or int, context (B, L, D), mask (B, L) bool or
    None, camera (B, camera_dim) or None)`` → ``ε̂ (B, C, H, W)``. ``mask`` is True at
    padded context tokens (:meth:`~semstruct.nn.text_encoder.TextEncoder.forward`).
    """

    def __init__(self, config: UNetConfig) -> None:
        super().__init__()
        cfg = self.config = config
        td, g, ch = cfg.time_embed_dim, cfg.groups, cfg.channels
        self.time_mlp = nn.Sequential(nn.Linear(ch[0], td), nn.SiLU(), nn.Linear(td, td))
        self.camera_embed = CameraEmbedding(td, cfg.camera_dim) if cfg.camera_dim is not None else None

        def block(c_in: int, c_out: int, attention: bool) -> _Block:
            attn = _CrossAttention(c_out, cfg.context_dim, cfg.heads, g) if attention else None
            return _Block(_ResBlock(c_in, c_out, td, g, cfg.dropout), attn)

        self.conv_in = nn.Conv2d(cfg.in_channels, ch[0], 3, padding=1)
        self.down = nn.ModuleList()
        self.downsample = nn.ModuleList()
        c = ch[0]
        for level, c_level in enumerate(ch):
            attention = level in cfg.attention_levels
            self.down.append(nn.ModuleList(block(c if i == 0 else c_level, c_level, attention) for i in range(cfg.res_blocks)))
            c = c_level
            if level < len(ch) - 1:
                self.downsample.append(nn.Conv2d(c, c, 3, stride=2, padding=1))
        self.mid = block(c, c, True)
        self.up = nn.ModuleList()
        for level in reversed(range(len(ch))):
            c_in = c + ch[level]  # the skip of the level joins the first block
            attention = level in cfg.attention_levels
            self.up.append(nn.ModuleList(block(c_in if i == 0 else ch[level], ch[level], attention) for i in range(cfg.res_blocks)))
            c = ch[level]
        self.norm_out = nn.GroupNorm(g, c)
        self.conv_out = nn.Conv2d(c, cfg.in_channels, 3, padding=1)
        nn.init.zeros_(self.conv_out.weight)
        nn.init.zeros_(self.conv_out.bias)

    def _check(self, x, t, context, mask, camera) -> torch.Tensor:
        cfg = self.config
        factor = 2 ** (len(cfg.channels) - 1)
        if x.ndim != 4 or x.shape[1] != cfg.in_channels or x.shape[2] % factor or x.shape[3] % factor:
            raise ValueError(
                f"x must have shape (B, {cfg.in_channels}, H, W) with H and W divisible by {factor}, got {tuple(x.shape)}"
            )
        b = x.shape[0]
        t = torch.as_tensor(t, device=x.device)
        t = t.expand(b) if t.ndim == 0 else t
        if tuple(t.shape) != (b,):
            raise ValueError(f"t must be a scalar or have shape ({b},), got {tuple(t.shape)}")
        if context.ndim != 3 or context.shape[0] != b or context.shape[2] != cfg.context_dim:
            raise ValueError(f"context must have shape ({b}, L, {cfg.context_dim}), got {tuple(context.shape)}")
        if mask is not None and (mask.dtype != torch.bool or tuple(mask.shape) != tuple(context.shape[:2])):
            raise ValueError(f"mask must be a bool tensor of shape {tuple(context.shape[:2])}, got {mask.dtype} {tuple(mask.shape)}")
        if (camera is None) != (cfg.camera_dim is None):
            raise ValueError(f"camera must be given exactly when UNetConfig.camera_dim is set (camera_dim={cfg.camera_dim})")
        return t

    def forward(
        self,
        x: torch.Tensor,
        t,
        context: torch.Tensor,
        mask: torch.Tensor | None = None,
        camera: torch.Tensor | None = None,
    ) -> torch.Tensor:
        t = self._check(x, t, context, mask, camera)
        emb = self.time_mlp(timestep_embedding(t, self.config.channels[0]))
        if self.camera_embed is not None:
            emb = emb + self.camera_embed(camera)
        h = self.conv_in(x)
        skips = []
        n_levels = len(self.config.channels)
        for level, blocks in enumerate(self.down):
            for blk in blocks:
                h = blk(h, emb, context, mask)
            skips.append(h)
            if level < n_levels - 1:
                h = self.downsample[level](h)
        h = self.mid(h, emb, context, mask)
        for i, blocks in enumerate(self.up):
            h = torch.cat([h, skips.pop()], dim=1)
            for blk in blocks:
                h = blk(h, emb, context, mask)
            if i < n_levels - 1:
                h = F.interpolate(h, scale_factor=2.0, mode="nearest")
        return self.conv_out(F.silu(self.norm_out(h)))
