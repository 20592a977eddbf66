"""EA3D §5.3.3: editing the decomposed object — transformations, content edits, replacements.

After §5.3.2 every part is its own DMTet mesh, so editing is mesh work:

* **Geometric transformation of one part**, Eq. (5.17):
  ``I_new = Z((Y_m, MVP · G), (Y_r, MVP))`` — the part's mesh is drawn with its model
  matrix multiplied by ``G`` and the rest with the original one, and a z-buffer resolves
  who is in front (:func:`composite_render`, which rasterises all parts as one mesh).
* **Content editing by SDS**: the part's DMTet is fine-tuned with score distillation from a
  Chapter 4 diffusion model for a new prompt (:func:`edit_part_with_sds`); the part is
  rendered alone, from orbit cameras around its own centre at a distance scaled to its
  size, so the prior sees it the way it saw whole objects in training.
* **Replacement**: another object's DMTet is placed "at the original part's centre and
  scale", both read from the part's occupancy network (:func:`part_frame`,
  :func:`replacement_transform`).
* Several parts and sequential edits are lists of :class:`PartMesh` and transforms.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import torch
import trimesh

from semstruct.methods.ea3d.distill import grid_occupancy
from semstruct.methods.orientdream.text_to_3d import CameraBatch, CameraRanges, Guidance, SDSSettings, optimize_sds
from semstruct.nn.dmtet import DMTet
from semstruct.render.soft_raster import DEFAULT_SIGMA, RasterOutput, combine_meshes, rasterize

__all__ = [
    "PartMesh",
    "composite_render",
    "composite_trimesh",
    "edit_part_with_sds",
    "part_frame",
    "part_mesh",
    "replacement_transform",
    "rotation_about",
    "similarity",
    "transform_points",
]


class PartMesh(NamedTuple):
    """A part's mesh with per-vertex colours (detached float32 tensors)."""

    verts: torch.Tensor
    """(V, 3) world positions."""
    faces: torch.Tensor
    """(F, 3) long."""
    colors: torch.Tensor
    """(V, 3) RGB in [0, 1]."""


@torch.no_grad()
def part_mesh(dmtet: DMTet) -> PartMesh:
    """The DMTet's current mesh and albedo at its vertices."""
    verts, faces = dmtet.mesh()
    return PartMesh(verts, faces, dmtet.albedo(verts) if len(verts) else torch.zeros(0, 3))


