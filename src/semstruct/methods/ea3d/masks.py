"""EA3D §5.3.1: 3D masks of prompted parts as occupancy fields distilled from per-view 2D segmentations.

Given an object's radiance field (the initial NeRF) and, for N views, the segmenter's
binary maps ``S_i`` of each prompted part, EA3D fits one occupancy network per prompted
part (``O_m``; several for multi-part edits, §5.3.3) and one for the rest of the object
(``O_r``):

* the NeRF's depth along each ray, Eq. (5.3), ``h = Σ T_i α_i t_i / Σ T_i α_i`` with
  ``α_i = 1 − exp(−σ_i δ_i)`` (:func:`expected_depth`), thresholded into the object mask
  ``M``, Eq. (5.4) (:func:`object_mask`), and the rest mask ``M_r = M ∧ ¬S``, Eq. (5.5)
  (:func:`rest_mask`; with several parts ``S`` is their union);
* each occupancy network is rendered into 2D by the maximum along the ray, Eqs. (5.1)–(5.2)
  (:func:`max_along_ray`);
* the local loss, Eq. (5.6), ``‖S − B_m‖² + ‖M_r − B_r‖²`` per ray, and the global loss,
  Eq. (5.7), ``‖(O_m + O_r) − O_nerf‖²`` per sample, with the NeRF's clamped occupancy
  ``O_nerf = min(max(1 − e^{−Δσ}, 0), 1)``, Eq. (5.8) (:func:`nerf_occupancy`), summed as
  Eq. (5.9) (:func:`fit_occupancy_fields`).

Two readings, stated where the text leaves room: Eq. (5.3) is undefined on rays that miss
the object (both sums vanish) and gives the full depth to a ray with any trace of density,
so :func:`expected_depth` adds ``ε`` to the denominator: a ray of opacity ``o`` and depth
``d`` gets ``h = o d / (o + ε)``, which goes to 0 on empty rays and to ``d`` on opaque
ones. With the default ``ε = 0.5`` and ``λ = 1`` (cameras 2.5 from the centre) a ray is
object when ``o ≳ 0.4``; with ``ε = 10⁻³`` faint floaters of opacity 0.005 already were, and
the mask's IoU with the true silhouette fell from 0.99 to 0.71. The mask threshold ``λ`` of
Eq. (5.4) is thus a depth in world units, while the ``λ`` of Eqs. (5.12)/(5.14) thresholds
occupancy in [0, 1]; the two are separate parameters. The losses are means over the rays (Eq. 5.6) and the samples
(Eq. 5.7) of a batch instead of sums, which only rescales the learning rate.

The occupancy networks are tiny (a small hash grid and a 32-wide MLP with a sigmoid), as
the chapter stresses (0.0012 GFLOPs against SAM's 14, §5.4.3);
:func:`visible_part_labels` renders the fitted fields as per-view part maps (the first
sample where the occupancies add up to more than 0.5 takes the label of the largest
one), which is how the masks are compared with the segmenter's (Fig. 5.5).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import pandas as pd
import torch
from torch import nn
from semstruct.core.progress import tqdm

from semstruct.nn.hash_grid import HashGrid
from semstruct.nn.object_field import RaySamples, ray_box, ray_samples, render_rays, view_rays

__all__ = [
    "MaskViews",
    "NerfViews",
    "OccupancyConfig",
    "OccupancyNetwork",
    "OccupancySettings",
    "expected_depth",
    "fit_occupancy_fields",
    "max_along_ray",
    "nerf_occupancy",
    "object_mask",
    "render_nerf_views",
    "render_occupancy_masks",
    "rest_mask",
    "visible_part_labels",
]

_DEPTH_EPS = 0.5


# --------------------------------------------------------------------------- Eqs. (5.3)–(5.5), (5.8)


def expected_depth(weights: torch.Tensor, t: torch.Tensor, eps: float = _DEPTH_EPS) -> torch.Tensor:
    """Eq. (5.3): ``h = Σ_i w_i t_i / (Σ_i w_i + ε)``, ``w_i = T_i (1 − exp(−σ_i δ_i))``; weights, t ``(R, N)`` → ``(R,)``.

    ``ε`` (module docstring) makes ``h → 0`` on rays that miss the object.
    """
    if weights.shape != t.shape or weights.ndim != 2:
        raise ValueError(f"weights and t must both have shape (R, N), got {tuple(weights.shape)} and {tuple(t.shape)}")
    return (weights * t).sum(dim=1) / (weights.sum(dim=1) + eps)


def object_mask(depth, threshold: float):
    """Eq. (5.4): ``M = 1`` where the NeRF depth ``h`` exceeds ``λ = threshold`` (world units), else 0 (bool, depth's shape)."""
    if not math.isfinite(threshold):
        raise ValueError(f"threshold must be finite, got {threshold!r}")
    return depth > threshold


def rest_mask(object_mask, part_masks):
    """Eq. (5.5): ``M_r = (M = 1) ⊙ (S = 0)``, the object without the prompted parts.

    ``object_mask`` ``(N, H, W)`` bool; ``part_masks`` ``(N, H, W)`` or ``(P, N, H, W)`` bool
    (several prompted parts: ``S`` is their union).
    """
    object_mask, part_masks = np.asarray(object_mask, dtype=bool), np.asarray(part_masks, dtype=bool)
    if part_masks.shape == object_mask.shape:
        part_masks = part_masks[None]
    if part_masks.shape[1:] != object_mask.shape:
        raise ValueError(f"part_masks must have shape {object_mask.shape} or (P, *{object_mask.shape}), got {part_masks.shape}")
    return object_mask & ~part_masks.any(axis=0)


def nerf_occupancy(sigma: torch.Tensor, delta) -> torch.Tensor:
    """Eq. (5.8): ``O_nerf = min(max(1 − e^{−Δσ}, 0), 1)``, the NeRF's occupancy of a sample of spacing ``Δ``."""
    return (1.0 - torch.exp(-torch.as_tensor(delta, dtype=sigma.dtype) * sigma)).clamp(0.0, 1.0)


# --------------------------------------------------------------------------- occupancy networks


@dataclass(frozen=True, kw_only=True)
class OccupancyConfig:
    """Size of an :class:`OccupancyNetwork`: a hash grid over ``[−1, 1]³`` and a one-hidden-layer MLP."""

    levels: int = 6
    features: int = 2
    log2_table: int = 12
    base_resolution: int = 8
    finest_resolution: int = 48
    hidden_dim: int = 32
    seed: int

    def __post_init__(self) -> None:
        for name in ("levels", "features", "log2_table", "base_resolution", "finest_resolution", "hidden_dim"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"OccupancyConfig.{name} must be a positive integer, got {value!r}")
        if self.finest_resolution < self.base_resolution:
            raise ValueError(f"OccupancyConfig.finest_resolution must be >= base_resolution ({self.base_resolution}), got {self.finest_resolution}")


class OccupancyNetwork(nn.Module):
    """``O(x) ∈ (0, 1)`` for points ``(N, 3)`` in ``[−1, 1]³``: hash features → MLP → sigmoid (§5.3.1)."""

    def __init__(self, config: OccupancyConfig) -> None:
        super().__init__()
        self.config = config
        state = torch.random.get_rng_state()
        torch.manual_seed(config.seed)
        self.grid = HashGrid(
            [[-1.0] * 3, [1.0] * 3], config.levels, config.features, config.log2_table,
            config.base_resolution, config.finest_resolution,
        )
        self.mlp = nn.Sequential(nn.Linear(self.grid.out_dim, config.hidden_dim), nn.ReLU(), nn.Linear(config.hidden_dim, 1))
        torch.random.set_rng_state(state)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.mlp(self.grid(x)).squeeze(-1))


