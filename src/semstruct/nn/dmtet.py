"""Deep Marching Tetrahedra (Shen et al. 2021) in pure torch: the part representation of EA3D (§5.3.2).

§5.3.2 models each object part by a DMTet ``Y = Ψ(v_i; (S, D))`` (Eq. 5.10): a deformable
tetrahedral grid whose vertices ``v_i`` carry a signed distance ``S(v_i)`` and an offset
``D(v_i)``, and a differentiable marching-tetrahedra layer that turns the SDF on the
deformed grid ``V + D`` into a triangle mesh ``Y``. The target part and the remaining parts
each get one (Eqs. 5.11–5.14), initialised from their 3D masks.

* :func:`cube_tet_grid` is the grid: cubes split into six tetrahedra each (Kuhn /
  Freudenthal), in place of the quartet grids DMTet and threestudio load from disk.
* :func:`marching_tetrahedra` is the marching layer, vectorised over tetrahedra as
  threestudio's ``MarchingTetrahedraHelper``: one mesh vertex at the linear zero crossing
  of each unique sign-changing edge, one or two triangles per crossed tetrahedron.
* :class:`DMTet` is ``Ψ``: a sin/cos positional encoding of the grid vertices (not the
  hash grid of :mod:`semstruct.nn.hash_grid`: the grid is coarse and its vertices
  fixed, so a smooth encoding suffices and keeps the SDF free of hash collisions), MLPs
  ``S`` and ``D`` with the offset bounded by ``tanh`` to ``deform_scale`` cells, and an
  albedo MLP for textured rendering.
* :func:`fit_sdf_to_occupancy` is the mask initialisation of Eqs. (5.11)–(5.14);
  :func:`sphere_init` the shape-prior start without a mask (Magic3D / threestudio), the
  "without 3D-mask initialisation" ablation of Fig. 5.7.

Sign convention: negative SDF is inside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import torch
import trimesh
from scipy.ndimage import distance_transform_edt
from torch import nn

__all__ = [
    "DMTet",
    "DMTetConfig",
    "TetGrid",
    "cube_tet_grid",
    "fit_sdf_to_occupancy",
    "marching_tetrahedra",
    "mesh_to_trimesh",
    "occupancy_sdf",
    "sphere_init",
]

# The six tetrahedra of the unit cube, as corner offsets (dx, dy, dz): the monotone paths
# 000 → 111, one per order of the axes, so every cube is split around the same diagonal and
# neighbouring cubes split their shared faces alike. Paths of odd axis orders have their
# middle vertices swapped, which makes every tetrahedron positively oriented.
_KUHN_TETS = torch.tensor(
    [
        [(0, 0, 0), (1, 0, 0), (1, 1, 0), (1, 1, 1)],
        [(0, 0, 0), (1, 0, 1), (1, 0, 0), (1, 1, 1)],
        [(0, 0, 0), (1, 1, 0), (0, 1, 0), (1, 1, 1)],
        [(0, 0, 0), (0, 1, 0), (0, 1, 1), (1, 1, 1)],
        [(0, 0, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1)],
        [(0, 0, 0), (0, 1, 1), (0, 0, 1), (1, 1, 1)],
    ],
    dtype=torch.long,
)

# Local edges of a tetrahedron (vertex pairs); the triangle table refers to them by position.
_TET_EDGES = torch.tensor([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]], dtype=torch.long)

# Triangles per case, case = Σ 2^i over the inside vertices i (sdf < 0), as local edge ids;
# −1 pads cases with one triangle. One inside (or outside) vertex cuts off a triangle, two
# cut a quad, split along one diagonal. Winding is counter-clockwise seen from the positive
# side for a positively oriented tetrahedron, so normals point from inside to outside.
_TRIANGLES = torch.tensor(
    [
        [[-1, -1, -1], [-1, -1, -1]],
        [[0, 1, 2], [-1, -1, -1]],
        [[0, 4, 3], [-1, -1, -1]],
        [[1, 2, 4], [1, 4, 3]],
        [[1, 3, 5], [-1, -1, -1]],
        [[0, 5, 2], [0, 3, 5]],
        [[0, 4, 5], [0, 5, 1]],
        [[2, 4, 5], [-1, -1, -1]],
        [[2, 5, 4], [-1, -1, -1]],
        [[0, 1, 5], [0, 5, 4]],
        [[0, 5, 3], [0, 2, 5]],
        [[1, 5, 3], [-1, -1, -1]],
        [[1, 3, 4], [1, 4, 2]],
        [[0, 3, 4], [-1, -1, -1]],
        [[0, 2, 1], [-1, -1, -1]],
        [[-1, -1, -1], [-1, -1, -1]],
    ],
    dtype=torch.long,
)

# The initialisations clip their target signed distances at this many cells: far from the
# surface only the sign matters, and a bounded target is easier for the MLP to fit.
_CLIP_CELLS = 3.0


class TetGrid(NamedTuple):
    """A tetrahedral grid."""

    vertices: torch.Tensor
    """(V, 3) float, inside ``[−bound, bound]³``."""
    tets: torch.Tensor
    """(T, 4) long vertex indices, each tetrahedron positively oriented."""


def _is_int(value, minimum: int) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, np.integer)) and value >= minimum


def cube_tet_grid(resolution: int, bound: float = 1.0) -> TetGrid:
    """A ``resolution³`` grid of cubes over ``[−bound, bound]³``, each split into 6 tetrahedra (Kuhn / Freudenthal).

    Every cube is split around its (0, 0, 0)–(1, 1, 1) diagonal, so neighbouring cubes
    split their shared faces the same way and the tetrahedra tile the box; vertices shared
    by cubes appear once. The grid has ``(resolution + 1)³`` vertices and ``6 · resolution³``
    tetrahedra, each of volume ``h³ / 6`` with ``h = 2 · bound / resolution`` and
    positively oriented (``det[v1 − v0, v2 − v0, v3 − v0] > 0``), as
    :func:`marching_tetrahedra` expects.

    Vertex ``(i · n + j) · n + k``, ``n = resolution + 1``, sits at
    ``−bound + h · (i, j, k)``: ``vertices.reshape(n, n, n, 3)`` is the lattice with x along
    the first axis. These ``vertices`` are the points to query for an occupancy mask
    (:func:`fit_sdf_to_occupancy`).

    Returns
    -------
    TetGrid
        ``vertices`` (V, 3) float32, ``tets`` (T, 4) long.
    """
    if not _is_int(resolution, 1):
        raise ValueError(f"resolution must be a positive integer, got {resolution!r}")
    if not (isinstance(bound, (int, float)) and math.isfinite(bound) and bound > 0):
        raise ValueError(f"bound must be a positive finite number, got {bound!r}")
    n = int(resolution) + 1
    axis = torch.linspace(-bound, bound, n)
    vertices = torch.stack(torch.meshgrid(axis, axis, axis, indexing="ij"), dim=-1).reshape(-1, 3)
    origins = torch.arange(n**3).reshape(n, n, n)[:-1, :-1, :-1].reshape(-1)  # (C,) corner (0, 0, 0) of each cube
    offsets = _KUHN_TETS @ torch.tensor([n * n, n, 1])  # (6, 4)
    tets = (origins[:, None, None] + offsets[None]).reshape(-1, 4)
    return TetGrid(vertices, tets)


def marching_tetrahedra(vertices: torch.Tensor, tets: torch.Tensor, sdf: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Triangle mesh of the surface of ``{sdf < 0}`` on a tetrahedral grid (DMTet's marching layer, Eq. 5.10).

    A tetrahedron whose vertices differ in sign (``sdf < 0`` inside, ``≥ 0`` outside)
    contributes one triangle (one vertex apart) or two (two and two) from the standard
    16-case table. Each sign-changing edge ``(a, b)`` gives one mesh vertex, at the zero of
    the linear interpolation, ``(s_b v_a − s_a v_b) / (s_b − s_a)``; edges are deduplicated
    by the key ``min · V + max``, so tetrahedra sharing an edge share the vertex and the
    mesh is watertight wherever the surface stays inside the grid. Vectorised over
    tetrahedra.

    Parameters
    ----------
    vertices : (V, 3) float tensor
        Grid vertex positions (deformed or not); the mesh is differentiable in them.
    tets : (T, 4) long tensor
        Vertex indices, each tetrahedron positively oriented (as :func:`cube_tet_grid`
        returns them): triangles are wound by this order, so an inverted tetrahedron gives
        an inward-facing triangle.
    sdf : (V,) float tensor
        Signed distance at the vertices, negative inside; the mesh is differentiable in it.

    Returns
    -------
    verts : (M, 3) float tensor
        One vertex per sign-changing edge.
    faces : (F, 3) long tensor
        Triangles with counter-clockwise winding seen from outside: normals point from
        negative to positive SDF. Both are empty when no tetrahedron changes sign.
    """
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not vertices.is_floating_point():
        raise ValueError(f"vertices must be a float tensor of shape (V, 3), got {vertices.dtype} {tuple(vertices.shape)}")
    n_vertices = vertices.shape[0]
    if tets.ndim != 2 or tets.shape[1] != 4 or tets.dtype != torch.long:
        raise ValueError(f"tets must be a long tensor of shape (T, 4), got {tets.dtype} {tuple(tets.shape)}")
    if tets.numel() and (int(tets.min()) < 0 or int(tets.max()) >= n_vertices):
        raise ValueError(f"tets must index vertices in [0, {n_vertices}), got values in [{int(tets.min())}, {int(tets.max())}]")
    if sdf.shape != (n_vertices,) or not sdf.is_floating_point():
        raise ValueError(f"sdf must be a float tensor of shape ({n_vertices},), got {sdf.dtype} {tuple(sdf.shape)}")
    device = vertices.device
    inside = sdf < 0
    # Reductions over a trailing axis of 4 (or 2) are slow on CPU; sums of columns are not.
    bits = inside.long()[tets]  # (T, 4)
    cases = bits[:, 0] + 2 * bits[:, 1] + 4 * bits[:, 2] + 8 * bits[:, 3]
    crossed = (cases > 0) & (cases < 15)
    tets, cases = tets[crossed], cases[crossed]  # (S, 4), (S,)
    ends = tets[:, _TET_EDGES.to(device)]  # (S, 6, 2)
    first, second = torch.minimum(ends[..., 0], ends[..., 1]), torch.maximum(ends[..., 0], ends[..., 1])  # (S, 6)
    changes = inside[first] != inside[second]
    keys, slot = torch.unique(first[changes] * n_vertices + second[changes], return_inverse=True)
    edge_vertex = torch.full_like(first, -1)
    edge_vertex[changes] = slot
    a, b = keys // n_vertices, keys % n_vertices
    sa, sb = sdf[a, None], sdf[b, None]
    verts = (sb * vertices[a] - sa * vertices[b]) / (sb - sa)
    local = _TRIANGLES.to(device)[cases].reshape(-1, 6)  # (S, 6): two triangles' local edges
    faces = edge_vertex.gather(1, local.clamp_min(0)).reshape(-1, 3)
    return verts, faces[local.reshape(-1, 3)[:, 0] >= 0]


