"""Plane instances with labelled points, as the Chapter 2 methods produce them per fragment and per scene."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class PlaneSet:
    """K planes and M labelled points.

    Attributes
    ----------
    planes : np.ndarray
        (K, 4) float64.
    points : np.ndarray
        (M, 3) float64 world points.
    labels : np.ndarray
        (M,) int64 in 0..K.
    embeddings : np.ndarray or None
        (K, E) float32 per-plane features for tracking, or None.
    voxel_size : float
        edge of the voxels the points stand for (metres).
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
