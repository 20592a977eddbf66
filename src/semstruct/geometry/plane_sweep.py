"""Fronto-parallel plane-sweep stereo: the per-view depth stand-in for ESTDepth (Table 2.1).

Table 2.1's "ESTDepth + PEAC" row estimates a depth map per keyframe from its neighbouring
keyframes (ESTDepth, Long et al., CVPR 2021: a learned multi-view cost volume with
epipolar-spatio-temporal aggregation) and extracts planes from each map with PEAC. No
ESTDepth weights exist here, so the depth comes from classical plane-sweep stereo
(Collins 1996; Gallup et al. 2007), the cost volume ESTDepth learns to regularise:

* hypotheses: ``n_depths`` fronto-parallel planes ``z = z_j`` of the reference camera,
  uniform in inverse depth over ``depth_range``;
* warping: each reference pixel is back-projected to ``z_j``, moved into each neighbour
  keyframe (poses are camera-to-world, OpenCV) and its grey value sampled bilinearly —
  the plane-induced homography ``K (R − t nᵀ / z_j) K⁻¹`` evaluated point-wise;
* cost: ``1 − ZNCC`` over a ``window × window`` box, the mean of the best half of the
  neighbours per pixel (a simple occlusion rule);
* winner-takes-all with a parabola through the three costs around the minimum (in
  inverse-depth steps), and pixels set to 0 where the match is ambiguous: best ZNCC below
  ``zncc_min``, a flat cost curve (``confidence < confidence_min``), a minimum at either
  end of the range, or a reference window without texture.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch

__all__ = ["bilinear_sample", "plane_sweep_depth", "select_neighbours"]

_CV_MAX_CHANNELS = 128  # OpenCV's Python binding passes at most this many channels of one array


def select_neighbours(ref_index: int, n_views: int, count: int) -> np.ndarray:
    """The ``count`` keyframes closest to ``ref_index`` in walk order (earlier first on ties)."""
    others = np.array([i for i in range(n_views) if i != ref_index], np.int64)
    order = np.lexsort((others, np.abs(others - ref_index)))
    return np.sort(others[order[: max(0, min(count, len(others)))]])


def bilinear_sample(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``image`` (H, W) float32 sampled bilinearly at pixel coordinates ``u`` (column) and ``v`` (row) of any one shape.

    Coordinates outside the image are clamped to its border, as ``scipy.ndimage.map_coordinates``
    with ``order=1, mode="nearest"`` does (``torch``'s ``grid_sample`` with corner-aligned
    coordinates and border padding); ``H, W >= 2``.
    """
    h, w = image.shape
    grid = np.stack([u * np.float32(2 / (w - 1)) - 1, v * np.float32(2 / (h - 1)) - 1], -1).astype(np.float32)
    sampled = torch.nn.functional.grid_sample(
        torch.from_numpy(np.ascontiguousarray(image, np.float32))[None, None],
        torch.from_numpy(grid).reshape(1, 1, -1, 2),
        mode="bilinear",
        padding_mode="border",
        align_corners=True,
    )
    return sampled.numpy().reshape(np.shape(u))


def _box(x: np.ndarray, window: int) -> np.ndarray:
    """Mean over a ``window × window`` box of each channel of ``x`` (H, W, C) float32, the border replicated."""
    chunks = [
        cv2.blur(np.ascontiguousarray(x[..., c : c + _CV_MAX_CHANNELS]), (window, window), borderType=cv2.BORDER_REPLICATE)
        for c in range(0, x.shape[-1], _CV_MAX_CHANNELS)
    ]
    return np.concatenate([c.reshape(*x.shape[:2], -1) for c in chunks], axis=-1)


