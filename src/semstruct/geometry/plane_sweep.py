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

import warnings

import numpy as np
from scipy.ndimage import map_coordinates, uniform_filter

__all__ = ["plane_sweep_depth", "select_neighbours"]


def select_neighbours(ref_index: int, n_views: int, count: int) -> np.ndarray:
    """The ``count`` keyframes closest to ``ref_index`` in walk order (earlier first on ties)."""
    others = np.array([i for i in range(n_views) if i != ref_index], np.int64)
    order = np.lexsort((others, np.abs(others - ref_index)))
    return np.sort(others[order[: max(0, min(count, len(others)))]])


def _box(x: np.ndarray, window: int) -> np.ndarray:
    return uniform_filter(x, size=(1,) * (x.ndim - 2) + (window, window), mode="nearest")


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
    imgs = imgs.astype(np.float64) / (255.0 if np.asarray(colors).dtype == np.uint8 else 1.0)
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
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    rays = np.stack([(uu - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1], np.ones_like(uu)], -1).reshape(-1, 3)
    ref = imgs[ref_index]
    mu_r = _box(ref[None], window)[0]
    var_r = np.maximum(_box(ref[None] ** 2, window)[0] - mu_r**2, 0.0)

    costs = []
    for n in nbrs:
        rel = np.linalg.inv(poses[n]) @ poses[ref_index]  # reference camera → neighbour camera
        # X_n(z) = R (z · ray) + t for every hypothesis at once: (D, P, 3).
        cam = (1.0 / inv)[:, None, None] * (rays @ rel[:3, :3].T)[None] + rel[:3, 3]
        z = cam[..., 2]
        ok = z > 1e-6
        zs = np.where(ok, z, 1.0)
        u = K[0, 0] * cam[..., 0] / zs + K[0, 2]
        v = K[1, 1] * cam[..., 1] / zs + K[1, 2]
        ok &= (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
        warped = map_coordinates(imgs[n], [v.reshape(-1), u.reshape(-1)], order=1, mode="nearest").reshape(n_depths, h, w)
        ok = ok.reshape(n_depths, h, w)
        warped = np.where(ok, warped, 0.0)
        mu_w = _box(warped, window)
        var_w = np.maximum(_box(warped**2, window) - mu_w**2, 0.0)
        cov = _box(warped * ref[None], window) - mu_w * mu_r[None]
        zncc = cov / np.sqrt(var_w * var_r[None] + 1e-12)
        cost = 1.0 - np.clip(zncc, -1.0, 1.0)
        covered = _box(ok.astype(np.float64), window) > 0.999
        costs.append(np.where(covered, cost, np.nan))
    stack = np.sort(np.stack(costs), axis=0)  # NaN (uncovered) sorts last
    keep = max(1, (len(nbrs) + 1) // 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN pixels: no neighbour sees them
        cost = np.nanmean(stack[:keep], axis=0)  # (D, H, W)
    cost = np.where(np.isnan(cost), 2.0, cost)

    best = np.argmin(cost, axis=0)
    c0 = np.take_along_axis(cost, best[None], 0)[0]
    inner = np.clip(best, 1, n_depths - 2)
    cm = np.take_along_axis(cost, (inner - 1)[None], 0)[0]
    cc = np.take_along_axis(cost, inner[None], 0)[0]
    cp = np.take_along_axis(cost, (inner + 1)[None], 0)[0]
    curv = cm - 2 * cc + cp
    shift = np.where(curv > 1e-9, 0.5 * (cm - cp) / np.where(curv > 1e-9, curv, 1.0), 0.0)
    frac = inner + np.clip(shift, -0.5, 0.5)
    inv_best = np.interp(frac, np.arange(n_depths), inv)
    depth = 1.0 / inv_best

    confidence = np.clip((np.median(cost, axis=0) - c0) / 2.0, 0.0, 1.0)
    valid = (
        (best > 0)
        & (best < n_depths - 1)
        & (1.0 - c0 >= zncc_min)
        & (confidence >= confidence_min)
        & (np.sqrt(var_r) >= texture_min)
    )
    return np.where(valid, depth, 0.0).astype(np.float32), np.where(valid, confidence, 0.0).astype(np.float32)
