"""UniPlane network (§2.3, Fig. 2.3): images → feature volume → per-voxel and per-query predictions.

A fragment's V keyframes go through the MnasNet backbone, are back-projected into the
fragment's voxel grid (mean ⊕ std, §2.3.1) and a small dense 3D CNN trunk gives per-voxel
features. Per-voxel heads predict occupancy, TSDF and PlanarRecon's plane attributes; the
occupied voxels are the keys and values of a transformer decoder whose queries (N learnable
detection queries, optionally preceded by K track queries) each predict a class
{plane, no-object}, a mask embedding and plane parameters (§2.3.2).

Plane parameters are expressed in a *local, camera-facing* convention: the normal ``n``
points to the side of the plane the fragment's cameras are on, and the offset is taken
about the grid centre ``o``: ``n · (x − o) − d_local = 0``, so ``d = d_local + n · o`` in the
world frame, with either sign (see :func:`local_planes` / :func:`world_planes`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from semstruct.methods.uniplane.feature_volume import feature_volume
from semstruct.nn.mnasnet import MnasNetBackbone
from semstruct.nn.volume_conv import VolumeConv3d
from semstruct.types.fragments import Fragment

__all__ = [
    "UniPlaneConfig",
    "UniPlaneNet",
    "VoxelOutput",
    "QueryOutput",
    "normalise_images",
    "grid_center",
    "local_planes",
    "world_planes",
]

IMAGE_MEAN = (0.485, 0.456, 0.406)  # ImageNet statistics, as torchvision's MnasNet expects
IMAGE_STD = (0.229, 0.224, 0.225)


@dataclass(frozen=True, kw_only=True)
class UniPlaneConfig:
    """Architecture of :class:`UniPlaneNet`.

    ``use_std`` adds the multi-view feature std to the volume (Table 2.3 ablation);
    ``use_queries=False`` keeps only the per-voxel heads (the PlanarRecon-style model).
    ``n_queries`` is N (100 in the paper). Chapter 2's sizes come from
    :func:`semstruct.chapters.ch2_uniplane.uniplane_config`; only ``heads`` and the two
    variant switches (no chapter parameters) have defaults.
    """

    alpha: float
    feature_channels: int
    width: int
    trunk_layers: int
    embed_dim: int
    n_queries: int
    decoder_layers: int
    heads: int = 4
    use_std: bool = True
    use_queries: bool = True


@dataclass
class VoxelOutput:
    """Per-voxel predictions over the (X, Y, Z) grid, channels first.

    ``occupancy`` (X, Y, Z) logits; ``tsdf`` (X, Y, Z) in (−1, 1); ``normal`` (3, X, Y, Z) unit;
    ``offset`` (X, Y, Z) local d; ``center`` (3, X, Y, Z) vector to the plane centroid (metres);
    ``embedding`` (E, X, Y, Z); ``features`` (width, X, Y, Z) trunk output; ``seen`` (X, Y, Z)
    bool, inside at least one view's frustum (nothing outside can be occupied).
    """

    occupancy: torch.Tensor
    tsdf: torch.Tensor
    normal: torch.Tensor
    offset: torch.Tensor
    center: torch.Tensor
    embedding: torch.Tensor
    features: torch.Tensor
    seen: torch.Tensor


@dataclass
class QueryOutput:
    """Per-query predictions for Q = K_track + N queries over M occupied voxels.

    ``class_logits`` (Q, 2), column 0 = plane, 1 = no-object; ``mask_logits`` (M, Q);
    ``planes`` (Q, 4) local (n, d_local); ``embeddings`` (Q, width) decoder outputs (the
    next fragment's track queries).
    """

    class_logits: torch.Tensor
    mask_logits: torch.Tensor
    planes: torch.Tensor
    embeddings: torch.Tensor


def normalise_images(colors: np.ndarray) -> torch.Tensor:
    """uint8 images (V, H, W, 3) → float (V, 3, H, W) normalised by the fixed ImageNet mean/std."""
    x = torch.as_tensor(np.ascontiguousarray(colors)).permute(0, 3, 1, 2).float() / 255.0
    return (x - torch.tensor(IMAGE_MEAN)[:, None, None]) / torch.tensor(IMAGE_STD)[:, None, None]


def grid_center(fragment: Fragment) -> np.ndarray:
    """(3,) world centre ``o`` of the fragment's voxel grid, the origin of the local plane offsets."""
    return fragment.origin + (np.array(fragment.dims) - 1) / 2.0 * fragment.voxel_size


def local_planes(planes: np.ndarray, fragment: Fragment) -> np.ndarray:
    """World planes (K, 4) ``n·x − d = 0`` → local camera-facing ``(n, d_local)`` (K, 4) of the fragment."""
    cam = fragment.poses[:, :3, 3].mean(axis=0)
    side = np.sign(planes[:, :3] @ cam - planes[:, 3])
    side[side == 0] = 1.0
    n, d = planes[:, :3] * side[:, None], planes[:, 3] * side
    return np.c_[n, d - n @ grid_center(fragment)]


def world_planes(local: np.ndarray, fragment: Fragment) -> np.ndarray:
    """Local ``(n, d_local)`` (K, 4) → world ``n·x − d = 0`` (K, 4), normals renormalised."""
    n = local[:, :3] / np.maximum(np.linalg.norm(local[:, :3], axis=1, keepdims=True), 1e-9)
    return np.c_[n, local[:, 3] + n @ grid_center(fragment)]


def _conv_block(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(VolumeConv3d(c_in, c_out, 3, bias=False), nn.GroupNorm(4, c_out), nn.ReLU(inplace=True))


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers[:-1])


class UniPlaneNet(nn.Module):
    """Backbone, feature volume, 3D trunk, per-voxel heads and (optionally) the query decoder."""

    def __init__(self, config: UniPlaneConfig):
        super().__init__()
        c = self.config = config
        self.backbone = MnasNetBackbone(c.alpha, c.feature_channels)
        c_in = c.feature_channels * (2 if c.use_std else 1) + 1
        self.trunk = nn.Sequential(*[_conv_block(c_in if i == 0 else c.width, c.width) for i in range(c.trunk_layers)])
        # occupancy 1, tsdf 1, normal 3, offset 1, centre 3, embedding E
        self.voxel_head = nn.Conv3d(c.width, 9 + c.embed_dim, 1)
        if c.use_queries:
            self.position = _mlp([3, c.width, c.width])
            self.queries = nn.Parameter(torch.randn(c.n_queries, c.width) * 0.5)
            layer = nn.TransformerDecoderLayer(c.width, c.heads, dim_feedforward=2 * c.width, dropout=0.0, batch_first=True)
            self.decoder = nn.TransformerDecoder(layer, c.decoder_layers)
            self.class_head = nn.Linear(c.width, 2)
            self.mask_head = _mlp([c.width, c.width, c.embed_dim])
            self.plane_head = _mlp([c.width, c.width, 4])

    def voxels(self, fragment: Fragment) -> VoxelOutput:
        """Per-voxel predictions of one fragment (§2.3.1, §2.3.2 first paragraph)."""
        feats = self.backbone(normalise_images(fragment.colors).to(self.voxel_head.weight.device))
        height, width = fragment.colors.shape[1:3]
        volume, seen = feature_volume(
            feats, fragment.K, (width, height), fragment.poses, fragment.origin, fragment.dims, fragment.voxel_size, use_std=self.config.use_std
        )
        x = self.trunk(volume[None])
        out = self.voxel_head(x)[0]
        return VoxelOutput(
            occupancy=out[0],
            tsdf=torch.tanh(out[1]),
            normal=F.normalize(out[2:5], dim=0),
            offset=out[5],
            center=out[6:9],
            embedding=out[9:],
            features=x[0],
            seen=seen > 0,
        )

    def detect(self, voxels: VoxelOutput, occupied: torch.Tensor, fragment: Fragment, track_queries: torch.Tensor | None = None) -> QueryOutput:
        """Sparse-attention query decoding over the occupied voxels (§2.3.2, §2.3.3).

        Parameters
        ----------
        occupied : torch.Tensor
            (M,) flat indices of the voxels that are keys/values.
        track_queries : torch.Tensor, optional
            (K, width) embeddings of the previous fragment's planes, or None.
        """
        if not self.config.use_queries:
            raise ValueError("this UniPlaneNet was built with use_queries=False")
        width = self.config.width
        keys = voxels.features.reshape(width, -1)[:, occupied].T  # (M, width)
        centres = torch.as_tensor((fragment.centers()[occupied.cpu().numpy()] - grid_center(fragment)) / 2.0, dtype=torch.float32)
        centres = centres.to(keys.device)
        memory = keys + self.position(centres)
        queries = self.queries if track_queries is None else torch.cat([track_queries, self.queries])
        out = self.decoder(queries[None], memory[None])[0]  # (Q, width)
        embed = voxels.embedding.reshape(voxels.embedding.shape[0], -1)[:, occupied].T  # (M, E)
        raw = self.plane_head(out)
        planes = torch.cat([F.normalize(raw[:, :3], dim=1), raw[:, 3:]], dim=1)
        return QueryOutput(self.class_head(out), embed @ self.mask_head(out).T, planes, out)