def similarity(scale: float = 1.0, rotation=None, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    """``G = [s R | t]`` (4, 4): scale, then rotate by ``rotation`` (3, 3; identity if None), then translate."""
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be a positive number, got {scale!r}")
    R = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
    if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError("rotation must be a (3, 3) proper rotation matrix")
    G = np.eye(4)
    G[:3, :3], G[:3, 3] = scale * R, np.asarray(translation, dtype=np.float64)
    return G


def rotation_about(axis, degrees: float, centre) -> np.ndarray:
    """``G`` (4, 4) rotating by ``degrees`` about ``axis`` (3,) through the point ``centre`` (3,)."""
    return trimesh.transformations.rotation_matrix(np.radians(degrees), np.asarray(axis, float), np.asarray(centre, float))


def transform_points(points: torch.Tensor, G) -> torch.Tensor:
    """``G · [p; 1]`` for points ``(N, 3)``, ``G`` (4, 4) (the model matrix of Eq. 5.17)."""
    G = torch.as_tensor(np.asarray(G), dtype=points.dtype)
    if G.shape != (4, 4):
        raise ValueError(f"G must have shape (4, 4), got {tuple(G.shape)}")
    return points @ G[:3, :3].T + G[:3, 3]


def composite_render(
    parts: Sequence[PartMesh], transforms: Sequence | None, poses, K, width: int, height: int, *, background=1.0, sigma: float = DEFAULT_SIGMA
) -> RasterOutput:
    """Eq. (5.17): every part drawn with its own model matrix ``G_k`` (None = identity) under the shared cameras, z-buffered together.

    ``poses`` (B, 4, 4) camera-to-world; the parts are rasterised as one combined mesh
    (:func:`~semstruct.render.soft_raster.combine_meshes`), so a moved part occludes what
    is behind it and is occluded by what is in front.
    """
    transforms = [None] * len(parts) if transforms is None else list(transforms)
    if len(transforms) != len(parts):
        raise ValueError(f"need one transform per part ({len(parts)}), got {len(transforms)}")
    moved = [
        (p.verts if G is None else transform_points(p.verts, G), p.faces, p.colors)
        for p, G in zip(parts, transforms)
        if len(p.faces)
    ]
    if not moved:
        moved = [(torch.zeros(0, 3), torch.zeros(0, 3, dtype=torch.long), torch.zeros(0, 3))]
    verts, faces, colors = combine_meshes(moved)
    poses = torch.as_tensor(np.asarray(poses), dtype=torch.float32)
    return rasterize(verts, faces, colors, poses, K, width, height, sigma=sigma, background=background)


def composite_trimesh(parts: Sequence[PartMesh], transforms: Sequence | None = None) -> trimesh.Trimesh:
    """The edited object as one coloured mesh (for PLY/OBJ export), parts moved by ``transforms``."""
    transforms = [None] * len(parts) if transforms is None else list(transforms)
    meshes = []
    for p, G in zip(parts, transforms):
        if not len(p.faces):
            continue
        verts = p.verts if G is None else transform_points(p.verts, G)
        colors = np.concatenate([np.round(p.colors.numpy().clip(0, 1) * 255), np.full((len(verts), 1), 255)], axis=1).astype(np.uint8)
        meshes.append(trimesh.Trimesh(verts.numpy(), p.faces.numpy(), vertex_colors=colors, process=False))
    return trimesh.util.concatenate(meshes) if meshes else trimesh.Trimesh()


@torch.no_grad()
def part_frame(network, dmtet: DMTet, threshold: float = 0.5) -> tuple[np.ndarray, float]:
    """Centre (3,) and scale (half the largest extent) of the grid vertices a part's occupancy network claims (``O > threshold``)."""
    occupied = grid_occupancy(network, dmtet, threshold)
    if not occupied.any():
        raise ValueError(f"the occupancy network claims no grid vertex above threshold {threshold}")
    points = dmtet.grid_vertices[occupied].numpy()
    lo, hi = points.min(axis=0), points.max(axis=0)
    return (lo + hi) / 2.0, float(max((hi - lo).max() / 2.0, dmtet.cell_size))


def replacement_transform(source_centre, source_scale: float, target_centre, target_scale: float) -> np.ndarray:
    """``G`` (4, 4) that maps an object with frame (centre, scale) ``source`` onto the frame ``target``: the replacement of §5.3.3."""
    if not (source_scale > 0 and target_scale > 0):
        raise ValueError(f"scales must be positive, got {source_scale!r} and {target_scale!r}")
    s = target_scale / source_scale
    return similarity(s, None, np.asarray(target_centre, float) - s * np.asarray(source_centre, float))


def edit_part_with_sds(
    dmtet: DMTet,
    guidance: Guidance,
    settings: SDSSettings,
    centre,
    scale: float,
    *,
    ranges: CameraRanges = CameraRanges(),
    progress: bool = True,
):
    """Content editing (§5.3.3): fine-tune ``dmtet`` in place with SDS (:func:`~semstruct.methods.orientdream.text_to_3d.optimize_sds`) under ``guidance``.

    The part is rasterised alone over the settings' background, by cameras drawn from
    ``ranges`` (orbit cameras around the origin, as the prior's training views) moved to
    look at ``centre`` from ``scale`` times their distance: the prior sees the part filling
    the view like the whole objects it was trained on. Returns the SDS history.
    """
    centre_t = torch.as_tensor(np.asarray(centre, dtype=np.float32))

    def render(cams: CameraBatch) -> torch.Tensor:
        poses = cams.poses.clone()
        poses[:, :3, 3] = centre_t + scale * poses[:, :3, 3]
        verts, faces = dmtet.mesh()
        out = rasterize(verts, faces, dmtet.albedo(verts), poses, cams.K, settings.width, settings.height, background=settings.background)
        return out.image

    return optimize_sds(dmtet, guidance, ranges, settings, progress=progress, render=render)