def max_along_ray(network: nn.Module, points: torch.Tensor) -> torch.Tensor:
    """Eqs. (5.1)–(5.2): ``B(r) = max_{t ∈ [t_near, t_far]} O(r(t))`` over the samples ``points`` ``(R, N, 3)`` → ``(R,)``.

    The gradient flows to the maximising sample of each ray.
    """
    if points.ndim != 3 or points.shape[-1] != 3:
        raise ValueError(f"points must have shape (R, N, 3), got {tuple(points.shape)}")
    r, n, _ = points.shape
    return network(points.reshape(-1, 3)).reshape(r, n).amax(dim=1)


# --------------------------------------------------------------------------- NeRF views


class NerfViews(NamedTuple):
    """What the initial NeRF shows from ``N`` cameras (the inputs of §5.3.1)."""

    images: np.ndarray
    """(N, H, W, 3) uint8 renderings ``I_i`` (white background), what the segmenter sees."""
    depth: np.ndarray
    """(N, H, W) float32 NeRF depth ``h`` of Eq. (5.3)."""
    object_mask: np.ndarray
    """(N, H, W) bool ``M`` of Eq. (5.4)."""


@torch.no_grad()
def render_nerf_views(
    field, poses, K, width: int, height: int, *, depth_threshold: float, depth_eps: float = _DEPTH_EPS, n_samples: int = 48, chunk: int = 16384
) -> NerfViews:
    """Render ``field`` from ``poses`` (N, 4, 4): images, Eq. (5.3) depth (with ``ε = depth_eps``) and Eq. (5.4) mask with ``λ = depth_threshold``."""
    origins, dirs = view_rays(poses, K, width, height)
    n = origins.shape[0]
    origins, dirs = origins.reshape(-1, 3), dirs.reshape(-1, 3)
    near, far = ray_box(origins, dirs)
    rgb, depth = [], []
    for s in range(0, origins.shape[0], chunk):
        out = render_rays(field, origins[s : s + chunk], dirs[s : s + chunk], near[s : s + chunk], far[s : s + chunk], n_samples)
        rgb.append(out.rgb)
        depth.append(expected_depth(out.weights, out.t, depth_eps))
    images = (torch.cat(rgb).clamp(0, 1) * 255).round().to(torch.uint8).reshape(n, height, width, 3).numpy()
    h = torch.cat(depth).reshape(n, height, width).numpy().astype(np.float32)
    return NerfViews(images, h, object_mask(h, depth_threshold))


