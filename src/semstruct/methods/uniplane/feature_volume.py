"""Feature volume construction (§2.3.1, Fig. 2.2): back-project 2D features into a voxel grid.

Every voxel centre is projected into every view; the bilinearly sampled features of the
views that see it are averaged (NeuralRecon / PlanarRecon) and, for UniPlane, their
population standard deviation is concatenated: a voxel on a surface receives the same
feature from every view (low std), a free-space voxel mixes different surface points (high
std). The last channel is the fraction of views that see the voxel.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

__all__ = ["feature_volume", "project_voxels"]


def _as_tensor(x, dtype=torch.float32) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x), dtype=dtype)


def project_voxels(
    centers: torch.Tensor, K: torch.Tensor, poses: torch.Tensor, size: tuple[int, int]
) -> tuple[torch.Tensor, torch.Tensor]:
    """Pixel coordinates ``(V, N, 2)`` of N world points in V views and their validity ``(V, N)`` bool.

    ``K`` (3, 3) is for images of ``size = (w, h)`` with pixel centres at integer
    coordinates; ``poses`` (V, 4, 4) are camera-to-world (OpenCV). A projection is valid if
    it lies in front of the camera (z > 0) and within ``[0, w − 1] × [0, h − 1]``.
    """
    R, t = poses[:, :3, :3], poses[:, :3, 3]
    cam = torch.einsum("vji,vnj->vni", R, centers[None] - t[:, None])  # Rᵀ (x − t)
    z = cam[..., 2]
    zs = z.clamp_min(1e-6)
    uv = torch.stack([K[0, 0] * cam[..., 0] / zs + K[0, 2], K[1, 1] * cam[..., 1] / zs + K[1, 2]], dim=-1)
    w, h = size
    valid = (z > 1e-6) & (uv[..., 0] >= 0) & (uv[..., 0] <= w - 1) & (uv[..., 1] >= 0) & (uv[..., 1] <= h - 1)
    return uv, valid


def _feature_intrinsics(K: np.ndarray, image_size: tuple[int, int], feature_size: tuple[int, int]) -> np.ndarray:
    """``K`` of the W × H image rescaled to the w × h feature map (pixel centres at integer coordinates)."""
    sx, sy = feature_size[0] / image_size[0], feature_size[1] / image_size[1]
    out = np.array(K, dtype=np.float64)
    out[0, 0], out[0, 2] = out[0, 0] * sx, (out[0, 2] + 0.5) * sx - 0.5
    out[1, 1], out[1, 2] = out[1, 1] * sy, (out[1, 2] + 0.5) * sy - 0.5
    return out


def feature_volume(
    features: torch.Tensor,
    K: np.ndarray,
    image_size: tuple[int, int],
    poses: np.ndarray,
    origin: np.ndarray,
    dims: tuple[int, int, int],
    voxel_size: float,
    *,
    use_std: bool = True,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Average (and std) of the multi-view features at every voxel centre (§2.3.1).

    Parameters
    ----------
    features : torch.Tensor
        (V, C, h, w) feature maps of V views (differentiable).
    K : np.ndarray
        (3, 3) intrinsics of the W × H images, ``image_size = (W, H)``.
    poses : np.ndarray
        (V, 4, 4) camera-to-world, OpenCV frame.
    origin : np.ndarray
        (3,) centre of voxel (0, 0, 0); dims (X, Y, Z); voxel_size in metres.
    use_std : bool, optional
        concatenate the population std over the valid views (UniPlane); False
        gives PlanarRecon's mean-only volume (the Table 2.3 ablation).

    Returns
    -------
    tuple[torch.Tensor, torch.Tensor]
        ``volume`` (C·(2 if use_std else 1) + 1, X, Y, Z): mean ⊕ std ⊕ fraction of the V views
        that see the voxel, all 0 for unseen voxels; ``seen`` (X, Y, Z) int64 number of views.
    """
    V, C, h, w = features.shape
    if np.shape(poses) != (V, 4, 4) or np.shape(K) != (3, 3):
        raise ValueError(f"features (V, C, h, w) need poses (V, 4, 4) and K (3, 3); got {features.shape}, {np.shape(poses)}, {np.shape(K)}")
    X, Y, Z = (int(n) for n in dims)
    idx = torch.stack(torch.meshgrid(torch.arange(X), torch.arange(Y), torch.arange(Z), indexing="ij"), dim=-1).reshape(-1, 3)
    centers = _as_tensor(origin, torch.float64) + idx.double() * voxel_size
    Kf = _as_tensor(_feature_intrinsics(K, image_size, (w, h)), torch.float64)
    uv, valid = project_voxels(centers, Kf, _as_tensor(poses, torch.float64), (w, h))
    grid = torch.stack([2 * uv[..., 0] / max(w - 1, 1) - 1, 2 * uv[..., 1] / max(h - 1, 1) - 1], dim=-1)
    # the projection runs in float64 on the CPU; the sampling where the features are
    grid = torch.where(valid[..., None], grid, torch.zeros_like(grid)).to(device=features.device, dtype=features.dtype)
    sampled = F.grid_sample(features, grid[:, None], mode="bilinear", align_corners=True)[:, :, 0]  # (V, C, N)
    mask = valid.to(device=features.device, dtype=features.dtype)[:, None]  # (V, 1, N)
    count = mask.sum(0)  # (1, N)
    denom = count.clamp_min(1.0)
    mean = (sampled * mask).sum(0) / denom
    parts = [mean]
    if use_std:
        var = (((sampled - mean) ** 2) * mask).sum(0) / denom
        parts.append(torch.sqrt(var.clamp_min(1e-12)) * (count > 0))
    parts.append(count / V)
    volume = torch.cat(parts, dim=0).reshape(-1, X, Y, Z)
    return volume, count[0].long().reshape(X, Y, Z)
