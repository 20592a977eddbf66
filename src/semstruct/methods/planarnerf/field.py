"""PlanarNeRF's neural field, SDF-based rendering and losses (§3.3.1–3.3.3, Eqs. (3.2)–(3.5)).

The field follows Co-SLAM (the dissertation's backbone, §3.4) with one grid
(``oneGrid: True``) and adds the plane branch of §3.3.2:

* SDF MLP on ``[hash_grid(x), one_blob(x)]`` → ``(s, h)``: the SDF ``s`` and a geometry
  feature ``h`` (``geo_feat_dim`` 15);
* colour MLP on ``[one_blob(x), h]`` → rgb (sigmoid);
* plane MLP on the same input as the colour MLP → logits over ``C`` plane classes.

As in Co-SLAM, ``s`` is in units of the truncation ``tr``: the SDF loss fits
``s · tr ≈ D − z`` inside the band and the free-space loss fits ``s ≈ 1`` in front of it.

With ``block_plane_gradients`` (default, §3.3.2 and §3.4.4, Fig. 3.9) the plane loss does
not reach the geometry: the plane MLP sees ``h.detach()`` and the plane rendering of
Eq. (3.4) uses the detached ray weights, since ``w_i`` is a function of the SDF too.

Rendering (:func:`render_rays`) computes the weights of :func:`sdf_to_weights` once per ray
and uses them for colour (Eq. 3.2), depth (Eq. 3.3) and plane probabilities (Eq. 3.4).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from semstruct.nn.hash_grid import HashGrid, one_blob

__all__ = [
    "PlanarNeRFConfig",
    "PlanarNeRFField",
    "DEFAULT_LOSS_WEIGHTS",
    "sdf_to_weights",
    "composite",
    "depth_guided_samples",
    "render_rays",
    "sdf_losses",
    "plane_loss",
    "grid_smoothness",
    "planarnerf_losses",
]

# Co-SLAM configs/Replica/replica.yaml `training:`; `smooth` is ScanNet's 0.001 there but off
# here by default (it needs an extra grid query); `plane` is not given in the text.
DEFAULT_LOSS_WEIGHTS: dict[str, float] = {"rgb": 5.0, "depth": 0.1, "sdf": 1000.0, "fs": 10.0, "smooth": 0.0, "plane": 1.0}


@dataclass(kw_only=True)
class PlanarNeRFConfig:
    """Hyper-parameters of the field; defaults are Co-SLAM's Replica/ScanNet configs unless noted.

    ``voxel_sdf`` gives the finest hash-grid resolution ``max extent / voxel_sdf`` (values
    above 10 are taken as the resolution itself), as Co-SLAM's ``get_resolution``.
    ``log2_table`` 14 is smaller than Co-SLAM's 16–19, for CPU. ``trunc`` (SDF truncation, metres;
    Co-SLAM 0.1) has no default: Chapter 3's comes from :func:`semstruct.chapters.ch3_planarnerf.field_config`.
    """

    trunc: float
    sc_factor: float = 1.0
    n_bins: int = 16
    levels: int = 16
    features: int = 2
    log2_table: int = 14
    base_resolution: int = 16
    voxel_sdf: float = 0.04
    geo_feat_dim: int = 15
    hidden_dim: int = 32
    num_layers: int = 2
    hidden_dim_color: int = 32
    num_layers_color: int = 2
    hidden_dim_plane: int = 32  # not in the text; same as the colour MLP
    num_layers_plane: int = 2
    block_plane_gradients: bool = True
    mask_behind_surface: bool = True


def _mlp(in_dim: int, hidden: int, out_dim: int, layers: int) -> nn.Sequential:
    """ReLU MLP of ``layers`` bias-free linear layers (Co-SLAM ``model/decoder.py``)."""
    dims = [in_dim] + [hidden] * (layers - 1) + [out_dim]
    mods: list[nn.Module] = []
    for i in range(layers):
        mods.append(nn.Linear(dims[i], dims[i + 1], bias=False))
        if i < layers - 1:
            mods.append(nn.ReLU(inplace=True))  # on the fresh linear output: saves an (N, hidden) copy
    return nn.Sequential(*mods)


def _mlp_on_parts(mlp: nn.Sequential, *parts: torch.Tensor) -> torch.Tensor:
    """``mlp(torch.cat(parts, -1))`` without the concatenation.

    The first (bias-free) layer is the sum of one matmul per part with the matching column
    block of its weight, so no ``(N, Σ dims)`` input is built and, in the backward, no input
    gradient is computed for a part that needs none (the one-blob encoding, a detached
    feature) — only the weight gradients.
    """
    first = mlp[0]
    h, start = None, 0
    for p in parts:
        term = F.linear(p, first.weight[:, start : start + p.shape[-1]])
        h = term if h is None else h + term
        start += p.shape[-1]
    if start != first.in_features:
        raise ValueError(f"parts have {start} features, the first layer takes {first.in_features}")
    for layer in mlp[1:]:
        h = layer(h)
    return h


def _finest_resolution(bounds: torch.Tensor, voxel_sdf: float) -> int:
    if voxel_sdf > 10:
        return int(voxel_sdf)
    return int(float((bounds[1] - bounds[0]).max()) / voxel_sdf)


class PlanarNeRFField(nn.Module):
    """The PlanarNeRF field: points ``(..., 3)`` → SDF, geometry feature, rgb and plane logits.

    Parameters
    ----------
    bounds : (2, 3) array-like
        Scene box (min row, max row) that normalises the points for both encodings.
    n_planes : int
        ``C``, the number of plane classes of the plane MLP.
    config : PlanarNeRFConfig

    ``self.block_plane_gradients`` (from the config, may be changed later) detaches the
    geometry feature at the plane MLP's input and, in :func:`render_rays`, the weights of
    Eq. (3.4).
    """

    def __init__(self, bounds, n_planes: int, config: PlanarNeRFConfig):
        super().__init__()
        cfg = config
        self.config, self.n_planes = cfg, int(n_planes)
        self.block_plane_gradients = cfg.block_plane_gradients
        b = torch.as_tensor(bounds, dtype=torch.float32).reshape(2, 3)
        self.grid = HashGrid(
            b, cfg.levels, cfg.features, cfg.log2_table, cfg.base_resolution,
            max(cfg.base_resolution, _finest_resolution(b, cfg.voxel_sdf)),
        )
        pos_dim = 3 * cfg.n_bins
        self.sdf_net = _mlp(self.grid.out_dim + pos_dim, cfg.hidden_dim, 1 + cfg.geo_feat_dim, cfg.num_layers)
        self.color_net = _mlp(pos_dim + cfg.geo_feat_dim, cfg.hidden_dim_color, 3, cfg.num_layers_color)
        self.plane_net = _mlp(pos_dim + cfg.geo_feat_dim, cfg.hidden_dim_plane, self.n_planes, cfg.num_layers_plane)

    def geometry_parameters(self) -> list[nn.Parameter]:
        """Parameters of the SDF MLP and the hash grid (what the plane loss must not move when blocked)."""
        return [*self.grid.parameters(), *self.sdf_net.parameters()]

    def sdf(self, x: torch.Tensor) -> torch.Tensor:
        """Truncation-normalised SDF ``(...)`` of points ``(..., 3)``."""
        return self._geometry(x.reshape(-1, 3))[0][:, 0].reshape(x.shape[:-1])

    def _geometry(self, flat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        u = self.grid.normalize(flat)
        pos = one_blob(u, self.config.n_bins)
        out = _mlp_on_parts(self.sdf_net, self.grid.encode_normalized(u), pos)
        return out[:, :1], out[:, 1:], pos

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        """``{"sdf" (...), "geo" (..., 15), "rgb" (..., 3) in (0, 1), "plane_logits" (..., C)}`` at points ``(..., 3)``."""
        lead = x.shape[:-1]
        sdf, geo, pos = self._geometry(x.reshape(-1, 3))
        rgb = torch.sigmoid(_mlp_on_parts(self.color_net, pos, geo))
        geo_p = geo.detach() if self.block_plane_gradients else geo
        # Called as a module (not split like the others): its hooks time it (planarnerf_online).
        logits = self.plane_net(torch.cat([pos, geo_p], dim=-1))
        return {
            "sdf": sdf.reshape(lead),
            "geo": geo.reshape(*lead, -1),
            "rgb": rgb.reshape(*lead, 3),
            "plane_logits": logits.reshape(*lead, self.n_planes),
        }


def sdf_to_weights(
    sdf: torch.Tensor, z: torch.Tensor, trunc: float = 0.1, *, mask_behind_surface: bool = True, sc_factor: float = 1.0
) -> torch.Tensor:
    """Normalised ray weights ``(R, S)`` from SDF samples ``sdf`` ``(R, S)`` at sorted depths ``z`` ``(R, S)``.

    ``w_i = σ(s_i / tr) σ(−s_i / tr)`` (Eq. (3.2), Co-SLAM ``sdf2weights``), divided by
    ``Σ_i w_i + 1e-8`` so Eqs. (3.2)–(3.4) become plain weighted sums. With the Co-SLAM
    network, ``s`` is already truncation-normalised, so in metric SDF ``d`` this is
    ``σ(d / tr²) σ(−d / tr²)``, a kernel about ``tr²`` wide; we keep that, as Co-SLAM does.

    ``mask_behind_surface`` (Co-SLAM): the first sign change of ``s`` between samples
    ``i`` and ``i + 1`` marks the first surface, and only samples with
    ``z < z_i + sc_factor · tr`` keep their weight. Deviation: Co-SLAM's ``argmax`` picks
    sample 0 on a ray with no sign change and so keeps only the first ``tr`` of it; we keep
    the whole ray in that case.
    """
    w = torch.sigmoid(sdf / trunc) * torch.sigmoid(-sdf / trunc)
    if mask_behind_surface and sdf.shape[-1] > 1:
        crossing = (sdf[:, 1:] * sdf[:, :-1]) < 0  # (R, S − 1)
        first = crossing.to(torch.uint8).argmax(dim=1, keepdim=True)  # (R, 1)
        z_min = torch.gather(z, 1, first)
        keep = (z < z_min + sc_factor * trunc) | ~crossing.any(dim=1, keepdim=True)
        w = w * keep.to(w.dtype)
    return w / (w.sum(dim=-1, keepdim=True) + 1e-8)


def composite(weights: torch.Tensor, values: torch.Tensor) -> torch.Tensor:
    """``Σ_i w_i v_i`` ``(R, K)`` (or ``(R,)`` for ``values`` ``(R, S)``) with normalised ``weights`` ``(R, S)``."""
    if values.dim() == weights.dim():
        return (weights * values).sum(-1)
    return (weights[..., None] * values).sum(-2)


def depth_guided_samples(
    n_rays: int,
    near: float,
    far: float,
    n_samples: int = 32,
    target_depth: torch.Tensor | None = None,
    range_d: float = 0.1,
    n_range_d: int = 11,
    perturb: bool = True,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Sorted sample depths ``(R, n_samples [+ n_range_d])`` as Co-SLAM ``render_rays``.

    ``n_samples`` evenly spaced depths in ``[near, far]``; with ``target_depth`` ``(R,)``,
    plus ``n_range_d`` evenly spaced in ``D ± range_d`` (or in ``[near, far]`` where
    ``D <= 0``). With ``perturb`` each depth is drawn uniformly between the midpoints to its
    neighbours (stratified sampling). Defaults: Co-SLAM Replica (``n_samples_d`` is 32
    there, 96 for ScanNet).
    """
    z = torch.linspace(near, far, n_samples).expand(n_rays, n_samples)
    if target_depth is not None and n_range_d > 0:
        d = target_depth.reshape(n_rays, 1).to(z.dtype)
        around = torch.linspace(-range_d, range_d, n_range_d)[None] + d
        around = torch.where(d > 0, around, torch.linspace(near, far, n_range_d)[None].expand_as(around))
        z = torch.sort(torch.cat([z, around], dim=-1), dim=-1).values
    if perturb:
        mids = 0.5 * (z[:, 1:] + z[:, :-1])
        upper = torch.cat([mids, z[:, -1:]], -1)
        lower = torch.cat([z[:, :1], mids], -1)
        z = lower + (upper - lower) * torch.rand(z.shape, generator=generator).to(z.device)
    return z.contiguous()


