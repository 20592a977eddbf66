"""Vectorised RANSAC plane fitting and sequential (multi-plane) RANSAC.

Implements the loop of §7.1.1.4: candidate planes from minimal samples, the inlier set
of Eq. (7.5) ``|n · x − d| < ε``, and the least-squares refit of Eq. (7.6) on the
inliers. Planes use this package's convention ``n · x − d = 0`` (see
:mod:`semstruct.geometry.planes`); Eq. (7.4)'s ``d`` is minus ours.
"""

from __future__ import annotations

import math

import numpy as np

from semstruct.geometry.planes import canonical_plane, fit_plane_lstsq

__all__ = ["ransac_plane", "sequential_ransac"]

# Candidates scored per batch are capped so that the (N, batch) distance matrix stays
# around 32 MB whatever N is.
_MAX_BATCH = 256
_MAX_BATCH_ENTRIES = 1 << 22

# PlanarRecon's sequential-RANSAC baseline (neu-vi/PlanarRecon,
# tools/seq_ransac/run_seq_RANSAC_mesh.py): ransac_iter = 1000, angle_thres = 30°,
# dist_thres = 0.25 m, init_verts_thres = 200 (minimum proposal size).
PLANARRECON_THRESHOLD = 0.25
PLANARRECON_MIN_INLIERS = 200
PLANARRECON_MAX_ITERATIONS = 1000
PLANARRECON_NORMAL_THRESHOLD_DEG = 30.0


