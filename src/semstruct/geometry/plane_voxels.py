"""Voxel ground truth of a fragment as PlanarRecon builds it (Chapter 2, §2.3.1).

* :func:`frustum_volume` bounds the voxel grid by the union of the views' frustums cut at
  ``max_depth`` (PlanarRecon's ``compute_global_volume``, 3 m, 4 cm voxels).
* :func:`voxel_plane_labels` gives each voxel the plane whose nearest sample point is
  closest, or −1 beyond the cut-off (0.36 m in ``save_label_full``).
* :func:`fuse_tsdf` integrates depth maps into a truncated signed distance volume
  (projective TSDF with running-average weights, as NeuralRecon's GT fusion), from which
  :func:`occupancy` takes the voxels near the surface.

Grid convention: voxel ``(i, j, k)`` has its centre at ``origin + voxel_size · (i, j, k)``
(PlanarRecon's ``coords · voxel_size + origin``); arrays are indexed ``[i, j, k]``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from semstruct.types.fragments import voxel_centers

__all__ = ["frustum_volume", "voxel_plane_labels", "fuse_tsdf", "occupancy", "voxel_down_sample"]


def frustum_volume(
    K: np.ndarray, poses: np.ndarray, width: int, height: int, *, voxel_size: float, max_depth: float = 3.0
) -> tuple[np.ndarray, np.ndarray]:
    """Grid ``(origin (3,), dims (3,) int64)`` covering every view frustum up to ``max_depth``.

    Each camera contributes its centre and the four image corners back-projected to
    ``max_depth`` (OpenCV camera frame, camera-to-world ``poses (N, 4, 4)``); the grid is
    the axis-aligned box of those points, its size rounded to whole voxels.
    """
    if voxel_size <= 0 or max_depth <= 0:
        raise ValueError(f"voxel_size and max_depth must be positive, got {voxel_size}, {max_depth}")
    poses = np.asarray(poses, np.float64).reshape(-1, 4, 4)
    corners = np.array([[0, 0], [width, 0], [0, height], [width, height]], np.float64)
    rays = np.c_[(corners - K[:2, 2]) / np.diag(K)[:2], np.ones(4)] * max_depth
    local = np.vstack([np.zeros(3), rays])  # (5, 3) camera frame
    world = np.einsum("nij,pj->npi", poses[:, :3, :3], local) + poses[:, None, :3, 3]
    lo, hi = world.reshape(-1, 3).min(0), world.reshape(-1, 3).max(0)
    dims = np.round((hi - lo) / voxel_size).astype(np.int64)
    return lo, np.maximum(dims, 1)


def voxel_plane_labels(
    centers: np.ndarray, plane_points: Sequence[np.ndarray], *, cutoff: float = 0.36
) -> np.ndarray:
    """Plane index ``(M,) int64`` of each voxel centre ``(M, 3)``, −1 when no plane is near.

    A voxel takes the plane owning its nearest sample point among ``plane_points`` (one
    ``(N_k, 3)`` array per plane); when that point is farther than ``cutoff`` metres the
    voxel is non-planar. This is PlanarRecon's chamfer nearest-point assignment.
    """
    sets = [np.asarray(p, np.float64).reshape(-1, 3) for p in plane_points]
    if not sets or sum(len(p) for p in sets) == 0:
        return np.full(len(centers), -1, np.int64)
    owner = np.concatenate([np.full(len(p), k, np.int64) for k, p in enumerate(sets)])
    dist, nearest = cKDTree(np.concatenate(sets)).query(np.asarray(centers, np.float64))
    return np.where(dist <= cutoff, owner[nearest], -1)


def fuse_tsdf(
    depths: Sequence[np.ndarray],
    K: np.ndarray,
    poses: np.ndarray,
    origin: np.ndarray,
    dims: Sequence[int],
    voxel_size: float,
    *,
    trunc_voxels: float = 3.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Projective TSDF fusion of z-depth maps into the grid.

    For every voxel seen by a view with a valid depth ``D`` at its pixel, the signed
    distance along the ray ``sdf = D − z_cam`` is truncated at ``τ = trunc_voxels ·
    voxel_size`` and scaled to ``[−1, 1]``; voxels more than ``τ`` behind the surface are
    not updated. Views are averaged with unit weights.

    Returns ``(tsdf (X, Y, Z) float32, weight (X, Y, Z) float32)``; unobserved voxels have
    tsdf 1 and weight 0.
    """
    dims = tuple(int(n) for n in dims)
    centers = voxel_centers(origin, dims, voxel_size)
    trunc = trunc_voxels * voxel_size
    tsdf = np.ones(len(centers), np.float64)
    weight = np.zeros(len(centers), np.float64)
    poses = np.asarray(poses, np.float64).reshape(-1, 4, 4)
    if len(depths) != len(poses):
        raise ValueError(f"{len(depths)} depth maps but {len(poses)} poses")
    for depth, pose in zip(depths, poses):
        depth = np.asarray(depth, np.float64)
        h, w = depth.shape
        cam = (centers - pose[:3, 3]) @ pose[:3, :3]  # world → camera: R^T (x − t)
        z = cam[:, 2]
        front = z > 1e-6
        u = np.full(len(z), -1, np.int64)
        v = np.full(len(z), -1, np.int64)
        u[front] = np.round(K[0, 0] * cam[front, 0] / z[front] + K[0, 2]).astype(np.int64)
        v[front] = np.round(K[1, 1] * cam[front, 1] / z[front] + K[1, 2]).astype(np.int64)
        inside = front & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        d = np.zeros(len(z))
        d[inside] = depth[v[inside], u[inside]]
        sdf = d - z
        update = inside & (d > 0) & (sdf >= -trunc)
        value = np.minimum(1.0, sdf[update] / trunc)
        tsdf[update] = (tsdf[update] * weight[update] + value) / (weight[update] + 1)
        weight[update] += 1
    return tsdf.reshape(dims).astype(np.float32), weight.reshape(dims).astype(np.float32)


