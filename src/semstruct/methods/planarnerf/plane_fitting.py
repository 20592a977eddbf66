"""The lightweight plane fitting module f_Θ of §3.3.4, Eq. (3.6).

``{p_i}, {PO_i} = f_Θ(PO)`` maps a sparse point set (PlanarNeRF samples 768 points per
iteration) to plane parameters ``p_i = (n_i, d_i)`` with ``n_i · x − d_i = 0`` and the
points ``PO_i`` of each plane. It is an Efficient-RANSAC detector (Schnabel, Wahl and
Klein 2007) with the hyper-parameters ``Θ = {n_min, ε, ε_cluster, τ_n, p̂}``:

* candidates come from minimal sets that use normals: a seed point and its normal define
  a plane, verified (and refined) by the seed's spatial neighbours, which must lie within
  ε of it with normals within τ_n (localised sampling, as Schnabel's octree sampling);
* a candidate's score is the size of the largest ε_cluster-connected component of its
  compatible points (distance < ε and ``|n_j · n| ≥ τ_n``);
* the best candidate is extracted once the probability of having missed a better one,
  ``(1 − n / N)^s`` after ``s`` candidates on ``N`` remaining points, is at most p̂
  ("the probability of missing the largest plane", §3.3.4); candidates are drawn until
  then. The search ends when no candidate of at least ``n_min`` points was found and the
  probability of having missed a plane of ``n_min`` points is at most p̂;
* each extracted plane is refitted by least squares on its points (Eq. (7.6)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from semstruct.geometry.planes import canonical_plane, fit_plane_lstsq

__all__ = ["FitterParams", "lightweight_plane_fit"]

# Neighbours (besides the seed) that verify and refine a seed's point-normal plane.
_N_NEIGHBOURS = 8
# A minimal sample needs three points to define a plane without trusting the normal.
_MIN_SUPPORT = 3
# Candidates drawn per vectorised batch, and the most drawn before one extraction gives
# up; the cap only binds when p̂ is tiny relative to 1/N.
_BATCH = 32
_MAX_CANDIDATES = 4096
# Largest input whose connectivity uses dense per-candidate distances (at most
# _DENSE_LIMIT² floats, 32 MB).
_DENSE_LIMIT = 2048


@dataclass(frozen=True, kw_only=True)
class FitterParams:
    """Θ of Eq. (3.6); Chapter 3's values come from :func:`semstruct.chapters.ch3_planarnerf.fitter_params`.

    Attributes
    ----------
    n_min : int
        Minimum number of points of one plane instance (a plane needs at least three
        points, so values below 3 act as 3).
    epsilon : float
        Maximum point-to-plane distance ε of an inlier (metres).
    epsilon_cluster : float
        Connectivity distance: inliers within this of each other are connected (and
        transitively so); only the largest connected component forms the plane (metres).
    tau_n : float
        Minimum ``|cos|`` between a point normal and the plane normal (0.7 ≈ 45.6°).
    p_hat : float
        Probability of missing the largest plane at an extraction.
    """

    n_min: int
    epsilon: float
    epsilon_cluster: float
    tau_n: float
    p_hat: float

    def __post_init__(self) -> None:
        if int(self.n_min) != self.n_min or self.n_min < 1:
            raise ValueError(f"n_min must be a positive integer, got {self.n_min}")
        if not (np.isfinite(self.epsilon) and self.epsilon > 0):
            raise ValueError(f"epsilon must be positive, got {self.epsilon}")
        if not (np.isfinite(self.epsilon_cluster) and self.epsilon_cluster > 0):
            raise ValueError(f"epsilon_cluster must be positive, got {self.epsilon_cluster}")
        if not 0.0 <= self.tau_n <= 1.0:
            raise ValueError(f"tau_n must be in [0, 1], got {self.tau_n}")
        if not 0.0 < self.p_hat < 1.0:
            raise ValueError(f"p_hat must be in (0, 1), got {self.p_hat}")


def _validate(points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {pts.shape}")
    nrm = np.asarray(normals, dtype=float)
    if nrm.shape != pts.shape:
        raise ValueError(f"normals must have the shape of points {pts.shape}, got {nrm.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite")
    if not np.all(np.isfinite(nrm)):
        raise ValueError("normals must be finite")
    length = np.linalg.norm(nrm, axis=1)
    if np.any(length == 0.0):
        raise ValueError("normals must be non-zero")
    return pts, nrm / length[:, None]


class _Detector:
    """State of one f_Θ call: the points, their neighbour graphs and what is left."""

    def __init__(self, pts, nrm, params, rng):
        self.pts, self.nrm, self.params, self.rng = pts, nrm, params, rng
        n = len(pts)
        self.tree = cKDTree(pts)
        self.k = min(_N_NEIGHBOURS + 1, n)
        # At PlanarNeRF's size (768 points) building any all-pairs graph costs more than
        # the whole detection, so small inputs get each candidate's connectivity from
        # its own pairwise distances; large inputs build the sparse graph once.
        if n > _DENSE_LIMIT:
            pairs = self.tree.query_pairs(params.epsilon_cluster, output_type="ndarray")
            rows = np.concatenate([pairs[:, 0], pairs[:, 1]])
            cols = np.concatenate([pairs[:, 1], pairs[:, 0]])
            data = np.ones(len(rows), dtype=bool)
            self.graph = coo_matrix((data, (rows, cols)), shape=(n, n)).tocsr()
        else:
            self.graph = None
        self.free = np.ones(n, dtype=bool)

    def candidates(self, free_idx):
        """``_BATCH`` candidate planes ``(B, 3), (B,)`` from seeds among ``free_idx``."""
        eps, tau = self.params.epsilon, self.params.tau_n
        seeds = free_idx[self.rng.integers(0, len(free_idx), size=_BATCH)]
        # Neighbours only of the seeds drawn: far fewer queries than all N points.
        _, nb = self.tree.query(self.pts[seeds], k=self.k)
        nb = nb.reshape(_BATCH, self.k)
        p0, n0 = self.pts[seeds], self.nrm[seeds]
        rel = self.pts[nb] - p0[:, None, :]
        ok = (
            self.free[nb]
            & (np.abs(np.einsum("bkj,bj->bk", rel, n0)) < eps)
            & (np.abs(np.einsum("bkj,bj->bk", self.nrm[nb], n0)) >= tau)
        )
        w = ok.astype(float)
        count = w.sum(axis=1)
        valid = count >= _MIN_SUPPORT
        w, count, nb, n0 = w[valid], count[valid], nb[valid], n0[valid]
        # Refine the seed's point-normal plane by the total-least-squares plane of its
        # compatible neighbours (Eq. (7.6) on the minimal set): one noisy normal alone
        # tilts the candidate by its full error.
        q = self.pts[nb]
        centroid = np.einsum("bk,bkj->bj", w, q) / count[:, None]
        x = (q - centroid[:, None, :]) * w[..., None]
        _, vec = np.linalg.eigh(np.einsum("bki,bkj->bij", x, x))
        normal = vec[:, :, 0]
        # Schnabel's minimal-set check: the sample's normals must agree with the plane.
        agree = np.abs(np.einsum("bkj,bj->bk", self.nrm[nb], normal)) >= tau
        keep = np.all(agree | (w == 0), axis=1)
        normal, centroid = normal[keep], centroid[keep]
        return normal, np.einsum("bj,bj->b", normal, centroid)

    def compatible(self, free_idx, normal, offset):
        """``(len(free_idx), B)`` mask of points within ε and τ_n of each candidate."""
        pts, nrm = self.pts[free_idx], self.nrm[free_idx]
        return (np.abs(pts @ normal.T - offset) < self.params.epsilon) & (
            np.abs(nrm @ normal.T) >= self.params.tau_n
        )

    def largest_component(self, members):
        """The largest ε_cluster-connected subset of the point indices ``members``."""
        if len(members) <= 1:
            return members
        if self.graph is not None:
            _, comp = connected_components(self.graph[members][:, members], directed=False)
            return members[comp == np.argmax(np.bincount(comp))]
        q = self.pts[members]
        # cdist, not the |a|² + |b|² − 2ab expansion: a BLAS product of this shape spins
        # up OpenBLAS threads, which costs more than the whole test on a busy machine.
        adj = cdist(q, q, "sqeuclidean") <= self.params.epsilon_cluster**2
        unvisited = np.ones(len(members), dtype=bool)
        best = np.zeros(0, dtype=np.intp)
        # Stop as soon as the unvisited rest cannot hold a larger component.
        while unvisited.sum() > len(best):
            reach = np.zeros(len(members), dtype=bool)
            reach[np.argmax(unvisited)] = True
            frontier = reach
            while frontier.any():
                frontier = adj[frontier].any(axis=0) & ~reach
                reach |= frontier
            unvisited &= ~reach
            if reach.sum() > len(best):
                best = np.flatnonzero(reach)
        return members[best]

    def extract(self):
        """The next plane's ``(plane (4,), members)``, or ``None`` when the search ends."""
        n_need = max(self.params.n_min, _MIN_SUPPORT)
        p_hat = self.params.p_hat
        free_idx = np.flatnonzero(self.free)
        n_free = len(free_idx)
        if n_free < n_need:
            return None
        # Candidate pool of this extraction: raw inlier counts (upper bounds on the
        # connected score, replaced by the score once computed), planes and inliers.
        pool_raw = np.zeros(0, dtype=np.int64)
        pool_planes = np.zeros((0, 4))
        pool_inl = np.zeros((n_free, 0), dtype=bool)
        best_score, best = 0, None
        drawn = 0
        while drawn < _MAX_CANDIDATES:
            drawn += _BATCH
            normal, offset = self.candidates(free_idx)
            if len(normal):
                inl = self.compatible(free_idx, normal, offset)
                counts = inl.sum(axis=0)
                new = counts > best_score
                pool_raw = np.concatenate([pool_raw, counts[new]])
                pool_planes = np.concatenate([pool_planes, np.column_stack([normal[new], offset[new]])])
                pool_inl = np.concatenate([pool_inl, inl[:, new]], axis=1)
            # Score lazily: a component is computed only for a candidate whose inlier
            # count could still beat the best score, largest counts first.
            for i in np.argsort(pool_raw)[::-1]:
                if pool_raw[i] <= best_score:
                    break
                comp = self.largest_component(free_idx[pool_inl[:, i]])
                pool_raw[i] = len(comp)
                if len(comp) > best_score:
                    best_score, best = len(comp), (pool_planes[i], comp)
            # Probability-based stop: a plane of n points is missed by all `drawn`
            # candidates with probability (1 − n / N)^drawn.
            if best_score >= n_need and (1.0 - best_score / n_free) ** drawn <= p_hat:
                break
            if best_score < n_need and (1.0 - n_need / n_free) ** drawn <= p_hat:
                return None
        if best_score < n_need:
            return None
        return self.refine(free_idx, *best)

    def refine(self, free_idx, candidate, members):
        """Least-squares refit (Eq. (7.6)), then the refit plane's connected support."""
        try:
            plane = fit_plane_lstsq(self.pts[members])
        except ValueError:
            # Collinear support (possible only for a handful of points): the sampled
            # candidate is the only plane estimate there is.
            return canonical_plane(candidate[:3], candidate[3]), members
        inl = self.compatible(free_idx, plane[None, :3], plane[3:])[:, 0]
        refit_members = self.largest_component(free_idx[inl])
        if len(refit_members) >= len(members):
            members = refit_members
            plane = fit_plane_lstsq(self.pts[members])
        return plane, members


