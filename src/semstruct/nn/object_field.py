"""The radiance field optimised by text-to-3D (§4.3.2–4.3.3): an Instant-NGP-style object NeRF, its renderer and mesh export.

§4.4.3 follows DreamFusion / threestudio and lifts the 2D prior into "the NeRF
architecture with Instant-NGP representation". :class:`ObjectField` is that field at CPU
scale inside the box ``[−1, 1]³`` (objects of :mod:`semstruct.data.synth.objects` lie inside
the unit sphere): a multiresolution hash encoding
(:class:`~semstruct.nn.hash_grid.HashGrid`, optionally with the one-blob encoding),
a density MLP and an albedo MLP, as threestudio's ``ImplicitVolume``:

* density ``σ = act(MLP_σ(h) + b(x))``, ``act`` softplus (threestudio's default) or the
  truncated exponential of Instant-NGP, and ``b(x) = s · (1 − ‖x‖ / r)`` the density bias
  of threestudio's ``density_bias: blob_magic3d`` (``s = 10``, ``r = 0.5``), so that
  optimisation starts from a soft blob at the centre instead of empty space;
* albedo ``sigmoid(MLP_c(h))`` in ``[0, 1]``, without shading: the object views are
  composited albedo-like images, and DreamFusion's random Lambertian / textureless shading
  is left out.

:func:`render_rays` is NeRF's quadrature: stratified samples in ``[near, far]``,
``α_i = 1 − exp(−σ_i δ_i)``, ``T_i = exp(−Σ_{j<i} σ_j δ_j)``, weights ``w_i = T_i α_i``,
colour ``Σ w_i c_i + (1 − Σ w_i) · background``. :func:`render_views` renders whole pinhole
views (OpenCV frame, the conventions of :mod:`semstruct.render.object_views`), clipping
every ray to the box. :func:`extract_object_mesh` runs marching cubes on the density and
colours the vertices by albedo; :func:`export_mesh` writes PLY or OBJ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
import trimesh
from skimage.measure import marching_cubes
from torch import nn

from semstruct.nn.devices import module_device
from semstruct.nn.hash_grid import HashGrid, one_blob

__all__ = [
    "DENSITY_ACTIVATIONS",
    "MESH_SUFFIXES",
    "ObjectField",
    "ObjectFieldConfig",
    "RayRender",
    "RaySamples",
    "export_mesh",
    "extract_object_mesh",
    "ray_box",
    "ray_samples",
    "render_rays",
    "render_views",
    "view_rays",
]

DENSITY_ACTIVATIONS = ("softplus", "trunc_exp")
"""Density activations of :class:`ObjectField` (threestudio ``density_activation``)."""

MESH_SUFFIXES = (".ply", ".obj")
"""File types :func:`export_mesh` writes."""


class _TruncExp(torch.autograd.Function):
    """``exp(x)`` whose backward clamps ``x`` at 15 (torch-ngp / threestudio ``trunc_exp``), so large densities cannot blow up gradients."""

    @staticmethod
    def forward(ctx, x):
        ctx.save_for_backward(x)
        return torch.exp(x)

    @staticmethod
    def backward(ctx, grad):
        (x,) = ctx.saved_tensors
        return grad * torch.exp(x.clamp(max=15.0))


@dataclass(frozen=True)
class ObjectFieldConfig:
    """Hyper-parameters of :class:`ObjectField`.

    Attributes
    ----------
    levels, features, log2_table, base_resolution, finest_resolution : int
        The :class:`~semstruct.nn.hash_grid.HashGrid` over ``[−1, 1]³`` (threestudio:
        16 levels × 2 features, 2¹⁹ entries, 16 → 2048 per-level scale 1.447; at CPU scale
        8 levels, 2¹⁴ entries, 8 → 64).
    one_blob_bins : int
        Bins of the one-blob encoding of the normalised position appended to the hash
        features; 0 leaves it out.
    hidden_dim : int
        Width of the one hidden layer of the density and albedo MLPs (threestudio: 64).
    density_activation : {"softplus", "trunc_exp"}
    blob_scale, blob_radius : float
        Density bias ``s · (1 − ‖x‖ / r)`` added before the activation (threestudio
        ``blob_magic3d``, 10 and 0.5); ``blob_scale = 0`` disables it.
    seed : int
        Seeds the initialisation (the global RNG is left as it was).
    """

    levels: int = 8
    features: int = 2
    log2_table: int = 14
    base_resolution: int = 8
    finest_resolution: int = 64
    one_blob_bins: int = 0
    hidden_dim: int = 32
    density_activation: str = "softplus"
    blob_scale: float = 10.0
    blob_radius: float = 0.5
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("levels", "features", "log2_table", "base_resolution", "finest_resolution", "hidden_dim"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"ObjectFieldConfig.{name} must be a positive integer, got {value!r}")
        if self.finest_resolution < self.base_resolution:
            raise ValueError(
                f"ObjectFieldConfig.finest_resolution must be >= base_resolution ({self.base_resolution}), got {self.finest_resolution!r}"
            )
        if isinstance(self.one_blob_bins, bool) or int(self.one_blob_bins) != self.one_blob_bins or self.one_blob_bins < 0:
            raise ValueError(f"ObjectFieldConfig.one_blob_bins must be a non-negative integer, got {self.one_blob_bins!r}")
        if self.density_activation not in DENSITY_ACTIVATIONS:
            raise ValueError(f"ObjectFieldConfig.density_activation must be one of {DENSITY_ACTIVATIONS}, got {self.density_activation!r}")
        if not (math.isfinite(self.blob_scale) and self.blob_scale >= 0):
            raise ValueError(f"ObjectFieldConfig.blob_scale must be a finite number >= 0, got {self.blob_scale!r}")
        if not (math.isfinite(self.blob_radius) and self.blob_radius > 0):
            raise ValueError(f"ObjectFieldConfig.blob_radius must be positive, got {self.blob_radius!r}")


def _mlp(in_dim: int, hidden: int, out_dim: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, out_dim))


class ObjectField(nn.Module):
    """Density and albedo of points in ``[−1, 1]³``: ``forward(x (N, 3))`` → ``σ (N,) ≥ 0, albedo (N, 3) ∈ [0, 1]``.

    See the module docstring; points outside the box are clamped to it by the hash grid,
    so renderers should sample inside the box (:func:`render_views` does).
    """

    def __init__(self, config: ObjectFieldConfig | None = None) -> None:
        super().__init__()
        self.config = cfg = config if config is not None else ObjectFieldConfig()
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed)
            self.encoding = HashGrid(
                [[-1.0] * 3, [1.0] * 3], cfg.levels, cfg.features, cfg.log2_table, cfg.base_resolution, cfg.finest_resolution
            )
            in_dim = self.encoding.out_dim + 3 * cfg.one_blob_bins
            self.density_net = _mlp(in_dim, cfg.hidden_dim, 1)
            self.albedo_net = _mlp(in_dim, cfg.hidden_dim, 3)

    def _features(self, x: torch.Tensor) -> torch.Tensor:
        u = self.encoding.normalize(x)
        h = self.encoding.encode_normalized(u)
        if self.config.one_blob_bins:
            h = torch.cat([h, one_blob(u, self.config.one_blob_bins)], dim=-1)
        return h

    def density_bias(self, x: torch.Tensor) -> torch.Tensor:
        """``s · (1 − ‖x‖ / r)`` ``(N,)`` (threestudio ``blob_magic3d``)."""
        return self.config.blob_scale * (1.0 - x.norm(dim=-1) / self.config.blob_radius)

    def _activate(self, raw: torch.Tensor) -> torch.Tensor:
        return F.softplus(raw) if self.config.density_activation == "softplus" else _TruncExp.apply(raw)

    def density(self, x: torch.Tensor) -> torch.Tensor:
        """``σ`` ``(N,)`` of points ``(N, 3)``."""
        return self._activate(self.density_net(self._features(x))[:, 0] + self.density_bias(x))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if x.ndim != 2 or x.shape[-1] != 3:
            raise ValueError(f"x must have shape (N, 3), got {tuple(x.shape)}")
        h = self._features(x)
        sigma = self._activate(self.density_net(h)[:, 0] + self.density_bias(x))
        return sigma, torch.sigmoid(self.albedo_net(h))


class RayRender(NamedTuple):
    """Output of :func:`render_rays` for ``R`` rays of ``N`` samples."""

    rgb: torch.Tensor
    """(R, 3) colour composited over the background."""
    opacity: torch.Tensor
    """(R,) ``Σ w_i = 1 − exp(−Σ σ_i δ_i)``."""
    depth: torch.Tensor
    """(R,) ``Σ w_i t_i``, in units of the ray parameter (z-depth for camera-frame z = 1 directions); 0 for empty rays."""
    weights: torch.Tensor
    """(R, N) ``w_i = T_i α_i``."""
    t: torch.Tensor
    """(R, N) ray parameters ``t_i`` of the samples."""


class RaySamples(NamedTuple):
    """Samples of :func:`ray_samples` for ``R`` rays of ``N`` samples."""

    t: torch.Tensor
    """(R, N) ray parameters."""
    points: torch.Tensor
    """(R, N, 3) sample positions ``o + t d``."""
    delta: torch.Tensor
    """(R, 1) world-space spacing ``δ = Δt · ‖d‖`` of the samples (one bin width)."""


def ray_samples(origins, dirs, near, far, n_samples: int, *, generator: torch.Generator | None = None, perturb: bool = False) -> RaySamples:
    """``n_samples`` per ray ``o + t d`` (origins, dirs ``(R, 3)``), one per equal bin of ``[near, far]`` (scalars or ``(R,)``).

    Each sample sits at its bin's centre, or uniformly at random in its bin with ``perturb``
    (stratified sampling, drawn from ``generator``); ``far ≤ near`` gives an empty ray.
    """
    if isinstance(n_samples, bool) or int(n_samples) != n_samples or n_samples < 1:
        raise ValueError(f"n_samples must be a positive integer, got {n_samples!r}")
    r, n = origins.shape[0], int(n_samples)
    near = torch.as_tensor(near, dtype=origins.dtype, device=origins.device).expand(r)
    far = torch.maximum(torch.as_tensor(far, dtype=origins.dtype, device=origins.device).expand(r), near)
    if perturb:
        offset = torch.rand((r, n), generator=generator, dtype=origins.dtype).to(origins.device)
    else:
        offset = torch.full((r, n), 0.5, dtype=origins.dtype, device=origins.device)
    width = (far - near) / n  # (R,)
    t = near[:, None] + width[:, None] * (torch.arange(n, dtype=origins.dtype, device=origins.device) + offset)  # (R, N)
    points = origins[:, None, :] + t[..., None] * dirs[:, None, :]
    return RaySamples(t, points, (width * dirs.norm(dim=-1))[:, None])


def _background(background, like: torch.Tensor) -> torch.Tensor:
    """``background`` as ``(3,)``, or ``(R, 3)`` for one colour per ray of ``like`` ``(R, 3)``."""
    bg = torch.as_tensor(background, dtype=like.dtype, device=like.device)
    if bg.ndim == 2 and tuple(bg.shape) == tuple(like.shape):
        return bg
    if bg.ndim > 1 or (bg.ndim == 1 and bg.shape[0] != 3):
        raise ValueError(f"background must be a scalar, an RGB triple or one RGB per ray {tuple(like.shape)}, got shape {tuple(bg.shape)}")
    return bg.expand(3)


def render_rays(
    field,
    origins: torch.Tensor,
    dirs: torch.Tensor,
    near,
    far,
    n_samples: int = 32,
    *,
    background=1.0,
    generator: torch.Generator | None = None,
    perturb: bool = False,
) -> RayRender:
    """Volume-render rays ``o + t d``, ``t ∈ [near, far]``, through ``field`` (NeRF quadrature, module docstring).

    Parameters
    ----------
    field : callable
        ``field(points (M, 3)) → (σ (M,), rgb (M, 3))``, e.g. :class:`ObjectField`.
    origins, dirs : (R, 3)
        Ray origins and directions (any length; ``δ`` is measured in world units,
        ``δ_i = Δt · ‖d‖``).
    near, far : float or (R,)
        Ray-parameter interval; ``far ≤ near`` gives an empty ray.
    n_samples : int
        ``N`` samples, one per equal bin of ``[near, far]``, each bin's width its ``δ``
        (so ``Σ δ`` is exactly the interval length).
    background : float, (3,) or (R, 3)
        Colour behind the field (1 = white, as the object views), or one per ray.
    generator, perturb
        Bin-centre or stratified samples, as :func:`ray_samples`.

    Returns
    -------
    RayRender
    """
    if origins.ndim != 2 or origins.shape[-1] != 3 or dirs.shape != origins.shape:
        raise ValueError(f"origins and dirs must both have shape (R, 3), got {tuple(origins.shape)} and {tuple(dirs.shape)}")
    samples = ray_samples(origins, dirs, near, far, n_samples, generator=generator, perturb=perturb)
    r, n = samples.t.shape
    sigma, rgb = field(samples.points.reshape(-1, 3))
    optical = sigma.reshape(r, n) * samples.delta  # σ_i δ_i
    # T_i = exp(−Σ_{j<i} σ_j δ_j): an exclusive cumulative sum is stabler than a product of (1 − α).
    transmittance = torch.exp(-F.pad(torch.cumsum(optical, dim=1)[:, :-1], (1, 0)))
    weights = transmittance * (1.0 - torch.exp(-optical))
    opacity = weights.sum(dim=1)
    color = (weights[..., None] * rgb.reshape(r, n, 3)).sum(dim=1) + (1.0 - opacity)[:, None] * _background(background, origins)
    return RayRender(color, opacity, (weights * samples.t).sum(dim=1), weights, samples.t)


def view_rays(poses, K, width: int, height: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Pixel rays of pinhole views: origins and directions ``(B, H·W, 3)``, raster order.

    ``poses`` ``(B, 4, 4)`` camera-to-world (OpenCV frame), ``K`` ``(3, 3)`` or ``(B, 3, 3)``
    with pixel centres at integer coordinates (:func:`~semstruct.render.raycast.default_intrinsics`).
    Directions have camera-frame ``z = 1``, so a ray parameter is a z-depth. float32.
    """
    poses = torch.as_tensor(poses, dtype=torch.float32)
    if poses.ndim != 3 or tuple(poses.shape[1:]) != (4, 4):
        raise ValueError(f"poses must have shape (B, 4, 4), got {tuple(poses.shape)}")
    b = poses.shape[0]
    K = torch.as_tensor(K, dtype=torch.float32, device=poses.device)
    if tuple(K.shape) == (3, 3):
        K = K.expand(b, 3, 3)
    if tuple(K.shape) != (b, 3, 3):
        raise ValueError(f"K must have shape (3, 3) or ({b}, 3, 3), got {tuple(K.shape)}")
    if isinstance(width, bool) or int(width) != width or width < 1 or isinstance(height, bool) or int(height) != height or height < 1:
        raise ValueError(f"width and height must be positive integers, got {width!r}×{height!r}")
    v, u = torch.meshgrid(torch.arange(height, dtype=torch.float32), torch.arange(width, dtype=torch.float32), indexing="ij")
    u, v = u.reshape(1, -1), v.reshape(1, -1)
    cam = torch.stack(
        [(u - K[:, 0, 2:3]) / K[:, 0, 0:1], (v - K[:, 1, 2:3]) / K[:, 1, 1:2], torch.ones(b, u.shape[1])], dim=-1
    )  # (B, H·W, 3)
    dirs = cam @ poses[:, :3, :3].transpose(1, 2)
    return poses[:, None, :3, 3].expand_as(dirs), dirs


