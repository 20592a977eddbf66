"""Rendering-loss refinement of textured planes (UniPlane, §2.1, §2.4.3, Fig. 2.1).

UniPlane "refine[s] the generated surface with rendering loss, in which our approach
predicts a set of 3D surfaces whose renderings match the original 2D images" (§2.1), with
"the texture map and height map enabled" (§2.4.3). Here the surfaces are the
:class:`~semstruct.render.plane_render.TexturedPlanes` of a reconstructed plane set and
the renderer is :func:`~semstruct.render.plane_render.render_planes`: Adam fits every
plane's texture (and height map) so that the renderings of the posed input images match
them on the pixels a plane covers.

The plane parameters and supports stay fixed, so which plane each pixel sees is traced
once (:func:`~semstruct.render.plane_render.trace_rays`), every step only re-shades those
hits, and only the texels they can read are parameters; that keeps a step at tens of
milliseconds for a 9-view fragment of a room with ~90 planes.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd
import torch
import trimesh
from torch.nn import functional as F
from semstruct.core.progress import trange

from semstruct.render.plane_render import (
    RayHits,
    Sampler,
    TexturedPlanes,
    bilinear_taps,
    camera_rays,
    shade,
    shade_hits,
    trace_rays,
)

__all__ = [
    "refine_textures",
    "height_regularizer",
    "photometric_error",
    "textured_plane_mesh",
    "textured_scene_mesh",
]


def refine_textures(
    tp: TexturedPlanes,
    images: np.ndarray,
    K: np.ndarray,
    poses: np.ndarray,
    *,
    steps: int = 200,
    lr: float = 0.05,
    height_lr: float = 1e-3,
    height_weight: float = 0.1,
    depths: np.ndarray | None = None,
    depth_weight: float = 1.0,
    depth_cutoff: float = 0.1,
    height_steps: int = 2,
    progress: bool = True,
) -> tuple[TexturedPlanes, pd.DataFrame]:
    """Fit textures and height maps to posed images with the rendering loss of §2.1.

    The loss of a step is, over the pixels a plane covers in any view,

        mean ‖c_render − c_image‖²  +  height_weight · R(h)  [+ depth_weight · mean (z_render − z)²]

    with colours in [0, 1] and ``R`` from :func:`height_regularizer`. The depth term is used
    only when ``depths`` are given, on valid pixels whose residual is below
    ``depth_cutoff`` metres: a larger one means the pixel sees another surface than the
    plane (a support overshooting an occluding edge), which no height can fix and which
    would otherwise dominate the squared error. Textures are clamped to [0, 1] after each
    Adam step; ``height_lr = 0`` keeps the planes flat.

    Only the texels a hit can read (the support grown by one texel, ~5 % of the charts
    of a room) are optimised; the rest keep their values.

    Parameters
    ----------
    tp : TexturedPlanes
        initial planes (e.g. from :func:`~semstruct.render.plane_render.planes_from_set`).
    images : np.ndarray
        (V, H, W, 3) uint8 views.
    K : np.ndarray
        (3, 3) intrinsics of the H × W images.
    poses : np.ndarray
        (V, 4, 4) camera-to-world, OpenCV frame.
    steps, lr, height_lr
        Adam steps and learning rates of texture and height.
    height_weight : float, optional
        weight of the height regulariser.
    depths : np.ndarray, optional
        (V, H, W) z-depth (0 = invalid), optional supervision of the heights.
    depth_weight, depth_cutoff : float, optional
        weight of the depth term and its inlier residual (m).
    height_steps : int, optional
        fixed-point steps of the height correction.
    progress : bool, optional
        show a tqdm bar.

    Returns
    -------
    tuple[TexturedPlanes, pd.DataFrame]
        The refined planes (new tensors, no autograd graph) and the history, one row per
        step: ``step``, ``photometric_mse``, ``height_reg``, ``depth_mse`` (over the
        inliers; NaN without depths) and ``loss``.
    """
    if steps < 0 or lr <= 0 or min(height_lr, height_weight, depth_weight) < 0 or depth_cutoff <= 0:
        raise ValueError(
            f"need steps >= 0, lr > 0, depth_cutoff > 0 and non-negative height_lr, height_weight, depth_weight; "
            f"got {steps}, {lr}, {depth_cutoff}, {height_lr}, {height_weight}, {depth_weight}"
        )
    columns = ["step", "photometric_mse", "height_reg", "depth_mse", "loss"]
    if len(tp) == 0:
        return tp, pd.DataFrame(columns=columns)
    hits, target = _observations(tp, images, K, poses)
    target_depth = None if depths is None else _gather_views(hits, np.asarray(depths, np.float32)[..., None])[:, 0]
    active, slots = _active_texels(tp)
    texture_table, height_table = _channels_last(tp.texture), _channels_last(tp.height)
    texture = texture_table[active].clone().requires_grad_(True)
    height = height_table[active].clone().requires_grad_(height_lr > 0)
    sample_texture = _compact_sampler(texture, texture_table, slots, tp.resolution)
    sample_height = _compact_sampler(height, height_table, slots, tp.resolution)
    groups = [{"params": [texture], "lr": lr}] + ([{"params": [height], "lr": height_lr}] if height_lr > 0 else [])
    optimizer = torch.optim.Adam(groups, fused=True)
    prior = _height_prior(tp, slots)
    history = []
    for step in trange(steps, desc="textures", unit="step", disable=not progress):
        color, t = shade(hits, sample_texture, sample_height, height_steps=height_steps)
        photometric = torch.mean((color - target) ** 2)
        regularizer = prior(height[:, 0]) if height_lr > 0 else torch.tensor(0.0)
        loss = photometric + height_weight * regularizer
        depth_mse = torch.tensor(float("nan"))
        if target_depth is not None:
            residual = t - target_depth
            inlier = (target_depth > 0) & (residual.detach().abs() < depth_cutoff)
            depth_mse = torch.mean(residual[inlier] ** 2) if inlier.any() else residual.sum() * 0.0
            loss = loss + depth_weight * depth_mse
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        with torch.no_grad():
            texture.clamp_(0.0, 1.0)
        history.append((step, photometric.item(), regularizer.item(), depth_mse.item(), loss.item()))
    refined = tp.with_maps(_charts(texture_table, active, texture, tp), _charts(height_table, active, height, tp))
    return refined, pd.DataFrame(history, columns=columns)


def _active_texels(tp: TexturedPlanes) -> tuple[torch.Tensor, torch.Tensor]:
    """Flat indices (A,) of the support texels grown by one (3 × 3), and each texel's slot among them (K·R·R,), −1 if inactive."""
    grown = F.max_pool2d(tp.support.float()[:, None], 3, stride=1, padding=1)[:, 0] > 0
    active = torch.nonzero(grown.reshape(-1)).squeeze(1)
    slots = torch.full((grown.numel(),), -1, dtype=torch.long)
    slots[active] = torch.arange(len(active))
    return active, slots