@dataclass(frozen=True, kw_only=True)
class DMTetConfig:
    """Hyper-parameters of :class:`DMTet`.

    Attributes
    ----------
    grid_resolution : int
        Cubes per side of the :func:`cube_tet_grid` (threestudio's DMTet stage: a quartet
        grid of resolution 128; 24 at CPU scale).
    bound : float
        The grid covers ``[−bound, bound]³``.
    hidden_dim : int
        Width of the one hidden layer of the ``S``, ``D`` and albedo MLPs (threestudio's
        ``VanillaMLP``: one hidden layer of 64).
    frequencies : int
        Octaves of the positional encoding ``(x, sin(2^k π x / bound), cos(2^k π x / bound))``,
        ``k < frequencies``.
    deform_scale : float
        The offset is ``deform_scale · h · tanh(D(v))`` per axis, ``h`` the cell size:
        0.5 is threestudio's ``normalize_grid_deformation`` bound ("half tet size"). At most
        0.5, so that neighbouring vertices cannot swap places along an axis; tetrahedra can
        still flatten or fold near the bound, which nothing here regularises.
    seed : int
        Seeds the initialisation (the global RNG is left as it was).
    """

    grid_resolution: int
    bound: float = 1.0
    hidden_dim: int = 64
    frequencies: int = 6
    deform_scale: float = 0.5
    seed: int

    def __post_init__(self) -> None:
        for name in ("grid_resolution", "hidden_dim"):
            if not _is_int(getattr(self, name), 1):
                raise ValueError(f"DMTetConfig.{name} must be a positive integer, got {getattr(self, name)!r}")
        if not _is_int(self.frequencies, 0):
            raise ValueError(f"DMTetConfig.frequencies must be a non-negative integer, got {self.frequencies!r}")
        if not (math.isfinite(self.bound) and self.bound > 0):
            raise ValueError(f"DMTetConfig.bound must be a positive finite number, got {self.bound!r}")
        if not 0 <= self.deform_scale <= 0.5:
            raise ValueError(f"DMTetConfig.deform_scale must lie in [0, 0.5] (cells), got {self.deform_scale!r}")
        if not _is_int(self.seed, 0):
            raise ValueError(f"DMTetConfig.seed must be a non-negative integer, got {self.seed!r}")