def _validate(points: np.ndarray, normals: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite")
    if normals is None:
        return pts, None
    nrm = np.asarray(normals, dtype=float)
    if nrm.shape != pts.shape:
        raise ValueError(f"normals must have the shape of points {pts.shape}, got {nrm.shape}")
    length = np.linalg.norm(nrm, axis=1)
    if not np.all(np.isfinite(nrm)) or np.any(length == 0.0):
        raise ValueError("normals must be finite and non-zero")
    return pts, nrm / length[:, None]


def _inliers(points, normals, cos_min, plane, threshold):
    mask = np.abs(points @ plane[:3] - plane[3]) < threshold
    if normals is not None:
        # Normals from depth are often unoriented, so agreement is up to sign.
        mask &= np.abs(normals @ plane[:3]) >= cos_min
    return mask


def _non_collinear(pts: np.ndarray) -> bool:
    s = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    return bool(s[1] > 1e-12 * max(s[0], np.finfo(float).tiny))


def ransac_plane(
    points: np.ndarray,
    rng: np.random.Generator | int | None,
    *,
    threshold: float,
    max_iterations: int = 1000,
    normals: np.ndarray | None = None,
    normal_threshold_deg: float | None = None,
    confidence: float = 0.99,
) -> tuple[np.ndarray, np.ndarray]:
    """Best single plane of a point set by RANSAC with a least-squares refit.

    Candidate planes through random point triples are drawn and scored in batches (one
    matrix product per batch). The inlier set is Eq. (7.5), ``|n · x − d| < threshold``;
    with ``normals`` an inlier's normal must also lie within ``normal_threshold_deg`` of
    the plane normal (up to sign). The number of iterations adapts to the best inlier
    ratio ``w`` so far, ``log(1 − confidence) / log(1 − w³)``, capped by
    ``max_iterations``. The winner is refitted by least squares on its inliers
    (Eq. (7.6)) and the inliers are recomputed for the refitted plane.

    Parameters
    ----------
    points : (N, 3) array_like
        ``N ≥ 3``.
    rng : numpy.random.Generator or int or None
        Randomness source (an int is a seed).
    threshold : float
        Inlier distance ε of Eq. (7.5), same unit as ``points``.
    max_iterations : int
        Upper bound on the number of candidate triples.
    normals : (N, 3) array_like, optional
        Per-point normals (any length, any sign).
    normal_threshold_deg : float, optional
        Maximum normal deviation of inliers; used only with ``normals``, where ``None``
        means PlanarRecon's 30°.
    confidence : float
        Probability, in (0, 1), of having drawn at least one all-inlier triple.

    Returns
    -------
    plane : (4,) ndarray
        Canonical ``(nx, ny, nz, d)``; NaN if no non-degenerate triple was drawn.
    inlier_mask : (N,) bool ndarray
    """
    pts, nrm = _validate(points, normals)
    if len(pts) < 3:
        raise ValueError(f"need at least 3 points, got {len(pts)}")
    if not threshold > 0.0:
        raise ValueError(f"threshold must be positive, got {threshold}")
    if int(max_iterations) < 1:
        raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if normal_threshold_deg is None:
        normal_threshold_deg = PLANARRECON_NORMAL_THRESHOLD_DEG
    if not 0.0 <= normal_threshold_deg <= 90.0:
        raise ValueError(f"normal_threshold_deg must be in [0, 90], got {normal_threshold_deg}")
    cos_min = math.cos(math.radians(normal_threshold_deg))
    rng = np.random.default_rng(rng)

    n_pts = len(pts)
    batch = max(1, min(_MAX_BATCH, _MAX_BATCH_ENTRIES // n_pts))
    budget = int(max_iterations)
    drawn = 0
    best_count, best_plane = 0, None
    while drawn < budget:
        b = min(batch, budget - drawn)
        drawn += b
        triples = pts[rng.integers(0, n_pts, size=(b, 3))]
        normal = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
        length = np.linalg.norm(normal, axis=1)
        ok = length > 1e-12
        if not ok.any():
            continue
        normal = normal[ok] / length[ok, None]
        offset = np.einsum("ij,ij->i", normal, triples[ok, 0])
        inl = np.abs(pts @ normal.T - offset) < threshold
        if nrm is not None:
            inl &= np.abs(nrm @ normal.T) >= cos_min
        counts = inl.sum(axis=0)
        j = int(np.argmax(counts))
        if counts[j] > best_count:
            best_count = int(counts[j])
            best_plane = np.append(normal[j], offset[j])
            ratio = best_count / n_pts
            # A triple of inliers has probability ≈ ratio³ (sampling with replacement).
            if ratio >= 1.0:
                needed = 1
            else:
                needed = math.ceil(math.log(1.0 - confidence) / math.log1p(-(ratio**3)))
            budget = min(int(max_iterations), max(needed, drawn))
    if best_plane is None:
        return np.full(4, np.nan), np.zeros(n_pts, dtype=bool)

    mask = _inliers(pts, nrm, cos_min, best_plane, threshold)
    plane = canonical_plane(best_plane[:3], best_plane[3])
    if mask.sum() >= 3 and _non_collinear(pts[mask]):
        plane = fit_plane_lstsq(pts[mask])
        mask = _inliers(pts, nrm, cos_min, plane, threshold)
    return plane, mask


def sequential_ransac(
    points: np.ndarray,
    rng: np.random.Generator | int | None,
    *,
    threshold: float = PLANARRECON_THRESHOLD,
    min_inliers: int = PLANARRECON_MIN_INLIERS,
    max_planes: int | None = None,
    max_iterations: int = PLANARRECON_MAX_ITERATIONS,
    normals: np.ndarray | None = None,
    normal_threshold_deg: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Sequential RANSAC: fit the best plane, remove its inliers, repeat.

    Stops when fewer than ``min_inliers`` points remain, when the best plane has fewer
    than ``min_inliers`` inliers, or after ``max_planes`` planes. Each plane comes from
    :func:`ransac_plane` (Eq. (7.5) inliers, Eq. (7.6) refit).

    The defaults are the settings of PlanarRecon's sequential-RANSAC baseline
    (neu-vi/PlanarRecon, ``tools/seq_ransac/run_seq_RANSAC_mesh.py``): 1000 iterations,
    0.25 m distance threshold, 200 vertices minimum per proposal and a 30° normal
    threshold (used here when ``normals`` are given). Those were chosen for dense
    reconstructed meshes of whole ScanNet scenes; sparse or small point sets need a
    smaller ``threshold`` and ``min_inliers``. PlanarRecon's TSDF-occupancy connectivity
    check is not part of this baseline (see :func:`semstruct.methods.planarnerf.plane_fitting.
    lightweight_plane_fit` for a connectivity-aware detector).

    Parameters
    ----------
    points : (N, 3) array_like
    rng : numpy.random.Generator or int or None
    threshold : float
        Inlier distance (metres for metric data).
    min_inliers : int
        Minimum support of an accepted plane, ``≥ 3``.
    max_planes : int, optional
        Upper bound on the number of planes; ``None`` = no bound (as in PlanarRecon).
    max_iterations : int
        RANSAC iterations per plane.
    normals : (N, 3) array_like, optional
    normal_threshold_deg : float, optional
        With ``normals``; ``None`` means 30°.

    Returns
    -------
    planes : (K, 4) ndarray
        Canonical planes, ``planes[k - 1]`` for label ``k``.
    labels : (N,) int64 ndarray
        ``0`` = unassigned, ``1..K`` = plane index in detection order.
    """
    pts, nrm = _validate(points, normals)
    if int(min_inliers) < 3:
        raise ValueError(f"min_inliers must be >= 3, got {min_inliers}")
    if max_planes is not None and int(max_planes) < 0:
        raise ValueError(f"max_planes must be >= 0, got {max_planes}")
    rng = np.random.default_rng(rng)
    labels = np.zeros(len(pts), dtype=np.int64)
    planes: list[np.ndarray] = []
    remaining = np.arange(len(pts))
    while len(remaining) >= min_inliers and (max_planes is None or len(planes) < max_planes):
        plane, mask = ransac_plane(
            pts[remaining],
            rng,
            threshold=threshold,
            max_iterations=max_iterations,
            normals=None if nrm is None else nrm[remaining],
            normal_threshold_deg=normal_threshold_deg,
        )
        if mask.sum() < min_inliers:
            break
        planes.append(plane)
        labels[remaining[mask]] = len(planes)
        remaining = remaining[~mask]
    return np.array(planes, dtype=float).reshape(-1, 4), labels