def occupancy(tsdf: np.ndarray, weight: np.ndarray, *, band: float = 1.0) -> np.ndarray:
    """Occupancy targets ``(X, Y, Z) bool``: observed voxels with ``|tsdf| < band`` (inside the truncation band)."""
    return (np.abs(tsdf) < band) & (weight > 0)


def voxel_down_sample(points: np.ndarray, voxel_size: float) -> np.ndarray:
    """Replace the points of every occupied voxel by their mean, as Open3D's
    ``PointCloud.voxel_down_sample``.

    Parameters
    ----------
    points : (N, 3) float array
    voxel_size : float
        Edge length of the cubic voxels, > 0.

    Returns
    -------
    (M, 3) float64 array, M ≤ N, one point per occupied voxel, ordered by voxel index
    (Open3D's order is that of a hash map; the metrics do not depend on order).

    Notes
    -----
    Open3D anchors the grid at ``points.min(0) - voxel_size / 2``, not at the origin, so
    voxel ``k`` along an axis covers ``[min - s/2 + k s, min - s/2 + (k+1) s)``; the same
    anchor is used here so that the same cloud gives the same down-sampled points.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if voxel_size <= 0:
        raise ValueError(f"voxel_size must be > 0, got {voxel_size}")
    if len(points) == 0:
        return points
    origin = points.min(axis=0) - 0.5 * voxel_size
    cells = np.floor((points - origin) / voxel_size).astype(np.int64)
    dims = cells.max(axis=0) + 1
    if np.prod(dims.astype(np.float64)) < 2**62:
        # One int64 key per cell: a 1-D unique is several times faster than unique(axis=0).
        keys = np.ravel_multi_index(cells.T, dims)
        _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
    else:
        _, inverse, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums = np.stack([np.bincount(inverse, weights=points[:, k], minlength=len(counts)) for k in range(3)], axis=1)
    return sums / counts[:, None]
