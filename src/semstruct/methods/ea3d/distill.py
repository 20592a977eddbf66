"""EA3D §5.3.2: 3D-mask-guided dual DMTet distillation.

Each prompted part and the rest of the object get their own
:class:`~semstruct.nn.dmtet.DMTet`, ``Ψ_m`` and ``Ψ_r`` (more for multi-part edits):

* **Initialisation from the 3D masks**, Eqs. (5.11)–(5.14): the grid vertices the part's
  occupancy network claims, ``V_m = {x ∈ X | O_m(x) > λ}`` (:func:`grid_occupancy`), become
  the inside of the DMTet's initial surface
  (:func:`~semstruct.nn.dmtet.fit_sdf_to_occupancy`). The ablation of Fig. 5.7 starts
  from a sphere instead (:func:`~semstruct.nn.dmtet.sphere_init`).
* **Distillation**, Eqs. (5.15)–(5.16): ``L_d = Σ_i ‖I_i ∗ R_rm(O_m, p_i) − R_rast(Ψ_m, p_i)‖²
  + ‖I_i ∗ R_rm(O_r, p_i) − R_rast(Ψ_r, p_i)‖²``, with ``I_i`` the initial NeRF's rendering
  from pose ``p_i``, ``R_rm`` the max-along-ray masks of the occupancy networks
  (:func:`~semstruct.methods.ea3d.masks.render_occupancy_masks`) and ``R_rast`` the DMTet's mesh
  rasterised with its albedo (:func:`~semstruct.render.soft_raster.rasterize`). Outside its
  mask a target is black, so each DMTet is rasterised over a black background.

The targets are computed once (:func:`distillation_targets`): the NeRF and the occupancy
networks are frozen during distillation.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pandas as pd
import torch
from semstruct.core.progress import tqdm

from semstruct.methods.ea3d.masks import render_occupancy_masks
from semstruct.nn.dmtet import DMTet, DMTetConfig, fit_sdf_to_occupancy, sphere_init
from semstruct.nn.object_field import render_views
from semstruct.render.soft_raster import DEFAULT_SIGMA, RasterOutput, rasterize

__all__ = [
    "INITS",
    "DistillSettings",
    "DistillTargets",
    "distill_dmtets",
    "distillation_targets",
    "grid_occupancy",
    "init_dmtet",
    "render_dmtet",
]

INITS = ("mask", "sphere")
"""DMTet initialisations: from the part's 3D mask (Eqs. 5.11–5.14) or a sphere (the Fig. 5.7 ablation)."""


class DistillTargets(NamedTuple):
    """The fixed supervision of :func:`distill_dmtets` for ``P`` networks (parts, then the rest) and ``N`` views."""

    poses: np.ndarray
    """(N, 4, 4) camera-to-world."""
    K: np.ndarray
    """(3, 3) intrinsics of the ``H × W`` views."""
    images: torch.Tensor
    """(N, 3, H, W) the NeRF's renderings ``I_i`` in [0, 1]."""
    masks: torch.Tensor
    """(P, N, H, W) ``R_rm(O_k, p_i)`` in [0, 1]."""

    def target(self, k: int) -> torch.Tensor:
        """``I_i ∗ R_rm(O_k, p_i)`` ``(N, 3, H, W)``: the views of part ``k`` alone, black elsewhere."""
        return self.images * self.masks[k][:, None]


@torch.no_grad()
def distillation_targets(field, networks, poses, K, width: int, height: int, *, n_samples: int = 48) -> DistillTargets:
    """Render ``field`` and the occupancy ``networks`` from ``poses`` (N, 4, 4) into the targets of Eqs. (5.15)–(5.16)."""
    images = torch.cat([render_views(field, poses[i : i + 4], K, width, height, n_samples=n_samples) for i in range(0, len(poses), 4)])
    masks = torch.as_tensor(render_occupancy_masks(networks, poses, K, width, height, n_samples=n_samples))
    return DistillTargets(np.asarray(poses), np.asarray(K), images.clamp(0, 1), masks)


@torch.no_grad()
def grid_occupancy(network, dmtet: DMTet, threshold: float = 0.5) -> torch.Tensor:
    """Eqs. (5.12)/(5.14): ``O(x) > λ`` at the DMTet's grid vertices ``X``, ``(V,)`` bool."""
    if not 0.0 < threshold < 1.0:
        raise ValueError(f"threshold must lie in (0, 1), got {threshold!r}")
    points = dmtet.grid_vertices
    return torch.cat([network(points[s : s + 65536]) for s in range(0, len(points), 65536)]) > threshold


def init_dmtet(network, config: DMTetConfig, init: str = "mask", *, threshold: float = 0.5, iterations: int = 300) -> tuple[DMTet, list[float]]:
    """A DMTet started from ``network``'s 3D mask (``init="mask"``) or from a sphere of radius 0.5 (``"sphere"``); and the initialisation loss curve.

    An empty mask (the network claims no grid vertex) raises ``ValueError``: there is
    nothing to distil into.
    """
    if init not in INITS:
        raise ValueError(f"init must be one of {INITS}, got {init!r}")
    dmtet = DMTet(config)
    if init == "sphere":
        return dmtet, sphere_init(dmtet, 0.5, iterations)
    occupied = grid_occupancy(network, dmtet, threshold)
    if not occupied.any():
        raise ValueError(f"the occupancy network claims no grid vertex above threshold {threshold}; nothing to initialise from")
    return dmtet, fit_sdf_to_occupancy(dmtet, occupied, iterations)