# --------------------------------------------------------------------------- fitting, Eqs. (5.6)–(5.9)


class MaskViews(NamedTuple):
    """Supervision of :func:`fit_occupancy_fields` for ``P`` prompted parts seen in ``N`` views."""

    poses: np.ndarray
    """(N, 4, 4) camera-to-world, OpenCV frame."""
    K: np.ndarray
    """(3, 3) intrinsics."""
    part_masks: np.ndarray
    """(P, N, H, W) bool, the segmenter's ``S`` per part."""
    object_mask: np.ndarray
    """(N, H, W) bool, the NeRF's ``M`` (Eq. 5.4)."""


@dataclass(frozen=True, kw_only=True)
class OccupancySettings:
    """Settings of :func:`fit_occupancy_fields`.

    Attributes
    ----------
    iterations, rays_per_step, n_samples : int
    lr : float
        Adam learning rate.
    global_weight : float
        Weight of Eq. (5.7) in Eq. (5.9) (the chapter: 1); 0 trains with the local loss only.
    seed : int
    """

    iterations: int
    rays_per_step: int
    n_samples: int
    lr: float = 1e-2
    global_weight: float
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("iterations", "rays_per_step", "n_samples"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"OccupancySettings.{name} must be a positive integer, got {value!r}")
        if not (isinstance(self.lr, (int, float)) and math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"OccupancySettings.lr must be a positive number, got {self.lr!r}")
        if not (isinstance(self.global_weight, (int, float)) and math.isfinite(self.global_weight) and self.global_weight >= 0):
            raise ValueError(f"OccupancySettings.global_weight must be a number >= 0, got {self.global_weight!r}")


def _check_mask_views(views: MaskViews) -> tuple[int, int, int, int]:
    if views.part_masks.ndim != 4:
        raise ValueError(f"part_masks must have shape (P, N, H, W), got {views.part_masks.shape}")
    p, n, h, w = views.part_masks.shape
    if views.object_mask.shape != (n, h, w):
        raise ValueError(f"object_mask must have shape {(n, h, w)}, got {views.object_mask.shape}")
    if views.poses.shape != (n, 4, 4):
        raise ValueError(f"poses must have shape {(n, 4, 4)}, got {views.poses.shape}")
    return p, n, h, w


