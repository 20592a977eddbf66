"""3D point and box prompts as per-view 2D prompts: their pinhole projections into posed cameras."""

from __future__ import annotations

import numpy as np

__all__ = ["project_point_prompt", "project_box_prompt"]


def _camera_points(points: np.ndarray, poses: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels ``(N, P, 2)`` and z-depths ``(N, P)`` of world points ``(P, 3)`` in ``N`` cameras."""
    world_to_cam = np.linalg.inv(poses)
    cam = np.einsum("nij,pj->npi", world_to_cam[:, :3, :3], points) + world_to_cam[:, None, :3, 3]
    z = cam[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.einsum("ij,npj->npi", K, cam)[..., :2] / z[..., None]
    return uv, z


def _check_cameras(poses, K) -> tuple[np.ndarray, np.ndarray]:
    poses, K = np.asarray(poses, dtype=np.float64), np.asarray(K, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"poses must have shape (N, 4, 4), got {poses.shape}")
    if K.shape != (3, 3):
        raise ValueError(f"K must have shape (3, 3), got {K.shape}")
    return poses, K


def project_point_prompt(point, poses, K) -> np.ndarray:
    """Per-view click ``(N, 2)`` of a 3D point prompt ``(3,)``: its pinhole projection ``K [R|t]⁻¹ p``; NaN behind a camera.

    ``poses`` are camera-to-world ``(N, 4, 4)`` in the OpenCV frame, ``K`` the ``(3, 3)``
    intrinsics. Occlusion is not tested: a click on a hidden point lands on whatever
    covers it, as a user's click would.
    """
    poses, K = _check_cameras(poses, K)
    point = np.asarray(point, dtype=np.float64)
    if point.shape != (3,):
        raise ValueError(f"point must have shape (3,), got {point.shape}")
    uv, z = _camera_points(point[None], poses, K)
    return np.where((z > 0)[..., None], uv, np.nan)[:, 0]


def project_box_prompt(box_min, box_max, poses, K) -> np.ndarray:
    """Per-view box ``(N, 4)`` of a 3D axis-aligned box prompt: the 2D bounding box of its 8 projected corners.

    NaN rows for cameras that have a corner behind them (the projection of such a box is
    not bounded). Conventions as :func:`project_point_prompt`.
    """
    poses, K = _check_cameras(poses, K)
    lo, hi = np.asarray(box_min, dtype=np.float64), np.asarray(box_max, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or (lo > hi).any():
        raise ValueError(f"box_min and box_max must be (3,) with box_min <= box_max, got {lo} and {hi}")
    corners = np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    uv, z = _camera_points(corners, poses, K)
    box = np.concatenate([uv.min(1), uv.max(1)], 1)
    return np.where((z > 0).all(1)[:, None], box, np.nan)
