"""PEAC: plane extraction from one organised depth map by agglomerative hierarchical clustering.

Feng, Taguchi and Kamat, "Fast plane extraction in organized point clouds using
agglomerative hierarchical clustering", ICRA 2014 — the plane extractor of Table 2.1's
"ESTDepth + PEAC" row. The three stages of the paper, as implemented here:

1. **Graph initialisation.** The image is cut into non-overlapping ``block × block``
   nodes. A node is rejected when it has a missing depth (the paper's strict init), a
   depth discontinuity between 4-adjacent pixels (``|z_a − z_b| > T_dz(z_a) = α z_a + tol``,
   α = 0.04, tol = 0.02 mm, the released ``depthAlpha``/``depthChangeTol``), or a
   plane-fit MSE above ``T_mse``. Adjacent nodes are linked unless their normals deviate
   more than ``T_ang(z)``, a linear map from 15° at 0.5 m to 90° at 4 m.
2. **Agglomerative merging.** A min-heap keyed by node MSE: pop the node ``v`` with the
   smallest MSE, find the neighbour ``u`` whose union with ``v`` has the smallest MSE;
   if that MSE is below ``T_mse``, replace ``v`` and ``u`` by their union (linked to
   both's neighbours) and push it; otherwise ``v`` leaves the graph and becomes a plane
   when it has at least ``min_pixels`` pixels. Each node keeps the sufficient statistics
   ``(N, Σp, Σppᵀ)``, so a union's least-squares plane (smallest eigenvector of the
   scatter) and its MSE (smallest eigenvalue / N) cost one 3×3 eigen-decomposition.
3. **Refinement.** Boundary blocks of every plane are eroded (the released
   ``ERODE_ALL_BORDER``) and pixels are then grown back from the planes' interiors: an
   unassigned pixel joins the adjacent plane it is closest to when its distance is below
   ``3 (σ z² + ε_merge)`` and it is depth-continuous with that neighbour; the planes are
   refitted on their final pixels.

The depth-dependent MSE threshold (paper §III-B, after Khoshelham & Elberink 2012:
Kinect depth noise grows with z²) is ``T_mse(z) = (σ z² + ε)²`` with σ = 1.6·10⁻⁶ mm⁻¹ and
ε = 5 mm when initialising, 8 mm when merging (the released ``depthSigma``,
``stdTol_init``, ``stdTol_merge``); here in metres, σ = 1.6·10⁻³ m⁻¹. The refinement's
``3 ×`` tolerance is our choice; the paper does not give the pixel-assignment rule.
``min_pixels`` defaults to the released ``minSupport = 800`` at 640×480 scaled by image
area, but at least two blocks.
"""

from __future__ import annotations

import heapq

import numpy as np

from semstruct.geometry.planes import canonical_plane

__all__ = ["peac_planes", "PEAC_DEPTH_SIGMA", "PEAC_STD_TOL_INIT", "PEAC_STD_TOL_MERGE"]

PEAC_DEPTH_SIGMA = 1.6e-3  # m⁻¹ (1.6e-6 mm⁻¹)
PEAC_STD_TOL_INIT = 0.005  # m
PEAC_STD_TOL_MERGE = 0.008  # m
PEAC_DEPTH_ALPHA = 0.04
PEAC_DEPTH_CHANGE_TOL = 2e-5  # m (0.02 mm)
_PEAC_MIN_SUPPORT_VGA = 800
_Z_NEAR, _Z_FAR = 0.5, 4.0
_ANGLE_NEAR, _ANGLE_FAR = np.radians(15.0), np.radians(90.0)


def _fit(n: float, s: np.ndarray, ss: np.ndarray) -> tuple[np.ndarray, float, float]:
    """(unit normal, d, mse) of the least-squares plane of ``n`` points with sums ``s``, ``ss``."""
    mu = s / n
    cov = ss / n - np.outer(mu, mu)
    vals, vecs = np.linalg.eigh(cov)
    normal = vecs[:, 0]
    return normal, float(normal @ mu), max(float(vals[0]), 0.0)


def _t_mse(z: np.ndarray | float, sigma: float, tol: float) -> np.ndarray | float:
    return (sigma * np.asarray(z) ** 2 + tol) ** 2


def _t_ang_cos(z: np.ndarray | float) -> np.ndarray | float:
    zc = np.clip(z, _Z_NEAR, _Z_FAR)
    return np.cos(_ANGLE_NEAR + (_ANGLE_FAR - _ANGLE_NEAR) * (zc - _Z_NEAR) / (_Z_FAR - _Z_NEAR))


def _discontinuous(za: np.ndarray, zb: np.ndarray, alpha: float, tol: float) -> np.ndarray:
    return np.abs(za - zb) > alpha * np.abs(za) + tol


