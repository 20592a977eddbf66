"""Differentiable mesh rasterization on the CPU in pure torch, for the DMTet distillation of §5.3.2.

EA3D renders its DMTet meshes by rasterization, ``R_rast(Ψ, p_i)`` in Eqs. (5.15)–(5.16),
and composites several parts with a z-buffer, Eq. (5.17). threestudio does this with
nvdiffrast, which needs a GPU; :func:`rasterize` is a small stand-in for 64×64 views:

* **Hard visibility.** Every pixel centre takes the front-most triangle containing it
  (a z-buffer over all faces, no backface culling: the meshes are closed and the depth
  test resolves them; faces with a vertex closer than ``near`` are skipped). Its
  attributes and depth come from perspective-correct barycentric coordinates
  ``λ_i ∝ b_i / z_i`` (``b`` the screen-space barycentrics, ``1/z = Σ b_i / z_i``),
  computed differentiably from the projected vertices, so gradients reach vertex
  positions and attributes inside faces.
* **Soft silhouette** (SoftRas, Liu et al. 2019). Triangle ``j`` covers pixel ``p`` with
  probability ``D_j(p) = sigmoid(δ_j(p) · d_j(p)² / σ)``, ``d`` the screen distance (pixels)
  from the pixel centre to the triangle's edges and ``δ = +1`` inside, ``−1`` outside;
  ``alpha = 1 − Π_j (1 − D_j)``, evaluated as ``1 − exp(−Σ_j softplus(δ_j d_j² / σ))``
  so deep-inside pixels do not take the log of 0. This gives gradients with respect to
  vertex positions at silhouettes. A pixel outside every face but inside the blur band
  takes the attributes of its nearest face at the closest point of that face, so edges
  blended by ``alpha`` have colour.

Only (pixel, face) pairs whose pixel lies in the face's screen bounding box expanded by
``√(σ · ln(1/ε))`` (where ``D < ε = 10⁻⁵``) are evaluated; they are enumerated with
``repeat_interleave``, so memory is O(pairs), never O(faces × pixels), and nothing loops
over faces or pixels.

Camera conventions are those of :mod:`semstruct.render.object_views` and
:func:`semstruct.nn.object_field.view_rays`: poses ``(B, 4, 4)`` camera-to-world in the
OpenCV frame (x right, y down, z forward), intrinsics ``K`` with pixel centres at integer
coordinates (:func:`~semstruct.render.raycast.default_intrinsics`), depth is camera z.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import torch
import torch.nn.functional as F

__all__ = ["DEFAULT_SIGMA", "RasterOutput", "combine_meshes", "project_points", "rasterize"]

DEFAULT_SIGMA = 0.1
"""Blur ``σ`` of the soft silhouette in pixels²: SoftRas's ``σ = 10⁻⁴`` in NDC units at 64×64
(one pixel is 2/64 NDC wide, so ``10⁻⁴ · 32² ≈ 0.1``)."""

_CUTOFF = 1e-5  # coverage D below which a (pixel, face) pair is not enumerated
_EPS_AREA = 1e-12  # screen area (pixels²) below which a face covers no pixel centre


class RasterOutput(NamedTuple):
    """Output of :func:`rasterize` for ``B`` views of ``H × W`` pixels and ``C`` attribute channels."""

    image: torch.Tensor
    """(B, C, H, W) attributes composited over the background: ``alpha · attr + (1 − alpha) · background``."""
    alpha: torch.Tensor
    """(B, H, W) soft coverage in [0, 1], differentiable in vertex positions."""
    depth: torch.Tensor
    """(B, H, W) z-depth of the front-most face covering the pixel centre, 0 where none covers."""
    face_ids: torch.Tensor
    """(B, H, W) long, index of the front-most face covering the pixel centre, −1 where none covers."""


def _poses_and_intrinsics(poses, K, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    poses = torch.as_tensor(poses, dtype=like.dtype, device=like.device)
    if poses.ndim != 3 or tuple(poses.shape[1:]) != (4, 4):
        raise ValueError(f"poses must have shape (B, 4, 4), got {tuple(poses.shape)}")
    b = poses.shape[0]
    K = torch.as_tensor(K, dtype=like.dtype, device=like.device)
    if tuple(K.shape) == (3, 3):
        K = K.expand(b, 3, 3)
    if tuple(K.shape) != (b, 3, 3):
        raise ValueError(f"K must have shape (3, 3) or ({b}, 3, 3), got {tuple(K.shape)}")
    return poses, K


def _as_points(points, name: str) -> torch.Tensor:
    points = torch.as_tensor(points)
    if not points.is_floating_point():
        points = points.to(torch.float32)
    if points.ndim not in (2, 3) or points.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (V, 3) or (B, V, 3), got {tuple(points.shape)}")
    return points


def _camera_points(points: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
    """World points ``(V, 3)`` or ``(B, V, 3)`` → camera-frame points ``(B, V, 3)``: ``Rᵀ (x − t)``."""
    if points.ndim == 3 and points.shape[0] != poses.shape[0]:
        raise ValueError(f"per-view points must have shape ({poses.shape[0]}, V, 3) to match poses, got {tuple(points.shape)}")
    return (points - poses[:, None, :3, 3]) @ poses[:, :3, :3]


def _pixels(cam: torch.Tensor, z: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """Pixel coordinates ``(B, V, 2)`` of camera points ``(B, V, 3)`` divided by depths ``z`` ``(B, V, 1)``."""
    return (cam[..., :2] / z) @ K[:, :2, :2].transpose(1, 2) + K[:, None, :2, 2]


def project_points(points, poses, K) -> torch.Tensor:
    """Project world points into pinhole views: pixel ``u``, ``v`` and camera z-depth, differentiably.

    Parameters
    ----------
    points : (V, 3) or (B, V, 3) float tensor
        World points, shared by all views or one set per view.
    poses : (B, 4, 4)
        Camera-to-world, OpenCV frame.
    K : (3, 3) or (B, 3, 3)
        Intrinsics, pixel centres at integer coordinates.

    Returns
    -------
    (B, V, 3) tensor
        ``(u, v, z)`` with ``(u, v, 1) ∝ K · x_cam`` and ``z`` the camera z of ``x_cam = Rᵀ (x − t)``.
        Points at ``z ≤ 0`` give non-finite or mirrored ``u, v``.
    """
    points = _as_points(points, "points")
    poses, K = _poses_and_intrinsics(poses, K, points)
    cam = _camera_points(points, poses)
    return torch.cat([_pixels(cam, cam[..., 2:], K), cam[..., 2:]], dim=-1)


def _columns(table: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """Columns ``index`` ``(P,)`` of ``table`` ``(R, N)``: ``(R, P)``, each row contiguous.

    Per-pair quantities are rows so that the arithmetic on them runs over contiguous
    memory; ``gather`` with an expanded index does this ~2× faster than ``index_select`` on dim 1.
    """
    return table.gather(1, index.expand(table.shape[0], -1))


def _face_table(tri: torch.Tensor, tri_z: torch.Tensor) -> torch.Tensor:
    """Per-face constants ``(19, N)`` for :func:`_pair_tests` of screen triangles ``(N, 3, 2)`` with vertex depths ``(N, 3)``.

    Rows in blocks of 3 over the edges ``i → i+1``: start ``x``, start ``y``, edge ``x``,
    edge ``y``, ``1 / |edge|²``, ``c_i = 1 / (A · z_{i+2})`` (``A`` the signed screen area),
    then 1 where ``|A| ≥ _EPS_AREA``. The edge function of edge ``i`` is ``A`` times the
    barycentric coordinate of vertex ``i+2``, so ``1/z = Σ_i c_i · edge_i``.
    """
    e = tri.roll(-1, dims=1) - tri
    area = e[:, 0, 0] * -e[:, 2, 1] + e[:, 0, 1] * e[:, 2, 0]
    proper = area.abs() >= _EPS_AREA
    c = torch.where(proper[:, None], 1.0 / (torch.where(proper, area, 1.0)[:, None] * tri_z.roll(-2, dims=1)), 0.0)
    inv_len2 = 1.0 / (e * e).sum(-1).clamp_min(1e-12)
    return torch.cat([tri[..., 0], tri[..., 1], e[..., 0], e[..., 1], inv_len2, c, proper[:, None].to(tri.dtype)], dim=1).T.contiguous()


def _pair_tests(rows: torch.Tensor, px: torch.Tensor, py: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """Soft-silhouette and z-buffer quantities of (pixel, face) pairs, from face-table columns ``(19, P)`` and pixel centres ``(P,)``.

    Returns ``d2`` ``(P,)`` squared distance to the nearest edge, ``edge`` ``(P,)`` its index,
    ``t`` ``(P,)`` the closest point's parameter on it, ``inside`` ``(P,)`` bool (pixel centre
    in the triangle, edges included) and ``inv_depth`` ``(P,)`` the perspective-correct
    ``1/z`` there (meaningful where inside).
    """
    ax, ay, ex, ey, inv_len2, c = rows[:18].view(6, 3, -1).unbind(0)
    wx, wy = px - ax, py - ay
    t = ((wx * ex + wy * ey) * inv_len2).clamp_(0.0, 1.0)
    d2, edge = ((wx - t * ex).square_() + (wy - t * ey).square_()).min(0)
    edge_fn = (ex * wy).sub_(ey * wx).mul_(c)
    inside = (edge_fn >= 0).all(0) & (rows[18] > 0)
    return d2, edge, t.gather(0, edge[None])[0], inside, edge_fn.sum(0)


def _barycentrics(tri: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """Screen-space barycentric coordinates ``(N, 3)`` of points ``p`` ``(N, 2)`` in triangles ``(N, 3, 2)`` of either orientation.

    Triangles of screen area below ``_EPS_AREA`` pixels² get coordinates of no meaning (callers never select them as covering).
    """
    a, b, c = tri.unbind(1)

    def cross(o, x, y):
        return (x[:, 0] - o[:, 0]) * (y[:, 1] - o[:, 1]) - (x[:, 1] - o[:, 1]) * (y[:, 0] - o[:, 0])

    area = cross(a, b, c)
    safe = torch.where(area.abs() >= _EPS_AREA, area, torch.ones_like(area))
    return torch.stack([cross(p, b, c), cross(p, c, a), cross(p, a, b)], dim=1) / safe[:, None]


def _candidate_pairs(tri: torch.Tensor, valid: torch.Tensor, margin: float, n_faces: int, width: int, height: int) -> tuple[torch.Tensor, ...]:
    """Every (pixel, face) pair whose pixel centre lies in the face's screen bounding box expanded by ``margin``.

    ``tri`` ``(B·F, 3, 2)`` screen triangles of ``B`` views, ``valid`` ``(B·F,)`` bool (invalid
    faces get no pairs). Returns ``(P,)`` long tensors: flat face ``b·F + f``, pixel ``x``,
    pixel ``y`` and flat pixel ``b·H·W + y·W + x``, grouped by face.
    """
    lo = tri.amin(1) - margin
    hi = tri.amax(1) + margin
    # Clamp before casting: faces near the camera plane project to huge coordinates.
    x0 = lo[:, 0].ceil().clamp(0, width).long()
    x1 = hi[:, 0].floor().clamp(-1, width - 1).long()
    y0 = lo[:, 1].ceil().clamp(0, height).long()
    y1 = hi[:, 1].floor().clamp(-1, height - 1).long()
    nx = (x1 - x0 + 1).clamp_min(0)
    counts = torch.where(valid, nx * (y1 - y0 + 1).clamp_min(0), 0)
    index = torch.arange(tri.shape[0], device=tri.device)
    base = torch.div(index, n_faces, rounding_mode="floor") * (width * height) + y0 * width + x0
    face = torch.repeat_interleave(index, counts)
    # One gather of every per-face integer a pair needs.
    start, nx, x0, y0, base = _columns(torch.stack([torch.cumsum(counts, 0) - counts, nx, x0, y0, base]), face)
    k = torch.arange(face.shape[0], device=tri.device) - start
    row = torch.div(k, nx, rounding_mode="floor")
    col = k - row * nx
    return face, x0 + col, y0 + row, base + row * width + col


def rasterize(
    verts,
    faces,
    attrs,
    poses,
    K,
    width: int = 64,
    height: int = 64,
    *,
    sigma: float = DEFAULT_SIGMA,
    background=1.0,
    near: float = 1e-3,
) -> RasterOutput:
    """Rasterize a triangle mesh with per-vertex attributes into pinhole views (method: module docstring).

    Parameters
    ----------
    verts : (V, 3) or (B, V, 3) float tensor
        World vertex positions, shared by all views or one set per view; the outputs take
        its dtype.
    faces : (F, 3) long tensor
        Vertex indices in ``[0, V)``.
    attrs : (V, C) float tensor
        Per-vertex attributes (e.g. RGB in [0, 1]), interpolated perspective-correctly.
    poses : (B, 4, 4)
        Camera-to-world, OpenCV frame.
    K : (3, 3) or (B, 3, 3)
        Intrinsics for a ``width × height`` image.
    width, height : int
    sigma : float
        Blur ``σ`` of the soft silhouette, pixels² (default :data:`DEFAULT_SIGMA`).
    background : float or (C,)
        Attribute value behind the mesh (1 = white).
    near : float
        Faces with a vertex at camera z below ``near`` are not drawn.

    Returns
    -------
    RasterOutput
        ``image`` gets gradients with respect to ``verts`` (through the interpolation and
        ``alpha``) and ``attrs``; ``alpha`` with respect to ``verts``; ``depth`` is
        differentiable where a face covers the pixel.
    """
    verts = _as_points(verts, "verts")
    poses, K = _poses_and_intrinsics(poses, K, verts)
    faces = torch.as_tensor(faces, device=verts.device)
    n_verts = verts.shape[-2]
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.is_floating_point() or faces.dtype == torch.bool:
        raise ValueError(f"faces must be an integer tensor of shape (F, 3), got {faces.dtype} of shape {tuple(faces.shape)}")
    faces = faces.long()
    if faces.numel() and (faces.min() < 0 or faces.max() >= n_verts):
        raise ValueError(f"faces must index vertices in [0, {n_verts}), got indices in [{int(faces.min())}, {int(faces.max())}]")
    attrs = torch.as_tensor(attrs, dtype=verts.dtype, device=verts.device)
    if attrs.ndim != 2 or attrs.shape[0] != n_verts:
        raise ValueError(f"attrs must have shape ({n_verts}, C), got {tuple(attrs.shape)}")
    n_channels = attrs.shape[1]
    bg = torch.as_tensor(background, dtype=verts.dtype, device=verts.device)
    if bg.ndim > 1 or (bg.ndim == 1 and bg.shape[0] != n_channels):
        raise ValueError(f"background must be a scalar or have shape ({n_channels},), got shape {tuple(bg.shape)}")
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or int(value) != value or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    width, height = int(width), int(height)
    if not (math.isfinite(sigma) and sigma > 0):
        raise ValueError(f"sigma must be a positive number, got {sigma!r}")
    if not (math.isfinite(near) and near > 0):
        raise ValueError(f"near must be a positive number, got {near!r}")

    n_views, n_pix = poses.shape[0], height * width
    n_faces = max(faces.shape[0], 1)  # divisor of flat face ids; an empty mesh has no pairs
    cam = _camera_points(verts, poses)  # (B, V, 3)
    # Vertices and faces of all views in flat lists: face b·F + f is face f seen by view b.
    # Clamping keeps the division and its gradient finite; faces with a vertex closer than
    # near are skipped, so clamped coordinates never reach an output.
    uv = _pixels(cam, cam[..., 2:].clamp_min(near), K).reshape(-1, 2)  # (B·V, 2)
    z = cam[..., 2].reshape(-1)  # (B·V,)
    vid = (faces[None] + n_verts * torch.arange(n_views, device=verts.device)[:, None, None]).reshape(-1, 3)  # (B·F, 3)

    with torch.no_grad():
        tri, tri_z = uv.detach()[vid], z.detach()[vid]
        valid = (tri_z > near).all(1)
        margin = math.sqrt(sigma * math.log((1.0 - _CUTOFF) / _CUTOFF))
        pair_face, px, py, pair_pix = _candidate_pairs(tri, valid, margin, n_faces, width, height)
        p = torch.stack([px, py], dim=1).to(verts.dtype)
        d2, edge, t, inside, inv_depth = _pair_tests(_columns(_face_table(tri, tri_z), pair_face), p[:, 0], p[:, 1])

        # One score per pair ranks both choices: a covering face by 1/z > 0 (the front-most
        # maximises it), a face that does not cover the pixel by −d² ≤ 0 (the nearest maximises it).
        score = torch.where(inside, inv_depth, -d2)
        best = torch.full((n_views * n_pix,), -math.inf, dtype=verts.dtype, device=verts.device).scatter_reduce(0, pair_pix, score, "amax")
        covered = best > 0
        pair_id = torch.where(score == best[pair_pix], torch.arange(score.shape[0], device=verts.device), -1)
        winner = torch.full((n_views * n_pix,), -1, dtype=torch.long, device=verts.device).scatter_reduce(0, pair_pix, pair_id, "amax")
        sel_pix = torch.nonzero(winner >= 0)[:, 0]
        sel_pair = winner[sel_pix]
        sel_face = pair_face[sel_pair]
        sel_covered = covered[sel_pix]
        sel_edge = edge[sel_pair]

    # Squared distance to the nearest edge's closest point q = a + t·(b − a) with t held fixed:
    # t minimises the distance (or sits at a clamp), so by the envelope theorem this gives
    # the exact gradient of d² in the vertex positions.
    corner = 3 * pair_face
    start = uv.index_select(0, vid.view(-1).index_select(0, corner + edge))
    end = uv.index_select(0, vid.view(-1).index_select(0, corner + (edge + 1) % 3))
    d2 = (p - start - t[:, None] * (end - start)).square().sum(1)
    signed = torch.where(inside, 1.0 / sigma, -1.0 / sigma).to(verts.dtype)
    log_transmission = torch.zeros(n_views * n_pix, dtype=verts.dtype, device=verts.device).index_add(
        0, pair_pix, F.softplus(signed * d2), alpha=-1
    )
    alpha = 1.0 - torch.exp(log_transmission)

    # Differentiable screen barycentrics of the selected point of each selected face: the
    # pixel centre where the face covers it, else the closest point of its nearest edge.
    s_vid = vid.index_select(0, sel_face)  # (N, 3)
    s_tri = uv[s_vid]  # (N, 3, 2)
    s_p = p.index_select(0, sel_pair)
    slots = torch.arange(3, device=verts.device)
    a = s_tri.gather(1, sel_edge[:, None, None].expand(-1, 1, 2))[:, 0]
    e = s_tri.gather(1, ((sel_edge + 1) % 3)[:, None, None].expand(-1, 1, 2))[:, 0] - a
    s_t = (((s_p - a) * e).sum(1) / (e * e).sum(1).clamp_min(1e-12)).clamp(0.0, 1.0)[:, None]
    bary_out = torch.where(slots == sel_edge[:, None], 1.0 - s_t, 0.0) + torch.where(slots == ((sel_edge + 1) % 3)[:, None], s_t, 0.0)
    s_bary = torch.where(sel_covered[:, None], _barycentrics(s_tri, s_p), bary_out)
    w = s_bary / z[s_vid]
    s_inv_depth = w.sum(1, keepdim=True)
    s_attrs = (w[..., None] * attrs[faces[sel_face % n_faces]]).sum(1) / s_inv_depth  # (N, C)

    attr_img = torch.zeros(n_views * n_pix, n_channels, dtype=verts.dtype, device=verts.device).index_copy(0, sel_pix, s_attrs)
    depth_vals = torch.where(sel_covered, 1.0 / s_inv_depth[:, 0], 0.0)
    depth = torch.zeros(n_views * n_pix, dtype=verts.dtype, device=verts.device).index_copy(0, sel_pix, depth_vals)
    face_ids = torch.full((n_views * n_pix,), -1, dtype=torch.long, device=verts.device)
    face_ids[sel_pix[sel_covered]] = sel_face[sel_covered] % n_faces

    image = alpha[:, None] * attr_img + (1.0 - alpha[:, None]) * bg
    return RasterOutput(
        image.reshape(n_views, height, width, n_channels).permute(0, 3, 1, 2),
        alpha.reshape(n_views, height, width),
        depth.reshape(n_views, height, width),
        face_ids.reshape(n_views, height, width),
    )


def combine_meshes(meshes: Sequence[tuple]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Concatenate meshes into one, offsetting face indices, for z-buffer compositing of parts (Eq. (5.17)).

    Rendering the result with :func:`rasterize` is ``Z((Y_m, MVP · G), (Y_r, MVP))``: each
    part keeps its own vertices (transform a part before combining to move it), and the
    depth test decides per pixel which part is seen, so a part moved in front of another
    occludes it.

    Parameters
    ----------
    meshes : sequence of (verts, faces, attrs)
        ``verts`` ``(V_k, 3)`` (or ``(B, V_k, 3)``, the same ``B`` for all), ``faces``
        ``(F_k, 3)`` long, ``attrs`` ``(V_k, C)`` with the same ``C`` for all.

    Returns
    -------
    verts : (Σ V_k, 3) or (B, Σ V_k, 3)
    faces : (Σ F_k, 3) long
        Faces of mesh ``k`` come after those of meshes ``0 … k−1``, indices shifted by ``Σ_{l<k} V_l``.
    attrs : (Σ V_k, C)
    """
    if len(meshes) == 0:
        raise ValueError("meshes must hold at least one (verts, faces, attrs) triple, got none")
    verts, faces, attrs = [], [], []
    offset = 0
    for k, mesh in enumerate(meshes):
        if len(mesh) != 3:
            raise ValueError(f"meshes[{k}] must be a (verts, faces, attrs) triple, got {len(mesh)} items")
        v = _as_points(mesh[0], f"meshes[{k}] verts")
        f = torch.as_tensor(mesh[1], device=v.device)
        a = torch.as_tensor(mesh[2], device=v.device)
        if f.ndim != 2 or f.shape[1] != 3 or f.is_floating_point():
            raise ValueError(f"meshes[{k}] faces must be an integer tensor of shape (F, 3), got {f.dtype} of shape {tuple(f.shape)}")
        if a.ndim != 2 or a.shape[0] != v.shape[-2]:
            raise ValueError(f"meshes[{k}] attrs must have shape ({v.shape[-2]}, C), got {tuple(a.shape)}")
        verts.append(v)
        faces.append(f.long() + offset)
        attrs.append(a)
        offset += v.shape[-2]
    if len({v.shape[:-2] for v in verts}) > 1:
        raise ValueError(f"meshes must all have shared (V, 3) or all per-view (B, V, 3) verts of one B, got shapes {[tuple(v.shape) for v in verts]}")
    if len({a.shape[1] for a in attrs}) > 1:
        raise ValueError(f"meshes must all have the same number of attribute channels, got {[a.shape[1] for a in attrs]}")
    return torch.cat(verts, dim=-2), torch.cat(faces), torch.cat(attrs)
