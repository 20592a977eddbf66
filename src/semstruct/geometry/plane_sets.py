"""Plane instances as the Chapter 2 methods produce them: per fragment and per scene.

Both hold planes ``n · x − d = 0`` (rows ``(nx, ny, nz, d)``, unit normals) and labelled
points: ``labels[i] = k`` puts point ``i`` on plane ``planes[k − 1]`` (0 = no plane).
For a fragment the points are the centres of the voxels each plane's mask holds; for a
scene they are what the tracker kept, projected onto their planes for evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PlaneSet", "project_points", "in_plane_axes", "dense_plane_points", "patch_mesh"]


@dataclass(frozen=True, eq=False)
class PlaneSet:
    """K planes and M labelled points.

    Attributes:
        planes: (K, 4) float64.
        points: (M, 3) float64 world points.
        labels: (M,) int64 in 0..K.
        embeddings: (K, E) float32 per-plane features for tracking, or None.
        voxel_size: edge of the voxels the points stand for (metres).
    """

    planes: np.ndarray
    points: np.ndarray
    labels: np.ndarray
    voxel_size: float
    embeddings: np.ndarray | None = None

    def __post_init__(self) -> None:
        k = len(self.planes)
        if np.shape(self.planes) != (k, 4) or np.shape(self.points) != (len(self.labels), 3):
            raise ValueError(f"PlaneSet needs planes (K, 4), points (M, 3), labels (M,); got {np.shape(self.planes)}, {np.shape(self.points)}, {np.shape(self.labels)}")
        if len(self.labels) and (self.labels.min() < 0 or self.labels.max() > k):
            raise ValueError(f"PlaneSet labels must lie in 0..{k}, got {self.labels.min()}..{self.labels.max()}")
        if self.embeddings is not None and len(self.embeddings) != k:
            raise ValueError(f"PlaneSet has {k} planes but {len(self.embeddings)} embeddings")

    @classmethod
    def empty(cls, voxel_size: float, embedding_dim: int | None = None) -> "PlaneSet":
        emb = None if embedding_dim is None else np.zeros((0, embedding_dim), np.float32)
        return cls(np.zeros((0, 4)), np.zeros((0, 3)), np.zeros(0, np.int64), voxel_size, emb)

    def projected(self) -> tuple[np.ndarray, np.ndarray]:
        """The labelled points moved onto their planes ``(M', 3)`` and their labels ``(M',)``."""
        keep = self.labels > 0
        return project_points(self.points[keep], self.planes[self.labels[keep] - 1]), self.labels[keep]


def project_points(points: np.ndarray, planes: np.ndarray) -> np.ndarray:
    """Each point ``(M, 3)`` moved onto its own plane ``(M, 4)`` along the normal."""
    return points - (np.sum(points * planes[:, :3], axis=1) - planes[:, 3])[:, None] * planes[:, :3]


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