def _channels_last(maps: torch.Tensor) -> torch.Tensor:
    """Charts (K, C, R, R) as a detached table (K·R·R, C), one row per texel."""
    return maps.detach().permute(0, 2, 3, 1).reshape(-1, maps.shape[1])


def _charts(table: torch.Tensor, active: torch.Tensor, values: torch.Tensor, tp: TexturedPlanes) -> torch.Tensor:
    """Charts (K, C, R, R) from a texel table (K·R·R, C) with the ``active`` rows replaced by ``values`` (A, C)."""
    out = table.clone()
    out[active] = values.detach()
    return out.reshape(len(tp), tp.resolution, tp.resolution, -1).permute(0, 3, 1, 2).contiguous()


def _compact_sampler(values: torch.Tensor, table: torch.Tensor, slots: torch.Tensor, resolution: int) -> Sampler:
    """Bilinear sampler over texels whose active ones read ``values`` (A, C) and the others the fixed ``table`` (K·R·R, C)."""

    def sample(plane: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
        texels, weights = bilinear_taps(plane, uv, resolution)
        slot = slots[texels]
        taps = torch.where((slot >= 0)[..., None], values[slot.clamp(min=0)], table[texels])
        return torch.einsum("nkc,nk->nc", taps, weights)

    return sample


def _observations(tp: TexturedPlanes, images: np.ndarray, K: np.ndarray, poses: np.ndarray) -> tuple[RayHits, torch.Tensor]:
    """Hits of every pixel ray of every view (ray index ``v·H·W + pixel``) and their target colours (N, 3) in [0, 1]."""
    images, poses = np.asarray(images), np.asarray(poses)
    if images.ndim != 4 or images.shape[-1] != 3 or poses.shape != (len(images), 4, 4):
        raise ValueError(f"need images (V, H, W, 3) and poses (V, 4, 4), got {images.shape}, {poses.shape}")
    _, h, w, _ = images.shape
    rays = [camera_rays(K, pose, w, h) for pose in poses]
    origins = torch.cat([o.expand_as(d) for o, d in rays])
    hits = trace_rays(tp, origins, torch.cat([d for _, d in rays]))
    return hits, _gather_views(hits, images.astype(np.float32) / 255.0)


def _gather_views(hits: RayHits, per_pixel: np.ndarray) -> torch.Tensor:
    """Values (N, C) at the hit rays of per-pixel maps (V, H, W, C) laid out like the traced rays."""
    return torch.as_tensor(per_pixel.reshape(-1, per_pixel.shape[-1]))[hits.ray]


def height_regularizer(tp: TexturedPlanes) -> torch.Tensor:
    """Smoothness plus magnitude of the height maps: mean squared slope + mean (h / s)², over the support.

    Slopes are finite differences between 4-neighbouring support texels divided by the
    texel size ``s`` (dimensionless); the magnitude term measures heights in texels. Both
    are 0 for flat planes.
    """
    return _height_prior(tp)(tp.height.reshape(-1))


def _height_prior(tp: TexturedPlanes, slots: torch.Tensor | None = None) -> Callable[[torch.Tensor], torch.Tensor]:
    """:func:`height_regularizer` of ``tp``'s supports as a function of heights stored per texel.

    The heights are a flat vector indexed by texel (``(k·R + i)·R + j``), or by
    ``slots[texel]`` when given (every support texel must have a slot). The support texels
    and their neighbour pairs are found once; the function only gathers them.
    """
    k, r = len(tp), tp.resolution
    index = torch.arange(k * r * r).reshape(k, r, r)
    m = tp.support
    pairs_x, pairs_y = m[:, :, 1:] & m[:, :, :-1], m[:, 1:] & m[:, :-1]
    first = torch.cat([index[:, :, :-1][pairs_x], index[:, :-1][pairs_y]])
    second = torch.cat([index[:, :, 1:][pairs_x], index[:, 1:][pairs_y]])
    texels = index[m]
    inv_texel = 1.0 / tp.texel
    pair_scale, texel_scale = inv_texel[first // (r * r)], inv_texel[texels // (r * r)]
    if slots is not None:
        first, second, texels = slots[first], slots[second], slots[texels]

    def prior(height: torch.Tensor) -> torch.Tensor:
        if len(texels) == 0:
            return height.sum() * 0.0
        slope = torch.mean(((height[first] - height[second]) * pair_scale) ** 2) if len(first) else 0.0
        return slope + torch.mean((height[texels] * texel_scale) ** 2)

    return prior


@torch.no_grad()
def photometric_error(tp: TexturedPlanes, images: np.ndarray, K: np.ndarray, poses: np.ndarray, *, height_steps: int = 2) -> float:
    """Mean absolute colour error in [0, 1] units over the pixels (and channels) a plane covers in the views (V, H, W, 3)."""
    hits, target = _observations(tp, images, K, poses)
    if len(hits.ray) == 0:
        return float("nan")
    color, _ = shade_hits(tp, hits, height_steps=height_steps)
    return float(torch.mean(torch.abs(color - target)))


@torch.no_grad()
def textured_plane_mesh(tp: TexturedPlanes, k: int) -> trimesh.Trimesh:
    """Grid mesh of plane ``k``'s support: one quad (two triangles) per support texel.

    Vertices sit at texel corners, displaced along the normal by the mean height of the
    support texels around them, and carry their mean texture colour (RGBA uint8). Empty
    support gives an empty mesh.
    """
    r, s = tp.resolution, float(tp.texel[k])
    color = _corner_average(tp.texture[k], tp.support[k])
    height = _corner_average(tp.height[k], tp.support[k])[..., 0]
    grid = torch.arange(r + 1, dtype=torch.float32) * s
    n = tp.planes[k, :3]
    vertices = tp.origins[k] + grid[None, :, None] * tp.axes[k, 0] + grid[:, None, None] * tp.axes[k, 1] + height[..., None] * n
    i, j = torch.nonzero(tp.support[k], as_tuple=True)
    a, b, c, d = i * (r + 1) + j, i * (r + 1) + j + 1, (i + 1) * (r + 1) + j, (i + 1) * (r + 1) + j + 1
    # Counter-clockwise in (u, v), so face normals point along +n (u × v = n).
    faces = torch.cat([torch.stack([a, b, d], 1), torch.stack([a, d, c], 1)]).numpy()
    rgba = np.c_[np.round(color.reshape(-1, 3).numpy() * 255).astype(np.uint8), np.full(((r + 1) ** 2, 1), 255, np.uint8)]
    mesh = trimesh.Trimesh(vertices.reshape(-1, 3).numpy(), faces.reshape(-1, 3), vertex_colors=rgba, process=False)
    mesh.remove_unreferenced_vertices()
    return mesh


def _corner_average(maps: torch.Tensor, support: torch.Tensor) -> torch.Tensor:
    """Per texel corner (R + 1, R + 1, C): the mean of ``maps`` (C, R, R) over the up to four support texels (R, R) sharing it."""
    m = support.float()[None]
    return (_corner_sum(maps * m) / _corner_sum(m).clamp(min=1e-12)).permute(1, 2, 0)


def _corner_sum(x: torch.Tensor) -> torch.Tensor:
    """Sum (C, R + 1, R + 1) of the up to four texels of ``x`` (C, R, R) around each texel corner."""
    return F.avg_pool2d(F.pad(x, (1, 1, 1, 1)), 2, stride=1, divisor_override=1)


def textured_scene_mesh(tp: TexturedPlanes) -> trimesh.Trimesh:
    """All planes' :func:`textured_plane_mesh` in one mesh (planes with empty support left out)."""
    meshes = [mesh for mesh in (textured_plane_mesh(tp, k) for k in range(len(tp))) if len(mesh.faces)]
    return trimesh.util.concatenate(meshes) if meshes else trimesh.Trimesh()