def peac_planes(
    depth: np.ndarray,
    K: np.ndarray,
    pose: np.ndarray | None = None,
    *,
    block: int = 4,
    depth_sigma: float = PEAC_DEPTH_SIGMA,
    std_tol_init: float = PEAC_STD_TOL_INIT,
    std_tol_merge: float = PEAC_STD_TOL_MERGE,
    depth_alpha: float = PEAC_DEPTH_ALPHA,
    depth_change_tol: float = PEAC_DEPTH_CHANGE_TOL,
    min_pixels: int | None = None,
    refine: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Planes of one z-depth map by PEAC.

    Parameters
    ----------
    depth : (H, W) z-depth in metres, 0 = missing.
    K : (3, 3) intrinsics.
    pose : (4, 4) camera-to-world (OpenCV); None = planes in the camera frame.
    block : side of the initial nodes in pixels (released default 10 at 640×480).
    depth_sigma, std_tol_init, std_tol_merge : σ and ε of ``T_mse(z) = (σ z² + ε)²`` (metres).
    depth_alpha, depth_change_tol : ``T_dz(z) = α z + tol`` of the discontinuity test.
    min_pixels : smallest plane; None = 800 · H·W / (640·480), at least 2 blocks.
    refine : run the erosion + pixel-growing refinement.

    Returns
    -------
    planes : (K, 4) canonical ``(n, d)`` in the world frame (camera frame without ``pose``).
    labels : (H, W) int64, 0 = no plane, k ↔ ``planes[k − 1]``.
    """
    z = np.asarray(depth, np.float64)
    if z.ndim != 2:
        raise ValueError(f"depth must be (H, W), got {z.shape}")
    if block < 2:
        raise ValueError(f"block must be >= 2, got {block}")
    h, w = z.shape
    if min_pixels is None:
        min_pixels = max(2 * block * block, int(round(_PEAC_MIN_SUPPORT_VGA * h * w / (640 * 480))))
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    pts = np.stack([(uu - K[0, 2]) / K[0, 0] * z, (vv - K[1, 2]) / K[1, 1] * z, z], -1)
    valid = np.isfinite(z) & (z > 0)

    # ---- 1. graph initialisation (vectorised over blocks) ----
    by, bx = h // block, w // block
    zb = z[: by * block, : bx * block].reshape(by, block, bx, block).transpose(0, 2, 1, 3)
    pb = pts[: by * block, : bx * block].reshape(by, block, bx, block, 3).transpose(0, 2, 1, 3, 4).reshape(by, bx, -1, 3)
    ok = (zb > 0).all((2, 3)) & np.isfinite(zb).all((2, 3))
    ok &= ~_discontinuous(zb[..., :, 1:], zb[..., :, :-1], depth_alpha, depth_change_tol).any((2, 3))
    ok &= ~_discontinuous(zb[..., 1:, :], zb[..., :-1, :], depth_alpha, depth_change_tol).any((2, 3))
    npx = block * block
    s = pb.sum(2)
    ss = np.einsum("yxpi,yxpj->yxij", pb, pb)
    mu = s / npx
    cov = ss / npx - np.einsum("yxi,yxj->yxij", mu, mu)
    cov = np.where(ok[..., None, None], cov, np.eye(3))
    vals, vecs = np.linalg.eigh(cov)
    mse = np.maximum(vals[..., 0], 0.0)
    normals = vecs[..., :, 0]
    ok &= mse <= _t_mse(mu[..., 2], depth_sigma, std_tol_init)

    nodes: dict[int, list] = {}  # id -> [n, s, ss, mse, blocks]
    neigh: dict[int, set[int]] = {}
    ids = -np.ones((by, bx), np.int64)
    for y, x in zip(*np.nonzero(ok)):
        i = len(nodes)
        ids[y, x] = i
        nodes[i] = [float(npx), s[y, x].copy(), ss[y, x].copy(), float(mse[y, x]), [(y, x)]]
        neigh[i] = set()
    node_normals, node_z = normals[ok], mu[ok][:, 2]
    for dy, dx in ((0, 1), (1, 0)):
        a, b = ids[: by - dy, : bx - dx], ids[dy:, dx:]
        both = (a >= 0) & (b >= 0)
        ia, ib = a[both], b[both]
        similar = np.abs(np.einsum("ni,ni->n", node_normals[ia], node_normals[ib])) >= _t_ang_cos(0.5 * (node_z[ia] + node_z[ib]))
        for i, j in zip(ia[similar].tolist(), ib[similar].tolist()):
            neigh[i].add(j)
            neigh[j].add(i)

    # ---- 2. agglomerative hierarchical clustering ----
    heap = [(nodes[i][3], i) for i in nodes]
    heapq.heapify(heap)
    next_id = len(nodes)
    extracted: list[list[tuple[int, int]]] = []
    while heap:
        _, v = heapq.heappop(heap)
        if v not in nodes:
            continue
        nv, sv, ssv, _, blocks_v = nodes[v]
        best_u, best = None, None
        for u in neigh[v]:
            nu, su, ssu = nodes[u][:3]
            fit = _fit(nv + nu, sv + su, ssv + ssu)
            if best is None or fit[2] < best[2]:
                best_u, best = u, fit
        if best is None or best[2] >= _t_mse((sv[2] + nodes[best_u][1][2]) / (nv + nodes[best_u][0]), depth_sigma, std_tol_merge):
            if nv >= min_pixels:
                extracted.append(blocks_v)
            for u in neigh.pop(v):
                neigh[u].discard(v)
            del nodes[v]
            continue
        u = best_u
        nu, su, ssu, _, blocks_u = nodes[u]
        new = next_id
        next_id += 1
        nodes[new] = [nv + nu, sv + su, ssv + ssu, best[2], blocks_v + blocks_u]
        links = (neigh.pop(v) | neigh.pop(u)) - {v, u}
        for x in links:
            neigh[x].discard(v)
            neigh[x].discard(u)
            neigh[x].add(new)
        neigh[new] = links
        del nodes[v], nodes[u]
        heapq.heappush(heap, (best[2], new))

    labels = np.zeros((h, w), np.int64)
    block_label = np.zeros((by, bx), np.int64)
    for k, blocks in enumerate(extracted, start=1):
        for y, x in blocks:
            block_label[y, x] = k
    labels[: by * block, : bx * block] = np.repeat(np.repeat(block_label, block, 0), block, 1)
    if not extracted:
        return np.zeros((0, 4)), labels

    def refit(lab: np.ndarray) -> list[tuple[np.ndarray, float]]:
        out = []
        for k in range(1, len(extracted) + 1):
            p = pts[lab == k]
            if len(p) < 3:
                out.append((np.array([0.0, 0.0, 1.0]), np.inf))
                continue
            normal, d, _ = _fit(float(len(p)), p.sum(0), p.T @ p)
            out.append((normal, d))
        return out

    # ---- 3. refinement: erode boundary blocks, grow pixels back ----
    if refine:
        params = refit(labels)
        pad = np.pad(block_label, 1, constant_values=-1)
        border = np.zeros_like(block_label, bool)
        for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            border |= pad[1 + dy : 1 + dy + by, 1 + dx : 1 + dx + bx] != block_label
        border &= block_label > 0
        core = np.where(border, 0, block_label)
        # A plane made only of border blocks keeps them as its seed.
        for k in range(1, len(extracted) + 1):
            if not (core == k).any():
                core[block_label == k] = k
        labels = np.zeros((h, w), np.int64)
        labels[: by * block, : bx * block] = np.repeat(np.repeat(core, block, 0), block, 1)
        normals_k = np.array([p[0] for p in params])
        offsets_k = np.array([p[1] for p in params])
        tol = 3.0 * (depth_sigma * z**2 + std_tol_merge)
        for _ in range(h + w):
            cand_best = np.full((h, w), np.inf)
            cand_lab = np.zeros((h, w), np.int64)
            free = valid & (labels == 0)
            if not free.any():
                break
            for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                src_lab = np.zeros((h, w), np.int64)
                src_z = np.zeros((h, w))
                ys = slice(max(dy, 0), h + min(dy, 0))
                yd = slice(max(-dy, 0), h + min(-dy, 0))
                xs = slice(max(dx, 0), w + min(dx, 0))
                xd = slice(max(-dx, 0), w + min(-dx, 0))
                src_lab[yd, xd] = labels[ys, xs]
                src_z[yd, xd] = z[ys, xs]
                has = free & (src_lab > 0) & ~_discontinuous(z, src_z, depth_alpha, depth_change_tol)
                k = np.maximum(src_lab - 1, 0)
                dist = np.abs(np.einsum("hwi,hwi->hw", pts, normals_k[k]) - offsets_k[k])
                take = has & (dist < tol) & (dist < cand_best)
                cand_best[take] = dist[take]
                cand_lab[take] = src_lab[take]
            grown = cand_lab > 0
            if not grown.any():
                break
            labels[grown] = cand_lab[grown]

    # final fit and the minimum-support rule on the refined segments
    planes, out = [], np.zeros((h, w), np.int64)
    for k in range(1, len(extracted) + 1):
        mask = labels == k
        if mask.sum() < min_pixels:
            continue
        p = pts[mask]
        normal, d, _ = _fit(float(len(p)), p.sum(0), p.T @ p)
        if pose is not None:
            r, t = np.asarray(pose, np.float64)[:3, :3], np.asarray(pose, np.float64)[:3, 3]
            normal, d = r @ normal, d + float((r @ normal) @ t)
        planes.append(canonical_plane(normal, d))
        out[mask] = len(planes)
    return np.array(planes, np.float64).reshape(-1, 4), out
