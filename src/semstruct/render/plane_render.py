"""Bounded textured planes and their analytic, differentiable renderer (UniPlane, §2.1, Fig. 2.1).

UniPlane refines its reconstructed planes "with a rendering loss with respect to input
images" and models floors, walls and desks "as surfaces with height fields" (§2.1,
§2.4.3). This module is that surface model: each plane ``k`` of a
:class:`~semstruct.types.plane_set.PlaneSet` becomes a square chart of ``R × R`` texels
in an orthonormal in-plane frame ``(o_k, u_k, v_k)`` with a support mask (where the plane
exists), an RGB texture and a height map along the normal. Texel ``(i, j)`` (row ``i``
along ``v``, column ``j`` along ``u``) covers the in-plane square
``[j·s_k, (j+1)·s_k) × [i·s_k, (i+1)·s_k)`` from ``o_k``.

One common ``R`` with a per-plane texel size ``s_k = max(texel, extent_k / R)``: all charts
are one ``(K, ·, R, R)`` tensor, so texture lookups for every pixel of every view are a
single batched gather, and memory is ``K·R²`` whatever the room size (a common texel size
would let the floor of a large room set ``R`` for every clutter plane). Planes smaller
than ``R·texel`` keep the finer ``texel`` and are padded; larger planes get coarser texels.

Rendering is analytic: a pixel ray ``x = o + t·r`` meets plane ``k`` at
``t_k = (d_k − n_k·o) / (n_k·r)``; the hit is kept where it lies in front of the camera and
on a support texel (nearest texel), and the nearest kept hit wins. Visibility is decided
on the base planes and is piecewise constant, so it carries no gradient; colour (bilinear
in the texture) and depth (through the height correction) are differentiable.

Height correction: the displaced surface is ``n·x − d = h(u, v)``. Along the ray this is
the fixed point ``t = t₀ + h(u(t), v(t)) / (n·r)``; :func:`shade` takes
``height_steps`` fixed-point steps from the base hit ``t₀``. One step is exact for a
locally constant height; the iteration contracts while ``|∇h|·tan θ < 1`` (θ the incidence
angle), i.e. for the gentle, centimetre-scale relief the model is meant for. Heights are
assumed small against the spacing of the planes, so they do not change visibility.

Cameras follow :mod:`semstruct.render.raycast`: pinhole ``K`` with pixel centres at
integer coordinates, 4×4 camera-to-world poses in the OpenCV frame, and rays scaled to
camera-frame ``z = 1``, so the ray parameter of a hit is its z-depth.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial

import numpy as np
import torch
from scipy import ndimage

from semstruct.types.plane_set import PlaneSet

__all__ = [
    "TexturedPlanes",
    "RayHits",
    "planes_from_set",
    "camera_rays",
    "trace_rays",
    "shade",
    "shade_hits",
    "bilinear_taps",
    "Sampler",
    "sample_maps",
    "render_planes",
    "texel_centers",
]

_PARALLEL = 1e-8  # |n·r| below this: the ray runs parallel to the plane
_NEAR = 1e-6  # hits closer than this (ray parameter) are behind or at the camera
_CHUNK = 1 << 22  # rays × planes evaluated at once by `trace_rays`


@dataclass(frozen=True, eq=False)
class TexturedPlanes:
    """K bounded planes with texture and height charts of R × R texels (float32 tensors).

    Attributes
    ----------
    planes : torch.Tensor
        (K, 4) rows ``(n, d)``, unit ``n``, ``n·x − d = 0``.
    origins : torch.Tensor
        (K, 3) chart corner ``o_k`` on each plane.
    axes : torch.Tensor
        (K, 2, 3) orthonormal in-plane axes ``u_k, v_k`` with ``u × v = n``.
    texel : torch.Tensor
        (K,) texel edge ``s_k`` in metres.
    support : torch.Tensor
        (K, R, R) bool, texels where the plane exists.
    texture : torch.Tensor
        (K, 3, R, R) RGB in [0, 1].
    height : torch.Tensor
        (K, 1, R, R) displacement along ``n`` in metres.
    """

    planes: torch.Tensor
    origins: torch.Tensor
    axes: torch.Tensor
    texel: torch.Tensor
    support: torch.Tensor
    texture: torch.Tensor
    height: torch.Tensor

    def __post_init__(self) -> None:
        k, r = len(self.planes), self.support.shape[-1]
        expected = {
            "planes": (k, 4),
            "origins": (k, 3),
            "axes": (k, 2, 3),
            "texel": (k,),
            "support": (k, r, r),
            "texture": (k, 3, r, r),
            "height": (k, 1, r, r),
        }
        for name, shape in expected.items():
            if tuple(getattr(self, name).shape) != shape:
                raise ValueError(f"TexturedPlanes.{name} must have shape {shape}, got {tuple(getattr(self, name).shape)}")
        if self.support.dtype != torch.bool:
            raise ValueError(f"TexturedPlanes.support must be bool, got {self.support.dtype}")

    @property
    def resolution(self) -> int:
        return int(self.support.shape[-1])

    def __len__(self) -> int:
        return len(self.planes)

    def with_maps(self, texture: torch.Tensor, height: torch.Tensor) -> "TexturedPlanes":
        """The same planes and supports with other texture (K, 3, R, R) and height (K, 1, R, R) maps."""
        return replace(self, texture=texture, height=height)


@dataclass(frozen=True)
class RayHits:
    """First hits of N rays on textured planes, for the H hit rays (see :func:`trace_rays`).

    Attributes
    ----------
    ray : torch.Tensor
        (H,) long index of each hit ray among the N.
    plane : torch.Tensor
        (H,) long plane index.
    t : torch.Tensor
        (H,) base-plane ray parameter ``t₀``.
    uv0 : torch.Tensor
        (H, 2) texel coordinates ``(x, y)`` of the ray origin's projection (``x`` along ``u``).
    duv : torch.Tensor
        (H, 2) texel coordinates per unit ``t`` (``r·u / s``, ``r·v / s``).
    nr : torch.Tensor
        (H,) ``n·r``.
    """

    ray: torch.Tensor
    plane: torch.Tensor
    t: torch.Tensor
    uv0: torch.Tensor
    duv: torch.Tensor
    nr: torch.Tensor


def planes_from_set(
    plane_set: PlaneSet,
    *,
    texel: float = 0.02,
    resolution: int = 128,
    dilation: float = 1.0,
    fill: float = 0.5,
) -> TexturedPlanes:
    """Textured planes from a reconstructed :class:`PlaneSet` (one chart per plane, in its order).

    Each plane's frame comes from PCA of its projected points (``u`` the major axis); its
    chart is centred on their in-plane bounding box grown by ``dilation`` voxels and has
    texel size ``max(texel, extent / resolution)``. The support holds the texels of the
    projected points, dilated by a square of half-width ``dilation · voxel_size`` (the points
    are voxel centres, ``voxel_size`` apart). A plane without points gets an empty support.

    Parameters
    ----------
    plane_set : PlaneSet
        K planes and their labelled points.
    texel : float, optional
        finest texel edge in metres.
    resolution : int, optional
        R, texels per chart side.
    dilation : float, optional
        support growth in voxels.
    fill : float, optional
        initial grey level of every texture (heights start at 0).

    Returns
    -------
    TexturedPlanes
        TexturedPlanes with K charts.
    """
    if texel <= 0 or resolution < 2 or dilation < 0:
        raise ValueError(f"need texel > 0, resolution >= 2, dilation >= 0; got {texel}, {resolution}, {dilation}")
    points, labels = plane_set.projected()
    charts = [
        _chart(plane_set.planes[k], points[labels == k + 1], dilation * plane_set.voxel_size, texel, resolution)
        for k in range(len(plane_set.planes))
    ]
    k, r = len(charts), resolution
    origins, axes, sizes, support = ([c[i] for c in charts] for i in range(4))
    f32 = dict(dtype=torch.float32)
    return TexturedPlanes(
        planes=torch.as_tensor(plane_set.planes, **f32),
        origins=torch.as_tensor(np.reshape(origins, (k, 3)), **f32),
        axes=torch.as_tensor(np.reshape(axes, (k, 2, 3)), **f32),
        texel=torch.as_tensor(np.reshape(sizes, (k,)), **f32),
        support=torch.as_tensor(np.reshape(support, (k, r, r)), dtype=torch.bool),
        texture=torch.full((k, 3, r, r), float(fill)),
        height=torch.zeros(k, 1, r, r),
    )


def _chart(plane: np.ndarray, points: np.ndarray, margin: float, texel: float, r: int):
    """Corner (3,), axes (2, 3), texel size and support (R, R) of one plane from its projected points (M, 3)."""
    n, d = plane[:3], plane[3]
    basis = _perpendicular_basis(n)
    if len(points) == 0:
        return n * d - r * texel / 2 * basis.sum(0), basis, texel, np.zeros((r, r), bool)
    centre = points.mean(0)
    if len(points) > 1:
        q = (points - centre) @ basis.T
        major = np.linalg.eigh(q.T @ q)[1][:, -1]
        u = major @ basis
        basis = np.stack([u, np.cross(n, u)])
    coords = (points - centre) @ basis.T
    lo, hi = coords.min(0) - margin, coords.max(0) + margin
    size = max(texel, float((hi - lo).max()) / r)
    corner_uv = (lo + hi) / 2 - r * size / 2
    cells = np.clip(np.floor((coords - corner_uv) / size).astype(np.int64), 0, r - 1)
    support = np.zeros((r, r), bool)
    support[cells[:, 1], cells[:, 0]] = True
    grow = int(round(margin / size))
    if grow:
        support = ndimage.binary_dilation(support, np.ones((2 * grow + 1,) * 2, bool))
    return centre + corner_uv @ basis, basis, size, support


def _perpendicular_basis(n: np.ndarray) -> np.ndarray:
    """Two orthonormal vectors (2, 3) spanning the plane of unit normal ``n`` with ``e1 × e2 = n``."""
    helper = np.eye(3)[np.argmin(np.abs(n))]
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(n, e1)])


def camera_rays(K, pose, width: int, height: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Origin (3,) and per-pixel directions (H·W, 3), row-major, of a pinhole camera; directions have camera ``z = 1``."""
    K = torch.as_tensor(np.asarray(K), dtype=torch.float64)
    pose = torch.as_tensor(np.asarray(pose), dtype=torch.float64)
    if K.shape != (3, 3) or pose.shape != (4, 4):
        raise ValueError(f"K must be (3, 3) and pose (4, 4), got {tuple(K.shape)}, {tuple(pose.shape)}")
    v, u = torch.meshgrid(torch.arange(height, dtype=torch.float64), torch.arange(width, dtype=torch.float64), indexing="ij")
    pixels = torch.stack([u.reshape(-1), v.reshape(-1), torch.ones(u.numel(), dtype=torch.float64)], 1)
    dirs = pixels @ torch.linalg.inv(K).T @ pose[:3, :3].T
    return pose[:3, 3].float(), dirs.float()


