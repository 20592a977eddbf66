"""Reconstruction of an :class:`~semstruct.nn.object_field.ObjectField` from posed views (the initial NeRF of Ch. 5).

EA3D (§5.3) starts from "an initial NeRF" of the object to be edited. Where Chapter 4's
text-to-3D does not produce a usable object, the initial NeRF here is fitted to multi-view
renders of the object, the way a NeRF is fitted to any captured object: every step draws
``rays_per_step`` random pixels from all views and minimises the photometric MSE of
:func:`~semstruct.nn.object_field.render_rays` against their colours, with stratified
samples inside the box ``[−1, 1]³``. Given the views' alpha (RGBA views, as NeRF's
synthetic ``transforms.json`` scenes ship them), every ray is composited onto a random
background colour, as Instant-NGP trains on such scenes: against a fixed white background
white floaters and a white object's halo cost nothing, and they would leak into the object
mask of Eq. (5.4).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F
from semstruct.core.progress import tqdm

from semstruct.nn.object_field import ObjectField, ray_box, render_rays, view_rays

__all__ = ["FieldFitSettings", "fit_field_to_views", "view_psnr"]


@dataclass(frozen=True, kw_only=True)
class FieldFitSettings:
    """Settings of :func:`fit_field_to_views`.

    Attributes
    ----------
    iterations : int
    rays_per_step : int
        Pixels drawn (uniformly over all views) per Adam step.
    n_samples : int
        Stratified samples per ray inside the box.
    lr : float
        Adam learning rate (Instant-NGP's 1e-2 for hash tables).
    background : float
        Grey level behind the object, in [0, 1].
    seed : int
    """

    iterations: int
    rays_per_step: int
    n_samples: int = 32
    lr: float = 1e-2
    background: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("iterations", "rays_per_step", "n_samples"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"FieldFitSettings.{name} must be a positive integer, got {value!r}")
        if not (isinstance(self.lr, (int, float)) and math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"FieldFitSettings.lr must be a positive number, got {self.lr!r}")
        if not (isinstance(self.background, (int, float)) and 0.0 <= self.background <= 1.0):
            raise ValueError(f"FieldFitSettings.background must be a grey level in [0, 1], got {self.background!r}")


def _check_views(images: np.ndarray, poses: np.ndarray) -> tuple[int, int, int]:
    if images.ndim != 4 or images.shape[-1] != 3 or images.dtype != np.uint8:
        raise ValueError(f"images must be (N, H, W, 3) uint8, got {images.shape} {images.dtype}")
    if poses.shape != (images.shape[0], 4, 4):
        raise ValueError(f"poses must have shape ({images.shape[0]}, 4, 4), got {poses.shape}")
    return images.shape[0], images.shape[1], images.shape[2]


def fit_field_to_views(
    field: ObjectField,
    images: np.ndarray,
    poses: np.ndarray,
    K: np.ndarray,
    settings: FieldFitSettings,
    *,
    alphas: np.ndarray | None = None,
    progress: bool = True,
) -> pd.DataFrame:
    """Fit ``field`` in place to ``images`` (N, H, W, 3) uint8 seen from ``poses`` (N, 4, 4) with intrinsics ``K`` (3, 3).

    ``alphas`` (N, H, W) bool, the object's coverage, switches on random backgrounds (module
    docstring); without them the images are taken as composited onto ``settings.background``.

    The field trains on the device of its parameters. Returns one row per step: ``step``,
    ``loss`` (MSE in [0, 1] colour units), ``psnr``
    (of that batch) and ``elapsed`` seconds.
    """
    n, h, w = _check_views(images, poses)
    gen = torch.Generator().manual_seed(settings.seed)
    origins, dirs = view_rays(poses, K, w, h)
    origins, dirs = origins.reshape(-1, 3), dirs.reshape(-1, 3)
    near, far = ray_box(origins, dirs)
    colours = torch.as_tensor(images.reshape(-1, 3), dtype=torch.float32) / 255.0
    if alphas is not None:
        alphas = np.asarray(alphas, dtype=bool)
        if alphas.shape != (n, h, w):
            raise ValueError(f"alphas must have shape {(n, h, w)}, got {alphas.shape}")
        coverage = torch.as_tensor(alphas.reshape(-1), dtype=torch.float32)[:, None]
    hits = torch.nonzero(far > near).squeeze(1)  # rays that miss the box only ever see the background
    device = next(field.parameters()).device  # the rays stay on the CPU; each step's batch moves to the field
    opt = torch.optim.Adam(field.parameters(), lr=settings.lr, betas=(0.9, 0.99), eps=1e-15)
    rows, start = [], time.perf_counter()
    bar = tqdm(range(settings.iterations), desc="nerf fit", disable=not progress)
    for step in bar:
        pick = hits[torch.randint(len(hits), (settings.rays_per_step,), generator=gen)]
        if alphas is None:
            background, target = settings.background, colours[pick]
        else:
            background = torch.rand((len(pick), 3), generator=gen)
            target = coverage[pick] * colours[pick] + (1.0 - coverage[pick]) * background
        if isinstance(background, torch.Tensor):
            background = background.to(device)
        out = render_rays(
            field, origins[pick].to(device), dirs[pick].to(device), near[pick].to(device), far[pick].to(device),
            settings.n_samples, background=background, generator=gen, perturb=True,
        )
        loss = F.mse_loss(out.rgb, target.to(device))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        mse = loss.item()
        rows.append((step, mse, -10.0 * math.log10(max(mse, 1e-10)), time.perf_counter() - start))
        if step % 25 == 0:
            bar.set_postfix(psnr=f"{rows[-1][2]:.1f}")
    return pd.DataFrame(rows, columns=["step", "loss", "psnr", "elapsed"])


def view_psnr(pred: np.ndarray, target: np.ndarray, mask: np.ndarray | None = None) -> float:
    """PSNR (dB) of ``pred`` against ``target`` (..., 3), both uint8 or both [0, 1] floats, over the pixels where ``mask`` (...,) is True."""
    pred, target = np.asarray(pred), np.asarray(target)
    if pred.shape != target.shape:
        raise ValueError(f"pred and target must have the same shape, got {pred.shape} and {target.shape}")
    if (pred.dtype == np.uint8) != (target.dtype == np.uint8):
        raise ValueError(f"pred and target must both be uint8 or both float, got {pred.dtype} and {target.dtype}")
    scale = 255.0 if pred.dtype == np.uint8 else 1.0
    err = ((pred.astype(np.float64) - target.astype(np.float64)) / scale) ** 2
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != pred.shape[:-1]:
            raise ValueError(f"mask must have shape {pred.shape[:-1]}, got {mask.shape}")
        if not mask.any():
            return float("nan")
        err = err[mask]
    mse = float(err.mean())
    return float("inf") if mse == 0 else -10.0 * math.log10(mse)