def plane_sweep_depth(
    ref_index: int,
    colors: np.ndarray,
    K: np.ndarray,
    poses: np.ndarray,
    *,
    depth_range: tuple[float, float] = (0.3, 4.0),
    n_depths: int = 48,
    neighbours: int = 4,
    window: int = 5,
    zncc_min: float = 0.5,
    confidence_min: float = 0.1,
    texture_min: float = 2.0 / 255.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Depth ``(H, W) float32`` of keyframe ``ref_index`` by plane-sweep stereo, and its confidence.

    Parameters
    ----------
    ref_index : reference keyframe in ``colors``.
    colors : (V, H, W, 3) uint8 (or (V, H, W) grey) keyframes.
    K : (3, 3) intrinsics shared by the keyframes.
    poses : (V, 4, 4) camera-to-world, OpenCV axes.
    depth_range : (near, far) metres of the sweep.
    n_depths : number of fronto-parallel planes, uniform in inverse depth.
    neighbours : matched keyframes, the closest in walk order (:func:`select_neighbours`).
    window : side of the ZNCC box in pixels (odd).
    zncc_min : minimum ZNCC of the winner.
    confidence_min : minimum of ``(median cost − best cost) / 2`` along the sweep.
    texture_min : minimum grey standard deviation (0..1) of the reference window.

    Returns
    -------
    depth : (H, W) float32 z-depth, 0 where invalid.
    confidence : (H, W) float32 in [0, 1], 0 where invalid.
    """
    imgs = np.asarray(colors)
    if imgs.ndim == 4:
        imgs = imgs.mean(-1)
    imgs = (imgs / (255.0 if np.asarray(colors).dtype == np.uint8 else 1.0)).astype(np.float32)
    v_count, h, w = imgs.shape
    poses = np.asarray(poses, np.float64).reshape(-1, 4, 4)
    if len(poses) != v_count:
        raise ValueError(f"{v_count} images but {len(poses)} poses")
    if not 0 <= ref_index < v_count:
        raise ValueError(f"ref_index {ref_index} outside 0..{v_count - 1}")
    near, far = map(float, depth_range)
    if not 0 < near < far:
        raise ValueError(f"depth_range must be 0 < near < far, got {depth_range}")
    if n_depths < 3 or window < 1 or window % 2 == 0:
        raise ValueError(f"need n_depths >= 3 and an odd window, got {n_depths}, {window}")
    nbrs = select_neighbours(ref_index, v_count, neighbours)
    if len(nbrs) == 0:
        raise ValueError("plane_sweep_depth needs at least one neighbouring keyframe")

    inv = np.linspace(1.0 / far, 1.0 / near, n_depths)  # index j ↔ depth 1 / inv[j]
    depths = (1.0 / inv).astype(np.float32)
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float32)
    rays = np.stack([(uu - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1], np.ones_like(uu)], -1).reshape(-1, 3).astype(np.float32)
    ref = imgs[ref_index][..., None]  # (H, W, 1); the sweep's arrays are (H, W, D), one channel per hypothesis
    mu_r = _box(ref, window)
    var_r = np.maximum(_box(ref**2, window) - mu_r**2, 0.0)

    costs = []
    for n in nbrs:
        rel = np.linalg.inv(poses[n]) @ poses[ref_index]  # reference camera → neighbour camera
        # K X_n(z) = z · K R ray + K t for every pixel (rows) and hypothesis (columns): the homography of plane z.
        a = (rays @ (K @ rel[:3, :3]).T.astype(np.float32)).T[:, :, None]  # (3, P, 1)
        b = (K @ rel[:3, 3]).astype(np.float32)
        z = a[2] * depths + b[2]  # (P, D)
        ok = z > 1e-6
        zs = np.where(ok, z, np.float32(1.0))
        u = (a[0] * depths + b[0]) / zs
        v = (a[1] * depths + b[1]) / zs
        ok &= (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
        ok = ok.reshape(h, w, n_depths)
        warped = np.where(ok, bilinear_sample(imgs[n], u, v).reshape(h, w, n_depths), np.float32(0.0))
        mu_w = _box(warped, window)
        var_w = np.maximum(_box(warped**2, window) - mu_w**2, 0.0)
        cov = _box(warped * ref, window) - mu_w * mu_r
        zncc = cov / np.sqrt(var_w * var_r + 1e-12)
        cost = 1.0 - np.clip(zncc, -1.0, 1.0)
        covered = _box(ok.astype(np.float32), window) > 0.999
        costs.append(np.where(covered, cost, np.float32(np.inf)))
    # The mean of the best half of the neighbours that cover a pixel (2.0 where none does).
    keep = max(1, (len(nbrs) + 1) // 2)
    best_half = torch.topk(torch.from_numpy(np.stack(costs)), keep, dim=0, largest=False).values.numpy()  # +inf (uncovered) last
    covering = np.isfinite(best_half)
    count = covering.sum(0, dtype=np.float32)
    cost = np.where(count > 0, np.where(covering, best_half, 0.0).sum(0) / np.maximum(count, 1), np.float32(2.0))  # (H, W, D)

    best = np.argmin(cost, axis=-1)
    c0 = np.take_along_axis(cost, best[..., None], -1)[..., 0]
    inner = np.clip(best, 1, n_depths - 2)
    cm, cc, cp = (np.take_along_axis(cost, (inner + k)[..., None], -1)[..., 0].astype(np.float64) for k in (-1, 0, 1))
    curv = cm - 2 * cc + cp
    shift = np.where(curv > 1e-9, 0.5 * (cm - cp) / np.where(curv > 1e-9, curv, 1.0), 0.0)
    frac = inner + np.clip(shift, -0.5, 0.5)
    inv_best = np.interp(frac, np.arange(n_depths), inv)
    depth = 1.0 / inv_best

    confidence = np.clip((np.median(cost, axis=-1) - c0) / 2.0, 0.0, 1.0)
    valid = (
        (best > 0)
        & (best < n_depths - 1)
        & (1.0 - c0 >= zncc_min)
        & (confidence >= confidence_min)
        & (np.sqrt(var_r[..., 0]) >= texture_min)
    )
    return np.where(valid, depth, 0.0).astype(np.float32), np.where(valid, confidence, 0.0).astype(np.float32)
