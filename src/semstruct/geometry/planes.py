"""Plane primitives in the Hessian normal form of Eq. (3.6)/(3.7).

A plane is a ``(4,)`` float array ``(nx, ny, nz, d)`` with unit normal ``n`` and the
equation ``n · x − d = 0`` (§3.3.4). The canonical form has ``d ≥ 0``; a plane through
the origin (``d == 0``) has the first non-zero component of ``n`` positive, so every
geometric plane has exactly one representation.

§7.1.1.4 writes planes as ``ax + by + cz + d = 0`` (Eq. (7.4)). That is the same plane
with ``(a, b, c) = n`` and its ``d`` equal to *minus* ours; convert at that boundary.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "canonical_plane",
    "plane_from_points",
    "point_plane_distance",
    "fit_plane_lstsq",
    "planes_from_labels",
]

# Cross products shorter than this (relative to the squared edge lengths) mean the three
# points are collinear or coincident to working precision.
_DEGENERATE_REL = 1e-12


def _as_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name} must be finite")
    return pts


def _as_plane(plane: np.ndarray) -> np.ndarray:
    pl = np.asarray(plane, dtype=float)
    if pl.shape != (4,):
        raise ValueError(f"plane must have shape (4,), got {pl.shape}")
    if not np.all(np.isfinite(pl)):
        raise ValueError("plane must be finite")
    return pl


def canonical_plane(normal: np.ndarray, d: float) -> np.ndarray:
    """The canonical ``(nx, ny, nz, d)`` of the plane ``normal · x − d = 0``.

    Parameters
    ----------
    normal : (3,) array_like
        Plane normal, any non-zero length (it is normalised and ``d`` scaled with it).
    d : float
        Offset in ``normal · x = d``.

    Returns
    -------
    plane : (4,) ndarray
        Unit normal and ``d ≥ 0``; for ``d == 0`` the first non-zero normal component is
        positive.
    """
    n = np.asarray(normal, dtype=float)
    if n.shape != (3,):
        raise ValueError(f"normal must have shape (3,), got {n.shape}")
    d = float(d)
    if not (np.all(np.isfinite(n)) and np.isfinite(d)):
        raise ValueError("normal and d must be finite")
    length = np.linalg.norm(n)
    if length == 0.0:
        raise ValueError("normal must be non-zero")
    n = n / length
    d = d / length
    if d < 0.0 or (d == 0.0 and n[np.flatnonzero(n)[0]] < 0.0):
        n, d = -n, -d
    return np.append(n, d) + 0.0  # + 0.0 turns -0.0 into 0.0


def plane_from_points(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> np.ndarray | None:
    """The canonical plane through three points, or ``None`` if they are collinear.

    Parameters
    ----------
    p0, p1, p2 : (3,) array_like
        The points.

    Returns
    -------
    plane : (4,) ndarray or None
    """
    a, b, c = (np.asarray(p, dtype=float) for p in (p0, p1, p2))
    for p in (a, b, c):
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError("points must be finite arrays of shape (3,)")
    u, v = b - a, c - a
    n = np.cross(u, v)
    scale = np.dot(u, u) * np.dot(v, v)
    if scale == 0.0 or np.dot(n, n) <= _DEGENERATE_REL * scale:
        return None
    return canonical_plane(n, float(np.dot(n, a)))


def point_plane_distance(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Signed distances ``n · x − d`` of points to a plane with unit normal.

    Parameters
    ----------
    points : (N, 3) array_like
    plane : (4,) array_like
        ``(nx, ny, nz, d)``; ``n`` is assumed unit length.

    Returns
    -------
    distance : (N,) ndarray
        Positive on the side ``n`` points to.
    """
    pts = _as_points(points)
    pl = _as_plane(plane)
    return pts @ pl[:3] - pl[3]


def fit_plane_lstsq(points: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Least-squares plane of Eq. (7.6), as total least squares.

    Eq. (7.6) minimises the squared residuals ``Σ (a x + b y + c z + d)²`` over the
    inliers. With the constraint ``‖(a, b, c)‖ = 1`` (without it the minimum is the zero
    vector) the minimiser passes through the (weighted) centroid and its normal is the
    right singular vector of the centred points with the smallest singular value.

    Parameters
    ----------
    points : (N, 3) array_like
        At least three points, not all collinear.
    weights : (N,) array_like, optional
        Non-negative weights of the squared residuals; default all ones.

    Returns
    -------
    plane : (4,) ndarray
        Canonical ``(nx, ny, nz, d)``.
    """
    pts = _as_points(points)
    if len(pts) < 3:
        raise ValueError(f"need at least 3 points to fit a plane, got {len(pts)}")
    if weights is None:
        w = np.ones(len(pts))
    else:
        w = np.asarray(weights, dtype=float)
        if w.shape != (len(pts),):
            raise ValueError(f"weights must have shape ({len(pts)},), got {w.shape}")
        if not np.all(np.isfinite(w)) or np.any(w < 0.0) or w.sum() <= 0.0:
            raise ValueError("weights must be finite, non-negative and not all zero")
    centroid = (w[:, None] * pts).sum(axis=0) / w.sum()
    _, s, vt = np.linalg.svd(np.sqrt(w)[:, None] * (pts - centroid), full_matrices=False)
    if s[1] <= _DEGENERATE_REL * max(s[0], np.finfo(float).tiny):
        raise ValueError("points are collinear or coincident; the plane is undetermined")
    normal = vt[-1]
    return canonical_plane(normal, float(normal @ centroid))


def planes_from_labels(points: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Least-squares plane (Eq. (7.6)) of each label ``1..K``.

    Parameters
    ----------
    points : (N, 3) array_like
    labels : (N,) array_like of int
        ``0`` = unassigned, ``k ≥ 1`` = plane ``k``; ``K = labels.max()``.

    Returns
    -------
    planes : (K, 4) ndarray
        ``planes[k - 1]`` is the fit of label ``k``; rows of labels with fewer than three
        points (or collinear points) are NaN.
    """
    pts = _as_points(points)
    lab = np.asarray(labels)
    if lab.shape != (len(pts),) or not np.issubdtype(lab.dtype, np.integer):
        raise ValueError(f"labels must be integers of shape ({len(pts)},), got {lab.dtype} {lab.shape}")
    if np.any(lab < 0):
        raise ValueError("labels must be non-negative")
    k_max = int(lab.max()) if len(lab) else 0
    planes = np.full((k_max, 4), np.nan)
    for k in range(1, k_max + 1):
        members = pts[lab == k]
        if len(members) >= 3:
            try:
                planes[k - 1] = fit_plane_lstsq(members)
            except ValueError:
                pass  # collinear support: the plane is undetermined, keep NaN
    return planes
