"""Pinhole camera helpers: back-projection of depth maps and normals from depth (OpenCV frame, pixel centres at integers)."""

from __future__ import annotations

import numpy as np


def backproject(depth: np.ndarray, K: np.ndarray, cam_to_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points of every valid pixel (Eq. 7.2 for one frame: p = T_j · p').

    Parameters
    ----------
    depth : np.ndarray
        (H, W) z-depth in metres, 0 = invalid.
    K : np.ndarray
        (3, 3) pinhole intrinsics.
    cam_to_world : np.ndarray
        (4, 4) camera-to-world pose, OpenCV camera frame.

    Returns
    -------
    tuple[np.ndarray, np.ndarray]
        ``(points (P, 3), pixel_index (P,))`` with ``pixel_index`` the flat index of each pixel.
    """
    h, w = depth.shape
    index = np.flatnonzero(depth.ravel() > 0)
    v, u = np.divmod(index, w)
    z = depth.ravel()[index]
    # OpenCV/ScanNet pixel convention: pixel (u, v) is centred at integer coordinates
    camera = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=1)
    return camera @ cam_to_world[:3, :3].T + cam_to_world[:3, 3], index


def normals_from_depth(depth: np.ndarray, K: np.ndarray, cam_to_world: np.ndarray) -> np.ndarray:
    """(H, W, 3) unit world-frame normals from depth by cross products of pixel-neighbour differences.

    Normals face the camera; pixels without valid neighbours get (0, 0, 0).
    """
    h, w = depth.shape
    v, u = np.mgrid[0:h, 0:w]
    z = depth
    camera = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=-1)
    valid = depth > 0
    du = np.zeros_like(camera)
    dv = np.zeros_like(camera)
    du[:, 1:-1] = camera[:, 2:] - camera[:, :-2]
    dv[1:-1] = camera[2:] - camera[:-2]
    ok = np.zeros_like(valid)
    ok[1:-1, 1:-1] = valid[1:-1, 2:] & valid[1:-1, :-2] & valid[2:, 1:-1] & valid[:-2, 1:-1] & valid[1:-1, 1:-1]
    n = np.cross(dv, du)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    n = np.where((np.sum(n * camera, axis=-1) > 0)[..., None], -n, n)
    n = np.where(ok[..., None], n, 0.0)
    return n @ cam_to_world[:3, :3].T
