"""PlanarRecon's per-fragment plane instance grouping: mean-shift over per-voxel plane votes.

PlanarRecon (Xie et al., CVPR 2022; the baseline UniPlane replaces, §2.1, §2.3.2) predicts
for every occupied voxel ``m`` of a fragment a plane normal ``n_m``, offset ``d_m`` and the
centre ``c_m`` of the plane instance it belongs to, then groups voxels into planes by
mean-shift. What the released code does (``neu-vi/PlanarRecon``,
``models/tracking_and_fusion.py`` and ``tools/bin_mean_shift.py``, derived from PlaneAE):

* features: the 6-vector ``(n_m, c_m)`` (normal, predicted plane centre); the offset is
  *not* a clustering feature. Every dimension is divided by its range over the fragment
  (``embedding / (max − min)``);
* ``Bin_Mean_Shift(bandwidth=0.3)`` stores ``bandwidth / 2 = 0.15``: a Gaussian kernel of
  that σ for shifting and a flat radius of 0.15 for density filtering and merging;
* 1000 voxels are sampled, seeds are a 5⁶ grid over the range of the samples, seeds with
  ≤ 3 (occupancy-weighted) samples within the radius are dropped, 10 shift iterations,
  seeds with ≤ 10 samples dropped, then seeds are merged greedily in order of density
  (every seed within the radius of a denser one joins it, the centre is the mean);
* every voxel goes to its nearest centre; it is unassigned when ``1/(dist + 0.01) < 7``,
  i.e. ``dist > 1/7 − 0.01 ≈ 0.133`` in normalised units;
* per cluster the plane is ``(normal of the mode, mean of the members' offsets)``; no
  least-squares refit (``plane_clusters[i, 3] = distance[seg == i].mean()``).

Deviations: seeds default to sklearn-style bin seeding (``bin_seeding``: one seed per
occupied cell of side ``bandwidth``, at least ``min_bin_freq`` samples) instead of the 5⁶
grid, which is equivalent in spirit and cheaper (``seeding="grid"`` gives the released
grid). Samples are drawn without replacement (all voxels when ``M ≤ n_samples``), so
small fragments are clustered deterministically. The mode's normal is renormalised before
it is paired with the mean offset (the released code keeps it unnormalised and divides
the offset by its norm downstream, which biases ``d`` when the mode's norm is below 1).
"""

from __future__ import annotations

import numpy as np

from semstruct.geometry.planes import canonical_plane, fit_plane_lstsq
from semstruct.types.plane_set import PlaneSet

__all__ = ["mean_shift", "mean_shift_planes", "PLANARRECON_BANDWIDTH"]

# Bin_Mean_Shift(bandwidth=0.3) halves it in its constructor.
PLANARRECON_BANDWIDTH = 0.15
# cluster(): a voxel is invalid when 1 / (dist + 0.01) < 7.
_PLANARRECON_ASSIGN_INV = 7.0
# Bound on the (seeds × samples) entries of one distance block (~32 MB as float64).
_BLOCK = 1 << 22


def _sq_dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    return np.maximum(d, 0.0)