def lightweight_plane_fit(
    points: np.ndarray,
    normals: np.ndarray,
    rng: np.random.Generator | int | None,
    params: FitterParams,
) -> tuple[np.ndarray, np.ndarray]:
    """f_Θ of Eq. (3.6): planes and their points from a sparse oriented point set.

    Parameters
    ----------
    points : (N, 3) array_like
        Points back-projected from depth (metres).
    normals : (N, 3) array_like
        Their normals, any length > 0 and either sign.
    rng : numpy.random.Generator or int or None
        Randomness source (an int is a seed); the same seed gives the same result.
    params : FitterParams
        Θ = {n_min, ε, ε_cluster, τ_n, p̂} (PlanarNeRF's are those of §3.4.4).

    Returns
    -------
    planes : (K, 4) ndarray
        Canonical ``(nx, ny, nz, d)`` with ``n · x − d = 0``, in detection order
        (largest first, as extracted).
    labels : (N,) int64 ndarray
        ``0`` = not on a detected plane, ``k`` = plane ``planes[k - 1]``.

    Notes
    -----
    Each plane is a connected set of at least ``max(n_min, 3)`` points, all within ε of
    the plane with normals within τ_n; planes are disjoint. Connectivity is exact
    (points within ε_cluster, transitively). Up to 2048 points it is computed per
    candidate from pairwise distances (a few ms per 768-point call); above that a
    sparse graph of all pairs within ε_cluster is built once, whose size grows with
    the point density times ε_cluster³ — PlanarNeRF's ε_cluster = 1 m is meant for
    sparse samples, not dense clouds.
    """
    if not isinstance(params, FitterParams):
        raise ValueError(f"params must be a FitterParams, got {type(params).__name__}")
    pts, nrm = _validate(points, normals)
    labels = np.zeros(len(pts), dtype=np.int64)
    planes: list[np.ndarray] = []
    if len(pts) < max(params.n_min, _MIN_SUPPORT):
        return np.zeros((0, 4)), labels
    det = _Detector(pts, nrm, params, np.random.default_rng(rng))
    while (found := det.extract()) is not None:
        plane, members = found
        planes.append(plane)
        labels[members] = len(planes)
        det.free[members] = False
    return np.array(planes, dtype=float).reshape(-1, 4), labels
