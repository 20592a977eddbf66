"""Point clouds with vertex features (§7.1.1.1) and their aggregation over frames (Eq. (7.2))."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PointCloud:
    """An aggregated point cloud with its vertex features and ground truth.

    Attributes
    ----------
    points : np.ndarray
        (N, 3) world positions p_v, metres.
    normals : np.ndarray
        (N, 3) unit normals n_v (from the prior's depth).
    semantics : np.ndarray
        (N,) int semantic label s_v (0 = unknown).
    plane_ids : np.ndarray
        (N,) int GT plane instance (0 = non-planar); for evaluation and training only.
    frame : np.ndarray
        (N,) int index of the frame each point came from.
    pixel : np.ndarray
        (N,) int flat pixel index in its frame.
    """

    points: np.ndarray
    normals: np.ndarray
    semantics: np.ndarray
    plane_ids: np.ndarray
    frame: np.ndarray
    pixel: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, index: np.ndarray) -> PointCloud:
        return PointCloud(*(getattr(self, f)[index] for f in self.__dataclass_fields__))


def aggregate(frames: list[PointCloud], max_points: int | None, rng: np.random.Generator) -> PointCloud:
    """Eq. (7.2): the union of per-frame clouds already in the world frame, randomly thinned to ``max_points``."""
    merged = PointCloud(*(np.concatenate([getattr(f, name) for f in frames]) for name in PointCloud.__dataclass_fields__))
    if max_points is not None and len(merged) > max_points:
        merged = merged.subset(np.sort(rng.choice(len(merged), size=max_points, replace=False)))
    return merged