@torch.no_grad()
def trace_rays(tp: TexturedPlanes, origins: torch.Tensor, dirs: torch.Tensor) -> RayHits:
    """First support hit of each ray (N rays, origins (N, 3) or (3,), dirs (N, 3)) among all planes.

    All rays × planes are intersected at once (in chunks of about 4M pairs): hits behind
    the origin, on parallel planes or off the support (nearest texel) are dropped and the
    smallest remaining ``t`` wins. Visibility is discrete, so this runs without gradient.
    """
    dirs = dirs.float()
    origins = origins.float().expand_as(dirs)
    if len(tp) == 0 or len(dirs) == 0:
        empty = torch.zeros(0, dtype=torch.long)
        return RayHits(empty, empty, torch.zeros(0), torch.zeros(0, 2), torch.zeros(0, 2), torch.zeros(0))
    step = max(1, _CHUNK // len(tp))
    parts = [_trace_chunk(tp, origins[i : i + step], dirs[i : i + step], i) for i in range(0, len(dirs), step)]
    return RayHits(*(torch.cat(field) for field in zip(*parts)))


def _trace_chunk(tp: TexturedPlanes, origins: torch.Tensor, dirs: torch.Tensor, first: int) -> tuple[torch.Tensor, ...]:
    n, d, r = tp.planes[:, :3], tp.planes[:, 3], tp.resolution
    nr = dirs @ n.T  # (N, K)
    t = (d - origins @ n.T) / torch.where(nr.abs() > _PARALLEL, nr, torch.full_like(nr, torch.inf))
    # Texel coordinates of the ray origin's projection and their rate of change along the ray.
    corner = torch.einsum("kai,ki->ka", tp.axes, tp.origins)  # (K, 2)
    uv0 = (torch.einsum("ni,kai->nka", origins, tp.axes) - corner) / tp.texel[:, None]
    duv = torch.einsum("ni,kai->nka", dirs, tp.axes) / tp.texel[:, None]
    front = torch.isfinite(t) & (t > _NEAR)
    cell = torch.floor(uv0 + torch.where(front, t, torch.zeros_like(t))[..., None] * duv)
    inside = front & ((cell >= 0) & (cell < r)).all(-1)
    cell = cell.clamp(0, r - 1).long()
    flat = (torch.arange(len(tp))[None, :] * r + cell[..., 1]) * r + cell[..., 0]
    valid = inside & tp.support.reshape(-1)[flat]
    best_t, best = torch.where(valid, t, torch.full_like(t, torch.inf)).min(1)
    ray = torch.nonzero(torch.isfinite(best_t)).squeeze(1)
    plane = best[ray]
    return ray + first, plane, best_t[ray], uv0[ray, plane], duv[ray, plane], nr[ray, plane]


def bilinear_taps(plane: torch.Tensor, uv: torch.Tensor, resolution: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The 4 texels (N, 4) (flat index ``(k·R + i)·R + j``) and weights (N, 4) of bilinear samples at texel coordinates ``uv`` (N, 2).

    Texel ``(i, j)`` has its centre at ``uv = (j + ½, i + ½)``; outside the chart the border
    texels extend (``grid_sample``'s ``align_corners=False, padding_mode="border"``). The
    weights are differentiable in ``uv``.
    """
    r = resolution
    xy = (uv - 0.5).clamp(0, r - 1)
    low = xy.floor().clamp(max=r - 2)
    wx, wy = (xy - low).unbind(1)
    low = low.long()
    first = (plane * r + low[:, 1]) * r + low[:, 0]
    texels = first[:, None] + torch.tensor([0, 1, r, r + 1])
    return texels, torch.stack([(1 - wx) * (1 - wy), wx * (1 - wy), (1 - wx) * wy, wx * wy], 1)


def sample_maps(maps: torch.Tensor, plane: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """Bilinear samples (N, C) of charts ``maps`` (K, C, R, R) of planes ``plane`` (N,) at texel coordinates ``uv`` (N, 2).

    Equals ``F.grid_sample(maps[k:k+1], 2·uv/R − 1, align_corners=False,
    padding_mode="border")`` for each sample's own plane ``k`` (see :func:`bilinear_taps`),
    done as one gather over all planes instead of one call per plane. Differentiable in
    ``maps`` and ``uv``.
    """
    k, c, r, _ = maps.shape
    texels, weights = bilinear_taps(plane, uv, r)
    # Texel t = k·R² + q of channel ch sits at (k·C + ch)·R² + q in the (K, C, R, R) storage.
    index = (texels // (r * r) * c * r * r + texels % (r * r))[:, None, :] + (torch.arange(c) * r * r)[None, :, None]
    return torch.einsum("nck,nk->nc", maps.reshape(-1)[index], weights)


Sampler = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def shade(hits: RayHits, texture: Sampler, height: Sampler, *, height_steps: int = 2) -> tuple[torch.Tensor, torch.Tensor]:
    """Colour (H, 3) and ray parameter (H,) of traced hits on height-displaced planes.

    ``texture`` and ``height`` map ``(plane (H,), uv (H, 2))`` to samples (H, 3) and (H, 1).
    ``t`` starts at the base hit ``t₀`` and takes ``height_steps`` fixed-point steps
    ``t ← t₀ + h(uv(t)) / (n·r)`` (module docstring); the colour is sampled at the final hit.
    """
    t = hits.t
    for _ in range(height_steps):
        t = hits.t + height(hits.plane, hits.uv0 + t[:, None] * hits.duv)[:, 0] / hits.nr
    return texture(hits.plane, hits.uv0 + t[:, None] * hits.duv), t


def shade_hits(tp: TexturedPlanes, hits: RayHits, *, height_steps: int = 2) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`shade` with the bilinear texture and height maps of ``tp``; differentiable in ``tp.texture`` and ``tp.height``."""
    return shade(hits, partial(sample_maps, tp.texture), partial(sample_maps, tp.height), height_steps=height_steps)


def render_planes(tp: TexturedPlanes, K, pose, width: int, height: int, *, height_steps: int = 2) -> dict[str, torch.Tensor]:
    """Render the textured planes from one pinhole camera.

    Parameters
    ----------
    tp : TexturedPlanes
        the planes.
    K
        (3, 3) intrinsics of the ``width × height`` image.
    pose
        (4, 4) camera-to-world, OpenCV frame.
    height_steps : int, optional
        fixed-point steps of the height correction (0 renders the flat planes).

    Returns
    -------
    dict[str, torch.Tensor]
        ``color`` (H, W, 3) in [0, 1] (0 on a miss), ``depth`` (H, W) z-depth (0 on a
        miss), ``plane_index`` (H, W) long (−1 on a miss) and ``alpha`` (H, W), 1 where a
        plane is hit (coverage for compositing over a background). Colour and depth keep
        the autograd graph of ``tp.texture`` and ``tp.height``.
    """
    origin, dirs = camera_rays(K, pose, width, height)
    hits = trace_rays(tp, origin, dirs)
    color, t = shade_hits(tp, hits, height_steps=height_steps)
    n = width * height
    out_color = torch.zeros(n, 3, dtype=color.dtype).index_put((hits.ray,), color)
    depth = torch.zeros(n, dtype=t.dtype).index_put((hits.ray,), t)
    index = torch.full((n,), -1, dtype=torch.long).index_put((hits.ray,), hits.plane)
    return {
        "color": out_color.reshape(height, width, 3),
        "depth": depth.reshape(height, width),
        "plane_index": index.reshape(height, width),
        "alpha": (index >= 0).float().reshape(height, width),
    }


def texel_centers(tp: TexturedPlanes, k: int) -> torch.Tensor:
    """World positions (R, R, 3) of the texel centres of plane ``k`` on its base plane."""
    r, s = tp.resolution, tp.texel[k]
    c = (torch.arange(r, dtype=torch.float32) + 0.5) * s
    return tp.origins[k] + c[None, :, None] * tp.axes[k, 0] + c[:, None, None] * tp.axes[k, 1]
