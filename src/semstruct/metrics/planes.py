"""Plane-level metrics of §7.1.2.4 (Table 7.1): single-view mask IoU, plane precision and
recall, and the Chamfer distance of reconstructed plane geometry.

Planes are matched one-to-one by the Hungarian algorithm on their mask IoU
(``scipy.optimize.linear_sum_assignment`` on −IoU). Plane parameters are rows
``(nx, ny, nz, d)`` of the plane n·x − d = 0 with unit normal n and offset d ≥ 0
(§3.3.5, Eq. (3.7): a plane and its negated vector are the same plane, and d ≥ 0 fixes
which one is stored), so normals are compared as given, without flipping.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

__all__ = ["match_masks", "mask_iou", "plane_precision_recall", "chamfer_distance"]


def _hungarian(iou: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if iou.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    rows, cols = linear_sum_assignment(-iou)
    return rows.astype(np.int64), cols.astype(np.int64)


def match_masks(gt_masks: np.ndarray, pred_masks: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One-to-one matching of GT and predicted plane masks maximising the total IoU.

    Parameters
    ----------
    gt_masks : (G, H, W) or (G, N) bool array
    pred_masks : (P, H, W) or (P, N) bool array, same trailing shape as ``gt_masks``

    Returns
    -------
    rows : (K,) int array of GT indices, K = min(G, P)
    cols : (K,) int array of the predicted indices matched to ``rows``
    iou : (G, P) float array of all pairwise IoUs (0 where the union is empty)

    Matched pairs may have IoU 0 (Hungarian assigns as many pairs as possible); callers
    that need overlap threshold ``iou[rows, cols]``.
    """
    gt = np.asarray(gt_masks, dtype=bool)
    pred = np.asarray(pred_masks, dtype=bool)
    if gt.shape[1:] != pred.shape[1:]:
        raise ValueError(f"mask shapes differ: {gt.shape[1:]} vs {pred.shape[1:]}")
    n = int(np.prod(gt.shape[1:]))
    gt = gt.reshape(len(gt), n).astype(np.float64)
    pred = pred.reshape(len(pred), n).astype(np.float64)
    inter = gt @ pred.T
    union = gt.sum(axis=1)[:, None] + pred.sum(axis=1)[None, :] - inter
    iou = np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)
    rows, cols = _hungarian(iou)
    return rows, cols, iou