def _density(seeds: np.ndarray, x: np.ndarray, w: np.ndarray, radius: float) -> np.ndarray:
    out = np.empty(len(seeds))
    step = max(1, _BLOCK // max(len(x), 1))
    for s in range(0, len(seeds), step):
        out[s : s + step] = (_sq_dist(seeds[s : s + step], x) < radius**2) @ w
    return out


def _grid_seeds(x: np.ndarray, bins: int) -> np.ndarray:
    lo, hi = x.min(0), x.max(0)
    margin = (hi - lo) / ((bins + 1) * 2)
    axes = [np.linspace(a + m, b - m, bins) for a, b, m in zip(lo, hi, margin)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, x.shape[1])


def _bin_seeds(x: np.ndarray, bin_size: float, min_bin_freq: int) -> np.ndarray:
    cells, counts = np.unique(np.round(x / bin_size).astype(np.int64), axis=0, return_counts=True)
    return cells[counts >= min_bin_freq] * bin_size


def mean_shift(
    x: np.ndarray,
    *,
    bandwidth: float = PLANARRECON_BANDWIDTH,
    weights: np.ndarray | None = None,
    kernel: str = "gaussian",
    seeding: str = "bins",
    grid_bins: int = 5,
    min_bin_freq: int = 1,
    n_iter: int = 10,
    min_count_init: float = 3.0,
    min_count_final: float = 10.0,
) -> np.ndarray:
    """Modes ``(C, F)`` of the points ``x (N, F)`` by seeded mean-shift (PlaneAE/PlanarRecon style).

    Seeds (``"bins"``: centres of the occupied ``bandwidth`` cells with at least
    ``min_bin_freq`` points, as sklearn's ``bin_seeding``; ``"grid"``: a ``grid_bins^F``
    lattice over the bounding box, as ``Bin_Mean_Shift.generate_seed``) with a weighted
    count ``≤ min_count_init`` within ``bandwidth`` are dropped; the rest are shifted
    ``n_iter`` times to the kernel-weighted mean of ``x`` (``"gaussian"``: σ = bandwidth,
    ``"flat"``: radius = bandwidth), filtered again with ``min_count_final``, and merged
    greedily from the densest (every seed within ``bandwidth`` of a kept one joins it;
    the mode is the group mean).
    """
    x = np.asarray(x, np.float64)
    if x.ndim != 2 or len(x) == 0:
        raise ValueError(f"mean_shift needs x of shape (N, F) with N > 0, got {x.shape}")
    if not bandwidth > 0:
        raise ValueError(f"bandwidth must be positive, got {bandwidth}")
    if kernel not in ("gaussian", "flat"):
        raise ValueError(f"kernel must be 'gaussian' or 'flat', got {kernel!r}")
    w = np.ones(len(x)) if weights is None else np.asarray(weights, np.float64).reshape(-1)
    if seeding == "bins":
        seeds = _bin_seeds(x, bandwidth, min_bin_freq)
    elif seeding == "grid":
        seeds = _grid_seeds(x, grid_bins)
    else:
        raise ValueError(f"seeding must be 'bins' or 'grid', got {seeding!r}")
    seeds = seeds[_density(seeds, x, w, bandwidth) > min_count_init]
    if len(seeds) == 0:
        return np.zeros((0, x.shape[1]))
    for _ in range(n_iter):
        d2 = _sq_dist(seeds, x)
        k = np.exp(-0.5 * d2 / bandwidth**2) if kernel == "gaussian" else (d2 < bandwidth**2).astype(float)
        k *= w[None, :]
        total = k.sum(1, keepdims=True)
        moved = np.divide(k @ x, total, out=seeds.copy(), where=total > 0)
        if np.allclose(moved, seeds, atol=1e-3 * bandwidth, rtol=0):
            seeds = moved
            break
        seeds = moved
    seeds = seeds[_density(seeds, x, w, bandwidth) > min_count_final]
    if len(seeds) == 0:
        return np.zeros((0, x.shape[1]))
    close = _sq_dist(seeds, seeds) < bandwidth**2
    order = np.argsort(-close.sum(1), kind="stable")
    free = np.ones(len(seeds), bool)
    modes = []
    for i in order:
        if free[i]:
            group = close[i] & free
            free &= ~group
            modes.append(seeds[group].mean(0))
    return np.array(modes)


def mean_shift_planes(
    centers: np.ndarray,
    normals: np.ndarray,
    offsets: np.ndarray,
    plane_centers: np.ndarray,
    *,
    voxel_size: float,
    weights: np.ndarray | None = None,
    bandwidth: float = PLANARRECON_BANDWIDTH,
    kernel: str = "gaussian",
    seeding: str = "bins",
    n_samples: int = 1000,
    assign_inv_threshold: float = _PLANARRECON_ASSIGN_INV,
    min_voxels: int = 1,
    refit: bool = False,
    rng: np.random.Generator | int | None = 0,
) -> PlaneSet:
    """Plane instances of one fragment from per-voxel plane attributes (PlanarRecon's grouping).

    Parameters
    ----------
    centers : (M, 3) voxel centres (world, metres); they become the PlaneSet points.
    normals : (M, 3) predicted plane normal per voxel (unit or near-unit; the sign is kept).
    offsets : (M,) predicted offset ``d`` per voxel, this package's ``n · x − d = 0``
        (PlanarRecon's ``D`` in ``n · x + D = 0`` is ``−d``).
    plane_centers : (M, 3) predicted centre of the voxel's plane instance.
    voxel_size : edge of the voxels (metres), stored on the PlaneSet.
    weights : (M,) occupancy probabilities weighting the votes (PlanarRecon's ``occ``), or None.
    bandwidth, kernel, seeding : see :func:`mean_shift`; the features ``(n, c)`` are divided
        per dimension by their range first, as in PlanarRecon.
    n_samples : votes used to find the modes (PlanarRecon: 1000).
    assign_inv_threshold : a voxel stays unlabelled when ``1/(dist + 0.01)`` to its nearest
        mode is below it (PlanarRecon: 7).
    min_voxels : clusters with fewer voxels are dropped (their voxels get label 0);
        PlanarRecon drops nothing per fragment (its ``> 10`` voxel rule is applied to the
        tracked scene, see :func:`semstruct.methods.planarrecon.tracking.heuristic_track`).
    refit : False = PlanarRecon's ``(mode normal, mean member offset)``; True = a
        least-squares plane through the members' voxel centres.
    rng : sampling of the ``n_samples`` votes when ``M > n_samples``.

    Returns
    -------
    PlaneSet with ``planes (K, 4)`` canonical, ``points = centers``, ``labels (M,)``.
    """
    c = np.asarray(centers, np.float64).reshape(-1, 3)
    n = np.asarray(normals, np.float64).reshape(-1, 3)
    d = np.asarray(offsets, np.float64).reshape(-1)
    pc = np.asarray(plane_centers, np.float64).reshape(-1, 3)
    m = len(c)
    if not (len(n) == len(d) == len(pc) == m):
        raise ValueError(f"centers, normals, offsets, plane_centers must have M rows; got {len(c)}, {len(n)}, {len(d)}, {len(pc)}")
    if m == 0:
        return PlaneSet.empty(voxel_size)
    w = np.ones(m) if weights is None else np.asarray(weights, np.float64).reshape(-1)
    feat = np.c_[n, pc]
    scale = feat.max(0) - feat.min(0)
    scale[scale < 1e-9] = 1.0
    feat = feat / scale
    rng = np.random.default_rng(rng)
    pick = np.arange(m) if m <= n_samples else np.sort(rng.choice(m, n_samples, replace=False))
    modes = mean_shift(feat[pick], bandwidth=bandwidth, weights=w[pick], kernel=kernel, seeding=seeding)
    labels = np.zeros(m, np.int64)
    if len(modes) == 0:
        return PlaneSet(np.zeros((0, 4)), c, labels, voxel_size)
    d2 = _sq_dist(feat, modes)
    nearest = d2.argmin(1)
    dist = np.sqrt(d2[np.arange(m), nearest])
    valid = 1.0 / (dist + 0.01) >= assign_inv_threshold
    planes = []
    for j in range(len(modes)):
        members = valid & (nearest == j)
        if members.sum() < max(min_voxels, 1):
            continue
        if refit and members.sum() >= 3:
            plane = fit_plane_lstsq(c[members])
        else:
            normal = modes[j, :3] * scale[:3]
            length = np.linalg.norm(normal)
            if length < 1e-9:
                continue
            plane = canonical_plane(normal / length, float(d[members].mean()))
        planes.append(plane)
        labels[members] = len(planes)
    return PlaneSet(np.array(planes, np.float64).reshape(-1, 4), c, labels, voxel_size)
