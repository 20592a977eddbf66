"""Plane instances as the Chapter 2 methods produce them: per fragment and per scene.

Both hold planes ``n · x − d = 0`` (rows ``(nx, ny, nz, d)``, unit normals) and labelled
points: ``labels[i] = k`` puts point ``i`` on plane ``planes[k − 1]`` (0 = no plane).
For a fragment the points are the centres of the voxels each plane's mask holds; for a
scene they are what the tracker kept, projected onto their planes for evaluation.
"""

from __future__ import annotations

import numpy as np

from semstruct.types.plane_set import PlaneSet

__all__ = ["in_plane_axes", "dense_plane_points", "patch_mesh"]


def in_plane_axes(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit axes ``u, v`` (each (M, 3)) completing each unit normal (M, 3) to a right-handed frame."""
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(normals, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(normals, u)


def _patches(plane_set: PlaneSet) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    centres, labels = plane_set.projected()
    normals = plane_set.planes[labels - 1, :3] if len(labels) else np.zeros((0, 3))
    u, v = in_plane_axes(normals) if len(labels) else (np.zeros((0, 3)), np.zeros((0, 3)))
    return centres, u, v, labels


def dense_plane_points(plane_set: PlaneSet, per_side: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Samples of the planar surface: each labelled voxel as a square of one voxel edge on its plane.

    §2.4.2 "densely sample points on the predicted planes": every voxel's footprint on its
    plane is sampled on a ``per_side × per_side`` grid. Returns ``(points (M·per_side², 3),
    labels (M·per_side²,))``.
    """
    centres, u, v, labels = _patches(plane_set)
    steps = (np.arange(per_side) + 0.5) / per_side - 0.5
    a, b = [g.reshape(-1) * plane_set.voxel_size for g in np.meshgrid(steps, steps, indexing="ij")]
    points = centres[:, None] + a[None, :, None] * u[:, None] + b[None, :, None] * v[:, None]
    return points.reshape(-1, 3), np.repeat(labels, per_side * per_side)


def patch_mesh(plane_set: PlaneSet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The planes as meshes of voxel-sized squares: ``(vertices (4M, 3), triangles (2M, 3), triangle_labels (2M,))``."""
    centres, u, v, labels = _patches(plane_set)
    h = plane_set.voxel_size / 2
    corners = np.stack([centres - h * u - h * v, centres + h * u - h * v, centres + h * u + h * v, centres - h * u + h * v], axis=1)
    base = 4 * np.arange(len(centres))[:, None]
    triangles = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    return corners.reshape(-1, 3), triangles, np.concatenate([labels, labels])