def _id_iou(gt_ids: np.ndarray, pred_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(GT ids present, predicted ids present, (G, P) IoU) of the non-zero ids of two id
    maps, from one contingency table (the masks of an id map are disjoint)."""
    gt = np.asarray(gt_ids).reshape(-1)
    pred = np.asarray(pred_ids).reshape(-1)
    if gt.shape != pred.shape:
        raise ValueError(f"gt_ids and pred_ids differ in size: {gt.size} vs {pred.size}")
    g_uniq, g_inv = np.unique(gt, return_inverse=True)
    p_uniq, p_inv = np.unique(pred, return_inverse=True)
    table = np.bincount(g_inv.reshape(-1) * len(p_uniq) + p_inv.reshape(-1), minlength=len(g_uniq) * len(p_uniq))
    table = table.reshape(len(g_uniq), len(p_uniq))
    # Sizes include pixels the other map labels 0, so the union is the full mask union.
    union = table.sum(axis=1)[:, None] + table.sum(axis=0)[None, :] - table
    keep_g, keep_p = g_uniq != 0, p_uniq != 0
    iou = (table / union)[np.ix_(keep_g, keep_p)]
    return g_uniq[keep_g], p_uniq[keep_p], iou


def mask_iou(gt_ids: np.ndarray, pred_ids: np.ndarray) -> float:
    """Mean over GT planes of the IoU with their Hungarian-matched predicted plane
    (Table 7.1, "Single View IoU").

    Parameters
    ----------
    gt_ids, pred_ids : integer arrays of the same shape, (H, W) id maps or (N,) per point
        Plane id per pixel; 0 marks non-planar pixels, which belong to no plane (they
        enlarge no mask) and are not a plane to be matched.

    Returns
    -------
    float in [0, 1]; a GT plane left unmatched (more GT than predicted planes) counts 0.
    NaN when the GT map has no plane (average such images with ``np.nanmean`` or skip them).
    """
    g_ids, _, iou = _id_iou(gt_ids, pred_ids)
    if len(g_ids) == 0:
        return float("nan")
    rows, cols = _hungarian(iou)
    return float(iou[rows, cols].sum() / len(g_ids))


def _unit(normals: np.ndarray) -> np.ndarray:
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def plane_precision_recall(
    gt_ids: np.ndarray,
    pred_ids: np.ndarray,
    gt_planes: np.ndarray,
    pred_planes: np.ndarray,
    *,
    iou_thresh: float = 0.5,
    normal_deg: float = 10.0,
    offset: float = 0.1,
) -> dict[str, float]:
    """Plane detection precision and recall (Table 7.1, "Sparse View Precision/Recall").

    Planes are matched one-to-one by Hungarian on mask IoU; a matched predicted plane is a
    true positive when its IoU ≥ ``iou_thresh``, the angle between the normals is
    < ``normal_deg`` degrees and the offsets differ by < ``offset`` metres.

    Parameters
    ----------
    gt_ids, pred_ids : integer arrays of the same shape (id maps (H, W) or per point (N,))
        Id k ≥ 1 is the plane in row k − 1 of the corresponding parameter array; 0 is
        non-planar. Only ids that occur count as planes.
    gt_planes : (G, 4) float array of ``(nx, ny, nz, d)``, n·x = d, d ≥ 0
    pred_planes : (P, 4) float array, same convention
        Normals are normalised here; they are compared without flipping because the d ≥ 0
        convention fixes their orientation (planes through the origin, d = 0, keep an
        ambiguous sign).
    iou_thresh, normal_deg, offset : float
        Thresholds (IoU, degrees, metres).

    Returns
    -------
    dict
        ``precision`` = tp / predicted planes, ``recall`` = tp / GT planes (NaN for a zero
        denominator), ``tp``, ``n_pred``, ``n_gt`` (counts, for dataset-level sums).
    """
    g_ids, p_ids, iou = _id_iou(gt_ids, pred_ids)
    gt_planes = np.asarray(gt_planes, dtype=np.float64).reshape(-1, 4)
    pred_planes = np.asarray(pred_planes, dtype=np.float64).reshape(-1, 4)
    if len(g_ids) and (g_ids.min() < 1 or g_ids.max() > len(gt_planes)):
        raise ValueError(f"gt ids must lie in 1..{len(gt_planes)} (0 = non-planar), got {g_ids.min()}..{g_ids.max()}")
    if len(p_ids) and (p_ids.min() < 1 or p_ids.max() > len(pred_planes)):
        raise ValueError(f"pred ids must lie in 1..{len(pred_planes)} (0 = non-planar), got {p_ids.min()}..{p_ids.max()}")
    rows, cols = _hungarian(iou)
    g = gt_planes[g_ids[rows] - 1]
    p = pred_planes[p_ids[cols] - 1]
    cos = np.clip(np.sum(_unit(g[:, :3]) * _unit(p[:, :3]), axis=1), -1.0, 1.0)
    correct = (
        (iou[rows, cols] >= iou_thresh)
        & (np.degrees(np.arccos(cos)) < normal_deg)
        & (np.abs(g[:, 3] - p[:, 3]) < offset)
    )
    tp = int(correct.sum())
    n_gt, n_pred = len(g_ids), len(p_ids)
    return {
        "precision": tp / n_pred if n_pred else float("nan"),
        "recall": tp / n_gt if n_gt else float("nan"),
        "tp": tp,
        "n_pred": n_pred,
        "n_gt": n_gt,
    }


def chamfer_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric mean Chamfer distance (Table 7.1, "Monocular Video Chamfer Distance"):
    (mean over a of the distance to the nearest b + mean over b of the distance to the
    nearest a) / 2, with Euclidean (not squared) distances.

    Parameters
    ----------
    a : (N, 3) float array
    b : (M, 3) float array

    Returns
    -------
    float; inf when either set is empty.
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 3)
    if len(a) == 0 or len(b) == 0:
        return float("inf")
    return 0.5 * float(cKDTree(b).query(a, k=1)[0].mean() + cKDTree(a).query(b, k=1)[0].mean())