def render_rays(
    field: PlanarNeRFField, origins: torch.Tensor, dirs: torch.Tensor, z: torch.Tensor
) -> dict[str, torch.Tensor]:
    """Render ``R`` rays ``o + z·d`` (``origins``, ``dirs`` ``(R, 3)``; ``z`` ``(R, S)`` sorted).

    Returns ``{"rgb" (R, 3) Eq. (3.2), "depth" (R,) Eq. (3.3), "plane_probs" (R, C)
    Eq. (3.4), "weights" (R, S), "acc" (R,), "depth_var" (R,), "sdf" (R, S), "z" (R, S),
    "plane_logits" (R, S, C)}``. ``p_i`` is the softmax of the plane logits; with
    ``field.block_plane_gradients`` the weights in Eq. (3.4) are detached.
    """
    pts = origins[:, None, :] + dirs[:, None, :] * z[..., None]  # (R, S, 3)
    out = field(pts)
    cfg = field.config
    w = sdf_to_weights(out["sdf"], z, cfg.trunc, mask_behind_surface=cfg.mask_behind_surface, sc_factor=cfg.sc_factor)
    depth = composite(w, z)
    probs = torch.softmax(out["plane_logits"], dim=-1)
    w_plane = w.detach() if field.block_plane_gradients else w
    return {
        "rgb": composite(w, out["rgb"]),
        "depth": depth,
        "plane_probs": composite(w_plane, probs),
        "weights": w,
        "acc": w.sum(-1),
        "depth_var": (w * (z - depth[:, None]) ** 2).sum(-1),
        "sdf": out["sdf"],
        "z": z,
        "plane_logits": out["plane_logits"],
    }