def render_dmtet(dmtet: DMTet, poses, K, width: int, height: int, *, background=0.0, sigma: float = DEFAULT_SIGMA) -> RasterOutput:
    """``R_rast(Ψ, p_i)``: the DMTet's mesh rasterised with its albedo from ``poses`` (B, 4, 4), differentiable in the DMTet."""
    verts, faces = dmtet.mesh()
    poses = torch.as_tensor(np.asarray(poses), dtype=torch.float32)
    return rasterize(verts, faces, dmtet.albedo(verts), poses, K, width, height, sigma=sigma, background=background)


@dataclass(frozen=True, kw_only=True)
class DistillSettings:
    """Settings of :func:`distill_dmtets`.

    Attributes
    ----------
    iterations : int
    views_per_step : int
        Views drawn per Adam step (the same views for every DMTet).
    lr : float
        Adam learning rate of the SDF and deformation networks.
    albedo_lr : float
        Adam learning rate of the albedo network.
    albedo_warmup : int
        First steps in which only the albedo learns: a DMTet starts grey, and a grey mesh
        over a dark, thin part costs more at its edges than it gains inside, so with
        geometry learning from the first step thin parts (ears, stems) shrank to nothing.
    sigma : float
        Soft-silhouette blur of the rasterizer, pixels².
    seed : int
    """

    iterations: int
    views_per_step: int
    lr: float = 1e-3
    albedo_lr: float = 1e-2
    albedo_warmup: int = 30
    sigma: float = DEFAULT_SIGMA
    seed: int

    def __post_init__(self) -> None:
        for name in ("iterations", "views_per_step"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"DistillSettings.{name} must be a positive integer, got {value!r}")
        if isinstance(self.albedo_warmup, bool) or not isinstance(self.albedo_warmup, int) or self.albedo_warmup < 0:
            raise ValueError(f"DistillSettings.albedo_warmup must be a non-negative integer, got {self.albedo_warmup!r}")
        for name in ("lr", "albedo_lr", "sigma"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"DistillSettings.{name} must be a positive number, got {value!r}")


def distill_dmtets(dmtets, targets: DistillTargets, settings: DistillSettings, *, progress: bool = True) -> pd.DataFrame:
    """Optimise ``dmtets`` (one per network of ``targets``, same order) in place with ``L_d`` of Eqs. (5.15)–(5.16).

    Each step draws ``views_per_step`` views and adds, for every DMTet ``k``, the mean
    squared error between its rasterisation and ``I_i ∗ R_rm(O_k, p_i)``; geometry is
    frozen for the first ``albedo_warmup`` steps. Both sides are composited over one random
    colour per view (``b``: the rasterisation ``α A + (1 − α) b``, the target
    ``I R + (1 − R) b``), which is Eq. (5.16) with a varying background instead of black:
    over black, a black stray surface costs nothing, and DMTets of small parts kept dark
    shells at the grid's edge.

    Returns one row per step: ``step``, ``loss`` (the sum over DMTets), ``loss_<k>`` per
    DMTet and ``elapsed``.
    """
    p, n = targets.masks.shape[:2]
    if len(dmtets) != p:
        raise ValueError(f"need one DMTet per occupancy mask ({p}), got {len(dmtets)}")
    h, w = targets.images.shape[-2:]
    full = [targets.target(k) for k in range(p)]
    geometry = [q for d in dmtets for net in (d.sdf_net, d.deformation_net) for q in net.parameters()]
    opt = torch.optim.Adam(
        [{"params": geometry, "lr": settings.lr}, {"params": [q for d in dmtets for q in d.albedo_net.parameters()], "lr": settings.albedo_lr}]
    )
    gen = torch.Generator().manual_seed(settings.seed)
    rows, start = [], time.perf_counter()
    bar = tqdm(range(settings.iterations), desc="dmtet distillation", disable=not progress)
    for step in bar:
        opt.param_groups[0]["lr"] = settings.lr if step >= settings.albedo_warmup else 0.0
        views = torch.randperm(n, generator=gen)[: settings.views_per_step]
        losses = []
        bg = torch.rand((len(views), 3, 1, 1), generator=gen)
        for k, dmtet in enumerate(dmtets):
            out = render_dmtet(dmtet, targets.poses[views.numpy()], targets.K, w, h, sigma=settings.sigma)
            rendered = out.image + (1.0 - out.alpha[:, None]) * bg
            target = full[k][views] + (1.0 - targets.masks[k][views][:, None]) * bg
            losses.append(((rendered - target) ** 2).mean())
        loss = torch.stack(losses).sum()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        rows.append((step, loss.item(), *[v.item() for v in losses], time.perf_counter() - start))
        if step % 10 == 0:
            bar.set_postfix(loss=f"{loss.item():.4f}")
    columns = ["step", "loss", *[f"loss_{k}" for k in range(p)], "elapsed"]
    return pd.DataFrame(rows, columns=columns)