def ray_box(origins: torch.Tensor, dirs: torch.Tensor, bound: float = 1.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Ray parameters ``(near, far)`` ``(...,)`` where rays ``(..., 3)`` cross the box ``[−bound, bound]³`` (slab method).

    ``near`` is clamped at 0 (nothing behind the camera); a ray that misses has ``far = near``.
    """
    safe = torch.where(dirs.abs() < 1e-12, torch.full_like(dirs, 1e-12), dirs)
    t0, t1 = (-bound - origins) / safe, (bound - origins) / safe
    near = torch.minimum(t0, t1).amax(dim=-1).clamp_min(0.0)
    far = torch.maximum(t0, t1).amin(dim=-1)
    return near, torch.maximum(far, near)


def render_views(
    field,
    poses,
    K,
    width: int = 32,
    height: int = 32,
    *,
    n_samples: int = 32,
    background=1.0,
    generator: torch.Generator | None = None,
    perturb: bool = False,
) -> torch.Tensor:
    """Images ``(B, 3, H, W)`` in ``[0, 1]`` of ``field`` seen from ``poses`` ``(B, 4, 4)``, differentiable in the field.

    Every pixel ray (:func:`view_rays`) is clipped to the box ``[−1, 1]³`` (:func:`ray_box`)
    and rendered with :func:`render_rays` (``n_samples`` per ray inside the box), composited
    over ``background`` (white by default, as the object data of
    :func:`~semstruct.render.object_views.render_object`). The rays are rendered on the
    device of the field's parameters, and so are the images.
    """
    origins, dirs = view_rays(poses, K, width, height)
    b = origins.shape[0]
    device = module_device(field, origins.device)
    origins, dirs = origins.reshape(-1, 3).to(device), dirs.reshape(-1, 3).to(device)
    near, far = ray_box(origins, dirs)
    out = render_rays(field, origins, dirs, near, far, n_samples, background=background, generator=generator, perturb=perturb)
    return out.rgb.reshape(b, height, width, 3).permute(0, 3, 1, 2)


@torch.no_grad()
def extract_object_mesh(field: ObjectField, resolution: int = 64, threshold: float = 10.0, *, chunk: int = 65536) -> trimesh.Trimesh:
    """Marching-cubes mesh of the density level set ``σ = threshold`` on a ``resolution³`` grid over ``[−1, 1]³``.

    threestudio extracts at ``isosurface_threshold: 25`` after a full-length run; the
    default 10 (where a 0.1-unit slab is 63 % opaque) suits the shorter CPU runs. Vertex
    colours are the albedo at the vertices (RGBA uint8). Faces are oriented with outward
    normals (density higher inside). A threshold outside the grid's density range gives an
    empty mesh.
    """
    if isinstance(resolution, bool) or int(resolution) != resolution or resolution < 2:
        raise ValueError(f"resolution must be an integer >= 2, got {resolution!r}")
    if not math.isfinite(threshold):
        raise ValueError(f"threshold must be finite, got {threshold!r}")
    axis = torch.linspace(-1.0, 1.0, int(resolution))
    grid = torch.stack(torch.meshgrid(axis, axis, axis, indexing="ij"), dim=-1).reshape(-1, 3)
    sigma = torch.cat([field.density(grid[s : s + chunk]) for s in range(0, grid.shape[0], chunk)])
    volume = sigma.reshape(resolution, resolution, resolution).double().numpy()
    if not volume.min() < threshold < volume.max():
        return trimesh.Trimesh()
    spacing = 2.0 / (resolution - 1)
    verts, faces, _, _ = marching_cubes(volume, level=threshold, spacing=(spacing,) * 3)
    verts = verts - 1.0
    # skimage orients faces for values increasing towards the object's *outside*; flip for a dense inside.
    faces = faces[:, ::-1]
    albedo = torch.cat([field(torch.as_tensor(verts[s : s + chunk], dtype=torch.float32))[1] for s in range(0, len(verts), chunk)])
    colors = np.concatenate([np.round(albedo.numpy() * 255).astype(np.uint8), np.full((len(verts), 1), 255, np.uint8)], axis=1)
    return trimesh.Trimesh(verts, np.ascontiguousarray(faces), vertex_colors=colors, process=False)


def export_mesh(mesh: trimesh.Trimesh, path) -> Path:
    """Write ``mesh`` (with its vertex colours) as PLY or OBJ, chosen by the suffix of ``path``; returns the path."""
    path = Path(path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"path must end in one of {MESH_SUFFIXES}, got {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)
    return path