def sdf_losses(z: torch.Tensor, target_depth: torch.Tensor, sdf: torch.Tensor, truncation: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Free-space and SDF losses ``(fs, sdf)`` of Co-SLAM ``get_sdf_loss`` (scalars).

    Per ray depth ``D`` ``(R,)`` and samples ``z``, ``sdf`` ``(R, S)``: front samples
    ``z < D − tr`` fit ``s = 1``; band samples (neither front nor ``z > D + tr``, on rays
    with ``D > 0``) fit ``z + s·tr = D``. Both are squared errors averaged over all ``R·S``
    entries (masked entries count as zero, as in Co-SLAM) and scaled by the other group's
    share of the counted samples (``fs_weight = 1 − n_fs / n``, ``sdf_weight = 1 − n_sdf / n``).
    """
    d = target_depth.reshape(-1, 1)
    front = (z < d - truncation).to(sdf.dtype)
    back = (z > d + truncation).to(sdf.dtype)
    band = (1.0 - front) * (1.0 - back) * (d > 0).to(sdf.dtype)
    n_fs, n_sdf = front.sum(), band.sum()
    n = (n_fs + n_sdf).clamp_min(1.0)
    fs = F.mse_loss(sdf * front, front) * (1.0 - n_fs / n)
    sd = F.mse_loss((z + sdf * truncation) * band, d * band) * (1.0 - n_sdf / n)
    return fs, sd


def plane_loss(plane_probs: torch.Tensor, labels: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Eq. (3.5) with fixed matching: ``−mean_q log P_q[y_q]`` over rays with ``y_q ≠ −1``.

    ``plane_probs`` ``(R, C)`` are the rendered probabilities of Eq. (3.4) (already a
    distribution, so the log is taken directly); ``labels`` ``(R,)`` int. Zero (with a graph)
    when no ray is labelled.
    """
    valid = labels >= 0
    if not bool(valid.any()):
        return plane_probs.sum() * 0.0
    p = plane_probs[valid].gather(1, labels[valid].long()[:, None])[:, 0]
    return -torch.log(p.clamp_min(eps)).mean()


def grid_smoothness(
    grid: HashGrid, n_pts: int = 32, voxel: float = 0.1, margin: float = 0.05, generator: torch.Generator | None = None
) -> torch.Tensor:
    """Total variation of the grid features on a random ``n_pts³`` sub-lattice (Co-SLAM ``smoothness``).

    The lattice of spacing ``voxel`` is placed at a random offset inside the bounds (``margin``
    from the walls where it fits); squared feature differences along x, y, z are summed and
    divided by ``n_pts³``.
    """
    lo, hi = grid.bounds[0], grid.bounds[1]
    span = (n_pts - 1) * voxel
    offset_max = (hi - lo - span - 2 * margin).clamp_min(0.0)
    offset = torch.rand(3, generator=generator).to(lo.device) * offset_max + margin
    ar = torch.arange(n_pts - 1, dtype=torch.float32, device=lo.device)
    coords = torch.stack(torch.meshgrid(ar, ar, ar, indexing="ij"), dim=-1)  # (n−1, n−1, n−1, 3)
    pts = (coords + torch.rand(3, generator=generator).to(lo.device)) * voxel + lo + offset
    f = grid(pts.reshape(-1, 3)).reshape(*coords.shape[:3], -1)
    tv = ((f[1:] - f[:-1]) ** 2).sum() + ((f[:, 1:] - f[:, :-1]) ** 2).sum() + ((f[:, :, 1:] - f[:, :, :-1]) ** 2).sum()
    return tv / n_pts**3


def planarnerf_losses(
    out: dict[str, torch.Tensor],
    target_rgb: torch.Tensor,
    target_depth: torch.Tensor,
    z: torch.Tensor,
    sdf: torch.Tensor,
    plane_labels: torch.Tensor | None,
    weights: dict[str, float] | None = None,
    *,
    trunc: float = 0.1,
    sc_factor: float = 1.0,
    depth_trunc: float = 100.0,
    rgb_missing: float = 0.05,
    field: PlanarNeRFField | None = None,
) -> dict[str, torch.Tensor]:
    """The training losses of one ray batch and their weighted sum ``"total"``.

    ``out`` from :func:`render_rays`; ``target_rgb`` ``(R, 3)``; ``target_depth`` ``(R,)``
    (``<= 0`` invalid); ``z``, ``sdf`` ``(R, S)``; ``plane_labels`` ``(R,)`` (−1 ignored) or
    None. Terms (Co-SLAM ``JointEncoding.forward`` / ``get_loss_from_ret``): ``rgb`` MSE with
    rays of invalid depth down-weighted to ``rgb_missing``; ``depth`` MSE on rays with
    ``0 < D < depth_trunc``; ``fs`` and ``sdf`` of :func:`sdf_losses` with truncation
    ``trunc · sc_factor``; ``smooth`` :func:`grid_smoothness` (only when its weight is > 0 and
    ``field`` is given); ``plane`` Eq. (3.5). ``weights`` overrides :data:`DEFAULT_LOSS_WEIGHTS`.
    """
    wts = {**DEFAULT_LOSS_WEIGHTS, **(weights or {})}
    d = target_depth.reshape(-1)
    valid = (d > 0) & (d < depth_trunc)
    rgb_w = torch.where(valid, 1.0, rgb_missing).to(target_rgb.dtype)[:, None]
    losses: dict[str, torch.Tensor] = {"rgb": F.mse_loss(out["rgb"] * rgb_w, target_rgb * rgb_w)}
    losses["depth"] = F.mse_loss(out["depth"][valid], d[valid]) if bool(valid.any()) else out["depth"].sum() * 0.0
    losses["fs"], losses["sdf"] = sdf_losses(z, d, sdf, trunc * sc_factor)
    if wts.get("smooth", 0.0) > 0 and field is not None:
        losses["smooth"] = grid_smoothness(field.grid)
    if plane_labels is not None:
        losses["plane"] = plane_loss(out["plane_probs"], plane_labels)
    losses["total"] = sum(wts.get(k, 0.0) * v for k, v in losses.items())
    return losses