def _mlp(in_dim: int, hidden: int, out_dim: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, out_dim))


class DMTet(nn.Module):
    """``Ψ(v_i; (S, D))`` of Eq. (5.10) on a :func:`cube_tet_grid`, plus an albedo field.

    ``S`` and ``D`` are MLPs on the positional encoding of the (undeformed) grid vertices,
    as threestudio's ``tetrahedra-sdf-grid`` evaluates its networks on ``grid_vertices``;
    the mesh is :func:`marching_tetrahedra` of ``S`` on ``V + D``. The last layer of ``D``
    starts at zero, so optimisation starts from the regular grid. The albedo is
    ``sigmoid(MLP(γ(x)))`` in ``[0, 1]``, for rasterising the mesh in colour (Eq. 5.15).

    Attributes
    ----------
    grid_vertices : (V, 3) float buffer
        The grid points ``X``; query occupancy here (Eq. 5.12).
    grid_tets : (T, 4) long buffer
    cell_size : float
        ``h = 2 · bound / grid_resolution``.
    """

    def __init__(self, config: DMTetConfig) -> None:
        super().__init__()
        self.config = cfg = config
        grid = cube_tet_grid(cfg.grid_resolution, cfg.bound)
        self.register_buffer("grid_vertices", grid.vertices, persistent=False)
        self.register_buffer("grid_tets", grid.tets, persistent=False)
        self.register_buffer("_octaves", (2.0 ** torch.arange(cfg.frequencies)) * math.pi / cfg.bound, persistent=False)
        self.cell_size = 2.0 * cfg.bound / cfg.grid_resolution
        in_dim = 3 * (1 + 2 * cfg.frequencies)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed)
            self.sdf_net = _mlp(in_dim, cfg.hidden_dim, 1)
            self.deformation_net = _mlp(in_dim, cfg.hidden_dim, 3)
            self.albedo_net = _mlp(in_dim, cfg.hidden_dim, 3)
        nn.init.zeros_(self.deformation_net[-1].weight)
        nn.init.zeros_(self.deformation_net[-1].bias)

    def encode(self, points: torch.Tensor) -> torch.Tensor:
        """Positional encoding ``γ(x)`` ``(N, 3 · (1 + 2 · frequencies))`` of points ``(N, 3)``."""
        angles = (points[:, :, None] * self._octaves).flatten(1)  # (N, 3 · F)
        return torch.cat([points / self.config.bound, torch.sin(angles), torch.cos(angles)], dim=1)

    def sdf_and_deformation(self) -> tuple[torch.Tensor, torch.Tensor]:
        """``S(v_i)`` ``(V,)`` and the offsets ``D(v_i)`` ``(V, 3)``, each coordinate within ``deform_scale · h``."""
        features = self.encode(self.grid_vertices)
        offsets = self.config.deform_scale * self.cell_size * torch.tanh(self.deformation_net(features))
        return self.sdf_net(features)[:, 0], offsets

    def mesh(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The mesh ``Y`` of Eq. (5.10): :func:`marching_tetrahedra` of ``S`` on ``V + D``; verts (M, 3), faces (F, 3)."""
        sdf, offsets = self.sdf_and_deformation()
        return marching_tetrahedra(self.grid_vertices + offsets, self.grid_tets, sdf)

    def albedo(self, points: torch.Tensor) -> torch.Tensor:
        """RGB albedo ``(N, 3)`` in ``[0, 1]`` at points ``(N, 3)``."""
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), got {tuple(points.shape)}")
        return torch.sigmoid(self.albedo_net(self.encode(points)))


def _fit_sdf(dmtet: DMTet, target: torch.Tensor, iterations: int, lr: float, weights: torch.Tensor | None = None) -> list[float]:
    """Adam on ``S`` alone: squared error to ``target`` ``(V,)`` over all grid vertices, averaged with ``weights`` (V,) (uniform if None); the loss per iteration."""
    if not _is_int(iterations, 1):
        raise ValueError(f"iterations must be a positive integer, got {iterations!r}")
    if not (math.isfinite(lr) and lr > 0):
        raise ValueError(f"lr must be a positive finite number, got {lr!r}")
    optimizer = torch.optim.Adam(dmtet.sdf_net.parameters(), lr=lr)
    encoded = dmtet.encode(dmtet.grid_vertices)
    weights = torch.full_like(target, 1.0 / len(target)) if weights is None else weights / weights.sum()
    losses = []
    for _ in range(int(iterations)):
        optimizer.zero_grad(set_to_none=True)
        loss = ((dmtet.sdf_net(encoded)[:, 0] - target).square() * weights).sum()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    return losses


def occupancy_sdf(occupied: torch.Tensor, resolution: int, bound: float = 1.0) -> torch.Tensor:
    """Signed distance ``(V,)`` from a vertex mask ``occupied`` ``(V,)`` over ``cube_tet_grid(resolution, bound)``: negative on occupied vertices.

    ``−(d_in − h/2)`` on occupied vertices and ``d_out − h/2`` on the rest, ``d_in`` / ``d_out``
    the Euclidean distance to the nearest vertex of the other kind
    (``scipy.ndimage.distance_transform_edt`` on the lattice), so the zero level lies halfway
    between occupied and free neighbours; clipped to ``±3 h``.
    """
    if not _is_int(resolution, 1):
        raise ValueError(f"resolution must be a positive integer, got {resolution!r}")
    n = int(resolution) + 1
    if occupied.shape != (n**3,) or occupied.dtype != torch.bool:
        raise ValueError(f"occupied must be a bool tensor of shape ({n**3},), got {occupied.dtype} {tuple(occupied.shape)}")
    n_occupied = int(occupied.sum())
    if n_occupied in (0, n**3):
        raise ValueError(f"occupied must mark some but not all of the {n**3} vertices, got {n_occupied} occupied")
    mask = occupied.reshape(n, n, n).cpu().numpy()
    inside = distance_transform_edt(mask)
    outside = distance_transform_edt(~mask)
    cells = np.where(mask, 0.5 - inside, outside - 0.5).clip(-_CLIP_CELLS, _CLIP_CELLS)
    return torch.as_tensor(cells.reshape(-1) * (2.0 * bound / resolution), dtype=torch.float32, device=occupied.device)


def fit_sdf_to_occupancy(dmtet: DMTet, occupied: torch.Tensor, iterations: int = 300, lr: float = 1e-2) -> list[float]:
    """Initialise ``S`` from a 3D mask (Eqs. 5.11–5.14): occupied vertices inside, the rest outside.

    ``occupied`` is ``V_m = {x ∈ X | O_m(x) > λ}`` (Eq. 5.12) over ``X = dmtet.grid_vertices``.
    Rather than ``±1``, ``S`` is fitted (Adam, squared error) to the clipped signed
    distance of :func:`occupancy_sdf`, a smoother field whose zero level lies halfway
    between occupied and free vertices. ``D`` is left as it is. The error is class-balanced
    (occupied and free vertices weigh half each): with a plain mean, a thin part of 48
    occupied vertices out of 15,625 (a creature's ears at resolution 24) was fitted as all
    outside after 200 iterations and the DMTet started empty.

    Parameters
    ----------
    dmtet : DMTet
    occupied : (V,) bool tensor
        Must contain both occupied and free vertices.
    iterations : int
    lr : float
        Adam learning rate.

    Returns
    -------
    list of float
        The loss of each iteration.
    """
    target = occupancy_sdf(occupied, dmtet.config.grid_resolution, dmtet.config.bound)
    weights = torch.where(occupied, 0.5 / occupied.sum(), 0.5 / (~occupied).sum())
    return _fit_sdf(dmtet, target, iterations, lr, weights)


def sphere_init(dmtet: DMTet, radius: float = 0.5, iterations: int = 300, lr: float = 1e-2) -> list[float]:
    """Initialise ``S`` to the sphere SDF ``‖v‖ − radius`` (the shape prior Magic3D / threestudio start DMTet from).

    The start of the "without 3D-mask initialisation" ablation (Fig. 5.7). Adam, MSE over
    the grid vertices to the SDF clipped at ±3 cells, as the mask initialisation; ``D`` is
    left as it is. Returns the loss of each iteration.
    """
    if not (isinstance(radius, (int, float)) and 0 < radius < dmtet.config.bound):
        raise ValueError(f"radius must lie in (0, bound = {dmtet.config.bound}), got {radius!r}")
    clip = _CLIP_CELLS * dmtet.cell_size
    target = (dmtet.grid_vertices.norm(dim=1) - radius).clamp(-clip, clip)
    return _fit_sdf(dmtet, target, iterations, lr)


def mesh_to_trimesh(verts, faces, colors=None) -> trimesh.Trimesh:
    """A :class:`trimesh.Trimesh` of ``verts`` (M, 3) and ``faces`` (F, 3) (tensors or arrays), vertices kept as they are.

    ``colors`` (M, 3) or (M, 4) in ``[0, 1]`` (e.g. :meth:`DMTet.albedo` at the vertices)
    become RGBA uint8 vertex colours.
    """
    verts = torch.as_tensor(verts).detach().cpu().double().numpy()
    faces = torch.as_tensor(faces).detach().cpu().long().numpy()
    if verts.ndim != 2 or verts.shape[1] != 3:
        raise ValueError(f"verts must have shape (M, 3), got {verts.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must have shape (F, 3), got {faces.shape}")
    if colors is None:
        return trimesh.Trimesh(verts, faces, process=False)
    colors = torch.as_tensor(colors).detach().cpu().double().numpy()
    if colors.shape not in ((len(verts), 3), (len(verts), 4)):
        raise ValueError(f"colors must have shape ({len(verts)}, 3) or ({len(verts)}, 4), got {colors.shape}")
    rgba = np.round(colors.clip(0.0, 1.0) * 255).astype(np.uint8)
    if rgba.shape[1] == 3:
        rgba = np.concatenate([rgba, np.full((len(rgba), 1), 255, np.uint8)], axis=1)
    return trimesh.Trimesh(verts, faces, vertex_colors=rgba, process=False)