def fit_occupancy_fields(
    field,
    views: MaskViews,
    settings: OccupancySettings,
    config: OccupancyConfig,
    *,
    progress: bool = True,
) -> tuple[list[OccupancyNetwork], pd.DataFrame]:
    """Fit ``P`` part networks and one rest network (last) to the masks of ``views`` and the density of ``field`` (Eq. 5.9).

    Every step draws ``rays_per_step`` pixels from all views (background pixels included:
    there ``S = M_r = 0`` pulls both maxima down), samples each ray inside the box, and
    minimises ``Σ_k mean (S_k − B_k)² + mean (M_r − B_r)²`` (Eq. 5.6) plus
    ``global_weight · mean ((Σ_k O_k + O_r) − O_nerf)²`` over the samples (Eq. 5.7), with
    ``O_nerf`` from ``field.density`` (Eq. 5.8, no gradient into the NeRF). The networks are
    seeded ``config.seed + k``.

    Returns the networks (parts in the order of ``views.part_masks``, the rest last) and one
    row per step: ``step``, ``local``, ``global``, ``total``, ``elapsed``.
    """
    p, n, h, w = _check_mask_views(views)
    targets = np.concatenate([views.part_masks, rest_mask(views.object_mask, views.part_masks)[None]])  # (P + 1, N, H, W)
    targets = torch.as_tensor(targets.reshape(p + 1, -1), dtype=torch.float32)
    origins, dirs = view_rays(views.poses, views.K, w, h)
    origins, dirs = origins.reshape(-1, 3), dirs.reshape(-1, 3)
    near, far = ray_box(origins, dirs)
    nets = [OccupancyNetwork(replace(config, seed=config.seed + k)) for k in range(p + 1)]
    opt = torch.optim.Adam([q for net in nets for q in net.parameters()], lr=settings.lr, betas=(0.9, 0.99), eps=1e-15)
    gen = torch.Generator().manual_seed(settings.seed)
    rows, start = [], time.perf_counter()
    bar = tqdm(range(settings.iterations), desc="occupancy", disable=not progress)
    for step in bar:
        pick = torch.randint(origins.shape[0], (settings.rays_per_step,), generator=gen)
        samples = ray_samples(origins[pick], dirs[pick], near[pick], far[pick], settings.n_samples, generator=gen, perturb=True)
        flat = samples.points.reshape(-1, 3)
        occ = torch.stack([net(flat) for net in nets]).reshape(p + 1, settings.rays_per_step, settings.n_samples)
        local = ((targets[:, pick] - occ.amax(dim=2)) ** 2).mean(dim=1).sum()
        with torch.no_grad():
            o_nerf = nerf_occupancy(field.density(flat).reshape(settings.rays_per_step, settings.n_samples), samples.delta)
        glob = ((occ.sum(dim=0) - o_nerf) ** 2).mean()
        total = local + settings.global_weight * glob
        opt.zero_grad(set_to_none=True)
        total.backward()
        opt.step()
        rows.append((step, local.item(), glob.item(), total.item(), time.perf_counter() - start))
        if step % 25 == 0:
            bar.set_postfix(local=f"{rows[-1][1]:.4f}", glob=f"{rows[-1][2]:.4f}")
    for net in nets:
        net.eval()
    return nets, pd.DataFrame(rows, columns=["step", "local", "global", "total", "elapsed"])


# --------------------------------------------------------------------------- rendering the fitted fields


def _view_samples(poses, K, width: int, height: int, n_samples: int) -> RaySamples:
    origins, dirs = view_rays(poses, K, width, height)
    origins, dirs = origins.reshape(-1, 3), dirs.reshape(-1, 3)
    near, far = ray_box(origins, dirs)
    return ray_samples(origins, dirs, near, far, n_samples)


@torch.no_grad()
def render_occupancy_masks(networks, poses, K, width: int, height: int, *, n_samples: int = 48) -> np.ndarray:
    """``R_rm(O, p_i)`` of Eq. (5.15): each network's max-along-ray mask from each pose, ``(len(networks), N, H, W)`` float32 in [0, 1]."""
    poses = np.asarray(poses)
    samples = _view_samples(poses, K, width, height, n_samples)
    out = np.stack([max_along_ray(net, samples.points).numpy() for net in networks])
    return out.reshape(len(networks), poses.shape[0], height, width).astype(np.float32)


@torch.no_grad()
def visible_part_labels(networks, poses, K, width: int, height: int, *, n_samples: int = 64, threshold: float = 0.5) -> np.ndarray:
    """Per-pixel label ``(N, H, W)`` int16 of the first sample where ``Σ_k O_k > threshold``: the index of the largest ``O_k`` there, −1 if none.

    The 3D masks seen the way a segmenter sees parts (front-most surface only), so they
    can be scored against ground-truth part maps and the segmenter's own masks.
    """
    poses = np.asarray(poses)
    samples = _view_samples(poses, K, width, height, n_samples)
    r = samples.points.shape[0]
    occ = torch.stack([net(samples.points.reshape(-1, 3)).reshape(r, n_samples) for net in networks])  # (P, R, N)
    inside = occ.sum(dim=0) > threshold
    first = torch.where(inside.any(dim=1), inside.float().argmax(dim=1), torch.full((r,), -1))
    label = occ[:, torch.arange(r), first.clamp_min(0)].argmax(dim=0)
    label = torch.where(first >= 0, label, torch.full_like(label, -1))
    return label.reshape(poses.shape[0], height, width).numpy().astype(np.int16)
