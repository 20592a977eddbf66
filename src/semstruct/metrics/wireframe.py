"""Wireframe comparison metrics of §7.2.3: WED, corner/edge P-R-F1, edge chamfer
(Eq. (7.7)), spectral distance (Eqs. (7.8)–(7.9)), Hausdorff, structured AP, edge IoU and
the S23DR-2025 HSS, plus a registry to run them all uniformly.

Every function takes plain array-likes: vertices (N, 3) floats and edges (M, 2) integer
vertex indices, undirected. Predictions may be empty (0 vertices and/or 0 edges); each
function documents the value it then returns. Edge-based metrics work on the canonical
edge set (sorted pairs, duplicates and self-loops removed) unless stated otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from semstruct.metrics.wireframe_input import _check_wireframe
from semstruct.metrics.wireframe_iou import IOU_METHODS, edge_iou, edge_prism_meshes
from semstruct.types.wireframe import Wireframe, canonical_edges

__all__ = [
    "wed",
    "corner_f1",
    "corner_prf",
    "edge_prf",
    "edge_chamfer",
    "spectral_distance",
    "hausdorff_distance",
    "structured_ap",
    "edge_iou",
    "edge_prism_meshes",
    "matched_pred_edges",
    "hss",
    "HSSResult",
    "MetricSpec",
    "standard_metrics",
    "sample_edges",
    "segment_hausdorff_matrix",
]

# Largest cost matrix the bijective chamfer will build (entries; 8 bytes each).
_MAX_ASSIGNMENT_ENTRIES = 25_000_000


# ------------------------------------------------------------------------------- WED


def _preregister(pred: np.ndarray, gt: np.ndarray, single_scale: bool) -> np.ndarray:
    """Match the mean and scale of ``pred`` (N, 3) to ``gt`` (N', 3), as S23DR-2024:
    per-axis std (ddof 0) with zeros and NaNs replaced by 1; with ``single_scale`` the
    scale is the norm of that std vector."""
    s_p, s_g = pred.std(axis=0), gt.std(axis=0)
    s_p[(s_p == 0) | np.isnan(s_p)] = 1.0
    s_g[(s_g == 0) | np.isnan(s_g)] = 1.0
    if single_scale:
        s_p, s_g = np.linalg.norm(s_p), np.linalg.norm(s_g)
    return (pred - pred.mean(axis=0)) / s_p * s_g + gt.mean(axis=0)


def _diameter(vertices: np.ndarray) -> float:
    return float(cdist(vertices, vertices).max()) if len(vertices) >= 2 else 0.0


def wed(
    pred_vertices,
    pred_edges,
    gt_vertices,
    gt_edges,
    *,
    cv_ins: float = -0.5,
    cv_del: float = -0.25,
    ce: float = 1.0,
    normalized: bool = True,
    preregister: bool = True,
    single_scale: bool = True,
) -> float:
    """Wireframe Edit Distance (§7.2.3), the S23DR-2024 variant.

    Steps: (0) optionally pre-register the prediction (mean and scale matched to the GT);
    (1) Hungarian matching of vertices on Euclidean distance, paying the matched
    distances; (2) ``cv_del`` per unmatched predicted vertex, ``cv_ins`` per unmatched GT
    vertex (a negative cost means ``-cv`` times the GT diameter); (3) predicted edges with
    both endpoints matched are relabelled to GT indices (edges touching an unmatched
    vertex are dropped at no cost, as the reference); a relabelled edge not in the GT costs
    ``ce`` times its (pre-registered) predicted length, a GT edge not predicted costs
    ``ce`` times its GT length; (4) optionally divided by the total GT edge length.

    Divergences from the public reference (hoho ``wed.py``), both bugs there: undirected
    edges are compared as sorted pairs (the reference's ``tuple(set(edge))`` is not
    canonical for some index pairs >= 8, so an edge can count as both deleted and
    inserted); and the length of a deleted edge is measured between the right predicted
    vertices (the reference's index table is only right when n_pred <= n_gt).

    Parameters
    ----------
    pred_vertices
        (N, 3)
    pred_edges
        (M, 2)
    gt_vertices
        (N', 3)
    gt_edges
        (M', 2)
    cv_ins, cv_del : float, optional
        vertex insertion / deletion cost (negative: times GT diameter).
    ce : float, optional
        multiplier of the edge length for edge insertion and deletion.
    normalized : bool, optional
        divide by the total GT edge length.
    preregister : bool, optional
        match mean and scale of the prediction to the GT first.
    single_scale : bool, optional
        one isotropic scale (norm of the per-axis stds) in preregistration.

    Returns
    -------
    float
        WED >= 0 (for non-negative costs). An empty prediction inserts every GT vertex and
        every GT edge.

    Raises
    ------
    ValueError
        if ``normalized`` and the GT has no edges (or zero total length).
    """
    pv, pe = _check_wireframe(pred_vertices, pred_edges, "pred")
    gv, ge = _check_wireframe(gt_vertices, gt_edges, "gt")
    gt_canon = canonical_edges(ge)
    gt_total = float(np.linalg.norm(gv[ge[:, 0]] - gv[ge[:, 1]], axis=1).sum())
    if normalized and gt_total <= 0:
        raise ValueError(
            "wed(normalized=True) needs a GT wireframe with edges of positive total length, "
            f"got {len(ge)} GT edges of total length {gt_total}"
        )
    diameter = _diameter(gv)
    cost_del = -cv_del * diameter if cv_del < 0 else cv_del
    cost_ins = -cv_ins * diameter if cv_ins < 0 else cv_ins

    if preregister and len(pv) and len(gv):
        pv = _preregister(pv, gv, single_scale)
    if len(pv) and len(gv):
        dist = cdist(pv, gv)
        rows, cols = linear_sum_assignment(dist)
        translation = float(dist[rows, cols].sum())
    else:
        rows = cols = np.zeros(0, dtype=np.int64)
        translation = 0.0
    n_match = len(rows)
    total = translation + cost_del * (len(pv) - n_match) + cost_ins * (len(gv) - n_match)

    to_gt = np.full(len(pv), -1, dtype=np.int64)
    to_gt[rows] = cols
    pred_canon = canonical_edges(pe)
    kept = pred_canon[(to_gt[pred_canon] >= 0).all(axis=1)]
    relabelled = np.sort(to_gt[kept], axis=1)  # injective map: no new self-loops
    # membership of sorted pairs via one integer key per pair
    n_gt = max(len(gv), 1)
    pred_keys = relabelled[:, 0] * n_gt + relabelled[:, 1]
    gt_keys = gt_canon[:, 0] * n_gt + gt_canon[:, 1]
    extra = ~np.isin(pred_keys, gt_keys)
    missing = ~np.isin(gt_keys, pred_keys)
    extra_len = np.linalg.norm(pv[kept[extra, 0]] - pv[kept[extra, 1]], axis=1).sum()
    missing_len = np.linalg.norm(gv[gt_canon[missing, 0]] - gv[gt_canon[missing, 1]], axis=1).sum()
    total += ce * (extra_len + missing_len)
    return float(total / gt_total) if normalized else float(total)


# --------------------------------------------------------------------- corners, edges


def corner_prf(pred_vertices, gt_vertices, thresh: float) -> tuple[float, float, float]:
    """Corner precision, recall and F1 (§7.2.3).

    Vertices are matched one-to-one by the Hungarian algorithm on Euclidean distance;
    a matched pair is a true positive when its distance is <= ``thresh``.

    Parameters
    ----------
    pred_vertices
        (N, 3)
    gt_vertices
        (N', 3)
    thresh : float
        distance threshold

    Returns
    -------
    tuple[float, float, float]
        (precision = TP / N, recall = TP / N', F1); all 0 if either set is empty.
    """
    pv, _ = _check_wireframe(pred_vertices, np.zeros((0, 2)), "pred")
    gv, _ = _check_wireframe(gt_vertices, np.zeros((0, 2)), "gt")
    if len(pv) == 0 or len(gv) == 0:
        return 0.0, 0.0, 0.0
    dist = cdist(pv, gv)
    rows, cols = linear_sum_assignment(dist)
    tp = int((dist[rows, cols] <= thresh).sum())
    return _prf(tp, len(pv), len(gv))


def corner_f1(pred_vertices, gt_vertices, thresh: float) -> float:
    """Corner F1 of :func:`corner_prf` (§7.2.3); 0 if either set is empty."""
    return corner_prf(pred_vertices, gt_vertices, thresh)[2]


def _prf(tp: int, n_pred: int, n_gt: int) -> tuple[float, float, float]:
    precision = tp / n_pred if n_pred else 0.0
    recall = tp / n_gt if n_gt else 0.0
    denom = precision + recall
    return precision, recall, (2.0 * precision * recall / denom if denom > 0 else 0.0)


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances from points p (..., 3) to segments [a, b] (..., 3), broadcasting."""
    ab = b - a
    denom = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", p - a, ab) / np.where(denom > 0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def segment_hausdorff_matrix(seg_a: np.ndarray, seg_b: np.ndarray) -> np.ndarray:
    """Exact symmetric Hausdorff distances between segments.

    The distance to a segment is convex along another segment, so the directed
    Hausdorff distance from S to T is attained at an endpoint of S; the result is the max
    of the four endpoint-to-segment distances.

    Parameters
    ----------
    seg_a : np.ndarray
        (A, 2, 3) endpoints
    seg_b : np.ndarray
        (B, 2, 3)

    Returns
    -------
    np.ndarray
        (A, B) distances.
    """
    pa = seg_a[:, None, :, :]  # (A, 1, 2, 3)
    b0, b1 = seg_b[None, :, 0, :], seg_b[None, :, 1, :]
    a0, a1 = seg_a[:, None, 0, :], seg_a[:, None, 1, :]
    d_ab = _point_segment_distance(pa, b0[:, :, None, :], b1[:, :, None, :]).max(axis=-1)
    pb = seg_b[None, :, :, :]
    d_ba = _point_segment_distance(pb, a0[:, :, None, :], a1[:, :, None, :]).max(axis=-1)
    return np.maximum(d_ab, d_ba)


def edge_prf(pred_vertices, pred_edges, gt_vertices, gt_edges, thresh: float) -> tuple[float, float, float]:
    """Edge precision, recall and F1 (§7.2.3).

    Canonical edges are matched one-to-one by the Hungarian algorithm on the exact
    symmetric Hausdorff distance between segments (:func:`segment_hausdorff_matrix`); a
    matched pair is a true positive when that distance is <= ``thresh``.

    Parameters
    ----------
    pred_vertices
        (N, 3)
    pred_edges
        (M, 2)
    gt_vertices
        (N', 3)
    gt_edges
        (M', 2)
    thresh : float
        distance threshold.

    Returns
    -------
    tuple[float, float, float]
        (precision = TP / M, recall = TP / M', F1); all 0 if either edge set is empty.
    """
    pv, pe = _check_wireframe(pred_vertices, pred_edges, "pred")
    gv, ge = _check_wireframe(gt_vertices, gt_edges, "gt")
    pe, ge = canonical_edges(pe), canonical_edges(ge)
    if len(pe) == 0 or len(ge) == 0:
        return 0.0, 0.0, 0.0
    dist = segment_hausdorff_matrix(pv[pe], gv[ge])
    rows, cols = linear_sum_assignment(dist)
    tp = int((dist[rows, cols] <= thresh).sum())
    return _prf(tp, len(pe), len(ge))


def matched_pred_edges(pred_vertices, pred_edges, gt_vertices, gt_edges, thresh: float) -> np.ndarray:
    """(M,) bool: which predicted edge rows lie within ``thresh`` (segment Hausdorff) of some GT edge.

    Unlike :func:`edge_prf` this is not one-to-one: it says whether each predicted edge is
    geometrically right, for drawing a prediction in "correct" and "wrong" colours.
    """
    pv, pe = _check_wireframe(pred_vertices, pred_edges, "pred")
    gv, ge = _check_wireframe(gt_vertices, gt_edges, "gt")
    if len(pe) == 0 or len(ge) == 0:
        return np.zeros(len(pe), dtype=bool)
    return segment_hausdorff_matrix(pv[pe], gv[canonical_edges(ge)]).min(axis=1) <= thresh


# --------------------------------------------------------------- sampled-edge metrics


def sample_edges(vertices, edges, spacing: float) -> np.ndarray:
    """Points along every canonical edge, both endpoints included, evenly spaced at most
    ``spacing`` apart: an edge of length L gets ceil(L / spacing) + 1 points.

    Parameters
    ----------
    vertices
        (N, 3)
    edges
        (M, 2)
    spacing : float
        > 0

    Returns
    -------
    np.ndarray
        (P, 3) points; (0, 3) when there are no edges.
    """
    if not np.isfinite(spacing) or spacing <= 0:
        raise ValueError(f"spacing must be a positive finite number, got {spacing}")
    v, e = _check_wireframe(vertices, edges, "input")
    e = canonical_edges(e)
    if len(e) == 0:
        return np.zeros((0, 3))
    a, b = v[e[:, 0]], v[e[:, 1]]
    n = np.ceil(np.linalg.norm(b - a, axis=1) / spacing).astype(np.int64) + 1
    edge = np.repeat(np.arange(len(e)), n)
    k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    t = (k / (n[edge] - 1))[:, None]
    return a[edge] + t * (b[edge] - a[edge])


def _directed_chamfer(a: np.ndarray, b: np.ndarray, tree_b: cKDTree) -> float:
    return float(tree_b.query(a)[0].mean())


def edge_chamfer(
    pred_vertices,
    pred_edges,
    gt_vertices,
    gt_edges,
    *,
    assignment: str = "nn",
    spacing: float = 0.1,
) -> float:
    """Edge Chamfer Distance, Eq. (7.7), symmetrised: (d(A, B) + d(B, A)) / 2.

    A and B are points sampled along the edges (:func:`sample_edges`) and
    d(A, B) = inf over assignments π of mean_a ‖a − π(a)‖, with π constrained by
    ``assignment``:

    * ``"nn"``: π(a) = nearest neighbour of a in B (classical chamfer).
    * ``"mutual"``: only mutual nearest neighbours (a's nearest in B is b and b's
      nearest in A is a); the mean runs over the mutual pairs, so d(A, B) = d(B, A).
      The globally closest pair is always mutual, so the set is empty only through
      exact ties; then the minimum distance between the sets is returned.
    * ``"hungarian"``: a bijective matching (Earth Mover's Distance); for unequal sizes
      the rectangular assignment matches min(|A|, |B|) pairs and the mean runs over them.

    Parameters
    ----------
    pred_vertices
        (N, 3)
    pred_edges
        (M, 2)
    gt_vertices
        (N', 3)
    gt_edges
        (M', 2)
    assignment : str, optional
        ``"nn"``, ``"mutual"`` or ``"hungarian"``.
    spacing : float, optional
        sampling step along edges.

    Returns
    -------
    float
        Distance >= 0: 0 if both sides have no edges, +inf if exactly one side has none
        (worse than any finite value, so it stays a dissimilarity).

    Raises
    ------
    ValueError
        for ``"hungarian"`` if the cost matrix would exceed 25e6 entries
        (use a larger ``spacing``).
    """
    if assignment not in ("nn", "mutual", "hungarian"):
        raise ValueError(f"assignment must be 'nn', 'mutual' or 'hungarian', got {assignment!r}")
    pv, pe = _check_wireframe(pred_vertices, pred_edges, "pred")
    gv, ge = _check_wireframe(gt_vertices, gt_edges, "gt")
    a, b = sample_edges(pv, pe, spacing), sample_edges(gv, ge, spacing)
    if len(a) == 0 or len(b) == 0:
        return 0.0 if len(a) == len(b) else float("inf")
    if assignment == "hungarian":
        if len(a) * len(b) > _MAX_ASSIGNMENT_ENTRIES:
            raise ValueError(
                f"edge_chamfer(assignment='hungarian') would need a {len(a)} x {len(b)} cost "
                f"matrix (> {_MAX_ASSIGNMENT_ENTRIES} entries); use a larger spacing"
            )
        dist = cdist(a, b)
        rows, cols = linear_sum_assignment(dist)
        return float(dist[rows, cols].mean())  # the matching is the same both ways
    tree_a, tree_b = cKDTree(a), cKDTree(b)
    if assignment == "nn":
        return 0.5 * (_directed_chamfer(a, b, tree_b) + _directed_chamfer(b, a, tree_a))
    d_ab, nn_ab = tree_b.query(a)
    _, nn_ba = tree_a.query(b)
    mutual = nn_ba[nn_ab] == np.arange(len(a))
    if not mutual.any():
        return float(d_ab.min())
    return float(d_ab[mutual].mean())


def hausdorff_distance(pred_vertices, pred_edges, gt_vertices, gt_edges, *, spacing: float = 0.1) -> float:
    """Symmetric Hausdorff distance between points sampled along the edges (§7.2.3).

    max(max_a min_b ‖a − b‖, max_b min_a ‖a − b‖) over the samples of
    :func:`sample_edges`, by k-d tree queries. The sampling bounds the error by
    ``spacing / 2``.

    Parameters
    ----------
    pred_vertices
        (N, 3)
    pred_edges
        (M, 2)
    gt_vertices
        (N', 3)
    gt_edges
        (M', 2)
    spacing : float, optional
        sampling step along edges.

    Returns
    -------
    float
        Distance >= 0: 0 if both sides have no edges, +inf if exactly one side has none.
    """
    pv, pe = _check_wireframe(pred_vertices, pred_edges, "pred")
    gv, ge = _check_wireframe(gt_vertices, gt_edges, "gt")
    a, b = sample_edges(pv, pe, spacing), sample_edges(gv, ge, spacing)
    if len(a) == 0 or len(b) == 0:
        return 0.0 if len(a) == len(b) else float("inf")
    return float(max(cKDTree(b).query(a)[0].max(), cKDTree(a).query(b)[0].max()))


# --------------------------------------------------------------------------- spectral


def _laplacian_spectrum(vertices: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Eigenvalues of L = D − A, Eq. (7.9): A_ij = ‖V_i − V_j‖ for canonical edges."""
    e = canonical_edges(edges)
    n = len(vertices)
    w = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    lap = np.zeros((n, n))
    lap[e[:, 0], e[:, 1]] = -w
    lap[e[:, 1], e[:, 0]] = -w
    lap[np.diag_indices(n)] = -lap.sum(axis=1)
    return np.linalg.eigvalsh(lap)


def _w2_1d(x: np.ndarray, y: np.ndarray) -> float:
    """2-Wasserstein distance between the empirical distributions of x (n,) and y (m,),
    equal weights, as ∫_0^1 |F⁻¹(t) − G⁻¹(t)|² dt over the merged quantile grid."""
    x, y = np.sort(x), np.sort(y)
    n, m = len(x), len(y)
    grid = np.union1d(np.arange(1, n + 1) / n, np.arange(1, m + 1) / m)
    dt = np.diff(grid, prepend=0.0)
    mid = grid - dt / 2  # quantile functions are constant on each grid interval
    i = np.minimum((mid * n).astype(np.int64), n - 1)
    j = np.minimum((mid * m).astype(np.int64), m - 1)
    return float(np.sqrt(np.sum(dt * (x[i] - y[j]) ** 2)))


def spectral_distance(pred_vertices, pred_edges, gt_vertices, gt_edges) -> float:
    """Length-weighted spectral graph distance, Eqs. (7.8)–(7.9).

    SD = W2(λ(L_pred), λ(L_gt)), L = D − A the length-weighted Laplacian of the canonical
    undirected edges over all vertices (isolated vertices add zero eigenvalues), spectra
    by ``np.linalg.eigvalsh``, W2 between the eigenvalues as 1-D empirical distributions
    with equal weight per eigenvalue (sizes may differ).

    Parameters
    ----------
    pred_vertices
        (N, 3)
    pred_edges
        (M, 2)
    gt_vertices
        (N', 3)
    gt_edges
        (M', 2)

    Returns
    -------
    float
        Distance >= 0. A wireframe with no vertices has the spectrum {0} of a single
        isolated vertex (so two empty ones are at distance 0).
    """
    pv, pe = _check_wireframe(pred_vertices, pred_edges, "pred")
    gv, ge = _check_wireframe(gt_vertices, gt_edges, "gt")
    spectra = []
    for v, e in ((pv, pe), (gv, ge)):
        spectra.append(_laplacian_spectrum(v, e) if len(v) else np.zeros(1))
    return _w2_1d(*spectra)


# ------------------------------------------------------------------------------- sAP


def structured_ap(pred_vertices, pred_edges, gt_vertices, gt_edges, *, thresh: float, scores=None) -> float:
    """Structured average precision, sAP (§7.2.3, after L-CNN).

    Predicted edges are taken in decreasing ``scores`` (stable: equal scores keep the
    given order, the default). Following L-CNN's ``msTPFP``, the distance between a
    predicted and a GT edge is min over the two orientations of the sum of squared
    endpoint distances; each predicted edge picks its nearest GT edge and is a true
    positive iff that distance is <= ``thresh**2`` and the GT edge is not already matched
    (otherwise a false positive, even if another GT edge were within reach). AP is the
    area under the interpolated (monotone) precision-recall curve, VOC style, recall
    counted over the canonical GT edges.

    Predicted edges are used as given (duplicates are false positives), so that ``scores``
    align with ``pred_edges``; with tied scores the result depends on edge order.

    Parameters
    ----------
    pred_vertices
        (N, 3)
    pred_edges
        (M, 2)
    gt_vertices
        (N', 3)
    gt_edges
        (M', 2)
    thresh : float
        endpoint distance threshold (L2 over both endpoints).
    scores
        (M,) confidence of every predicted edge, or None.

    Returns
    -------
    float
        sAP in [0, 1]; 0 if either side has no edges.
    """
    pv, pe = _check_wireframe(pred_vertices, pred_edges, "pred")
    gv, ge = _check_wireframe(gt_vertices, gt_edges, "gt")
    ge = canonical_edges(ge)
    if scores is not None:
        scores = np.asarray(scores, dtype=np.float64).reshape(-1)
        if scores.shape != (len(pe),):
            raise ValueError(f"scores must have shape ({len(pe)},) like pred_edges, got {scores.shape}")
    if len(pe) == 0 or len(ge) == 0:
        return 0.0
    order = np.argsort(-scores, kind="stable") if scores is not None else np.arange(len(pe))
    p, g = pv[pe[order]], gv[ge]  # (M, 2, 3), (M', 2, 3)
    sq = ((p[:, None, :, None, :] - g[None, :, None, :, :]) ** 2).sum(-1)  # (M, M', 2, 2)
    diff = np.minimum(sq[:, :, 0, 0] + sq[:, :, 1, 1], sq[:, :, 0, 1] + sq[:, :, 1, 0])
    choice = diff.argmin(axis=1)
    hit_dist = diff[np.arange(len(p)), choice]
    tp = np.zeros(len(p))
    matched = np.zeros(len(g), dtype=bool)
    for i in np.nonzero(hit_dist <= thresh**2)[0]:  # sequential by nature: first come first served
        if not matched[choice[i]]:
            matched[choice[i]] = True
            tp[i] = 1.0
    tp_cum = np.cumsum(tp)
    recall = tp_cum / len(g)
    precision = tp_cum / np.arange(1, len(p) + 1)
    recall = np.concatenate([[0.0], recall, [1.0]])
    precision = np.concatenate([[0.0], precision, [0.0]])
    precision = np.maximum.accumulate(precision[::-1])[::-1]
    step = np.nonzero(recall[1:] != recall[:-1])[0]
    return float(np.sum((recall[step + 1] - recall[step]) * precision[step + 1]))


# ------------------------------------------------------------------------------- HSS


class HSSResult(NamedTuple):
    """S23DR-2025 hybrid structure score and its two parts."""

    hss: float
    corner_f1: float
    edge_iou: float


def hss(
    pred_vertices,
    pred_edges,
    gt_vertices,
    gt_edges,
    vert_thresh: float = 0.5,
    edge_thresh: float = 0.5,
    *,
    iou_method: str = "mesh",
) -> HSSResult:
    """Hybrid Structure Score of S23DR-2025: harmonic mean of corner F1 and edge IoU.

    corner F1 at ``vert_thresh`` (:func:`corner_f1`) and edge IoU with prism radius
    ``edge_thresh`` (:func:`edge_iou`, by ``iou_method``; the reference uses the mesh),
    each clipped to [0, 1]; hss = 2 F1 IoU / (F1 + IoU), 0 if both are 0.

    Parameters
    ----------
    pred_vertices
        (N, 3)
    pred_edges
        (M, 2)
    gt_vertices
        (N', 3)
    gt_edges
        (M', 2)
    vert_thresh : float, optional
        corner distance threshold.
    edge_thresh : float, optional
        prism radius of the IoU.
    iou_method : str, optional
        ``"mesh"``, ``"voxel"`` or ``"points"``.

    Returns
    -------
    HSSResult
        HSSResult(hss, corner_f1, edge_iou).
    """
    f1 = float(np.clip(corner_f1(pred_vertices, gt_vertices, vert_thresh), 0.0, 1.0))
    iou = float(np.clip(edge_iou(pred_vertices, pred_edges, gt_vertices, gt_edges, edge_thresh, iou_method), 0.0, 1.0))
    score = 2.0 * f1 * iou / (f1 + iou) if f1 + iou > 0 else 0.0
    return HSSResult(hss=score, corner_f1=f1, edge_iou=iou)


# -------------------------------------------------------------------------- registry


@dataclass(frozen=True)
class MetricSpec:
    """One metric for uniform evaluation: ``fn(pred, gt) -> float`` on Wireframes."""

    name: str
    fn: Callable[[Wireframe, Wireframe], float]
    higher_is_better: bool
    description: str


def standard_metrics(
    *,
    vert_thresh: float = 0.5,
    edge_thresh: float = 0.5,
    iou_radius: float = 0.5,
    spacing: float = 0.1,
    iou_method: str = "points",
) -> dict[str, MetricSpec]:
    """Every metric of §7.2.3 with fixed parameters, keyed by name.

    ``vert_thresh`` is the corner threshold (corner F1, sAP endpoint threshold, HSS),
    ``edge_thresh`` the edge Hausdorff threshold of edge F1, ``iou_radius`` the prism
    radius of edge IoU and HSS, ``spacing`` the sampling step of the chamfer and
    Hausdorff distances, and ``iou_method`` the IoU approximation (the fast ``"points"``
    by default: the mesh one is too slow for thousands of pairs).

    Returns
    -------
    dict[str, MetricSpec]
        {name: MetricSpec} for corner_f1, edge_f1, wed, edge_chamfer_nn,
        edge_chamfer_mutual, edge_chamfer_hungarian, spectral, hausdorff, sap, edge_iou,
        hss.
    """
    if iou_method not in IOU_METHODS:
        raise ValueError(f"iou_method must be one of {IOU_METHODS}, got {iou_method!r}")

    def chamfer(kind: str) -> Callable[[Wireframe, Wireframe], float]:
        return lambda p, g: edge_chamfer(p.vertices, p.edges, g.vertices, g.edges, assignment=kind, spacing=spacing)

    specs = [
        MetricSpec(
            "corner_f1",
            lambda p, g: corner_f1(p.vertices, g.vertices, vert_thresh),
            True,
            f"corner F1, Hungarian matching, threshold {vert_thresh}",
        ),
        MetricSpec(
            "edge_f1",
            lambda p, g: edge_prf(p.vertices, p.edges, g.vertices, g.edges, edge_thresh)[2],
            True,
            f"edge F1, Hungarian matching on segment Hausdorff distance, threshold {edge_thresh}",
        ),
        MetricSpec(
            "wed",
            lambda p, g: wed(p.vertices, p.edges, g.vertices, g.edges),
            False,
            "wireframe edit distance, S23DR-2024 defaults (preregistered, normalised)",
        ),
        MetricSpec("edge_chamfer_nn", chamfer("nn"), False, f"edge chamfer, nearest neighbour, spacing {spacing}"),
        MetricSpec(
            "edge_chamfer_mutual", chamfer("mutual"), False, f"edge chamfer, mutual nearest neighbours, spacing {spacing}"
        ),
        MetricSpec(
            "edge_chamfer_hungarian", chamfer("hungarian"), False, f"edge chamfer, bijective (EMD), spacing {spacing}"
        ),
        MetricSpec(
            "spectral",
            lambda p, g: spectral_distance(p.vertices, p.edges, g.vertices, g.edges),
            False,
            "W2 between length-weighted Laplacian spectra",
        ),
        MetricSpec(
            "hausdorff",
            lambda p, g: hausdorff_distance(p.vertices, p.edges, g.vertices, g.edges, spacing=spacing),
            False,
            f"symmetric Hausdorff of edge samples, spacing {spacing}",
        ),
        MetricSpec(
            "sap",
            lambda p, g: structured_ap(p.vertices, p.edges, g.vertices, g.edges, thresh=vert_thresh),
            True,
            f"structured AP, endpoint threshold {vert_thresh}, edges in given order",
        ),
        MetricSpec(
            "edge_iou",
            lambda p, g: edge_iou(p.vertices, p.edges, g.vertices, g.edges, iou_radius, iou_method),
            True,
            f"IoU of hexagonal prisms of radius {iou_radius} ({iou_method})",
        ),
        MetricSpec(
            "hss",
            lambda p, g: hss(
                p.vertices, p.edges, g.vertices, g.edges, vert_thresh, iou_radius, iou_method=iou_method
            ).hss,
            True,
            f"harmonic mean of corner F1 ({vert_thresh}) and edge IoU ({iou_radius}, {iou_method})",
        ),
    ]
    return {s.name: s for s in specs}
