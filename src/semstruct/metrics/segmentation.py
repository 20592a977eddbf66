"""Plane instance segmentation metrics of §2.4.4 and §3.4.1 (Tables 2.2, 3.2, 3.3):
variation of information (VOI), Rand index (RI) and segmentation covering (SC), with the
label transfer PlanarRecon uses to compare meshes with different vertices.

Conventions of PlanarRecon's ``tools/eval3d_instance.py`` (the peers of these tables):

* every GT mesh vertex takes the label of its nearest predicted vertex, with no distance
  cut-off (:func:`transfer_labels`);
* ``ri = sklearn.metrics.rand_score(gt, pred)`` (unadjusted);
* ``voi = sum(skimage.metrics.variation_of_information(gt, pred))`` = H(GT|P) + H(P|GT)
  in bits;
* ``sc = compute_sc(gt, pred)`` of its ``segm_cover_utils.py``: the mean of the covering
  of GT by the prediction and of the prediction by GT (below);
* label 0 (non-planar) is an ordinary cluster in all three.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["contingency_table", "plane_segmentation_metrics", "transfer_labels"]


def _compact(labels: np.ndarray) -> tuple[np.ndarray, int]:
    """Map arbitrary integer labels to 0..K-1 (sorted order); returns (ids, K)."""
    if labels.dtype.kind in "iu" and labels.size:
        lo, hi = int(labels.min()), int(labels.max())
        # A bincount over the label range is O(N + range) and avoids np.unique's sort,
        # which alone would take most of the time budget at 200k labels.
        if hi - lo <= 4 * labels.size:
            shifted = labels.astype(np.int64) - lo
            present = np.bincount(shifted, minlength=hi - lo + 1) > 0
            remap = np.cumsum(present) - 1
            return remap[shifted], int(present.sum())
    uniq, inverse = np.unique(labels, return_inverse=True)
    return inverse.reshape(-1), len(uniq)


def contingency_table(gt_labels: np.ndarray, pred_labels: np.ndarray) -> np.ndarray:
    """Counts ``n[i, j]`` of elements with the i-th GT label and the j-th predicted label.

    Parameters
    ----------
    gt_labels, pred_labels : integer arrays of the same shape (any shape, flattened)

    Returns
    -------
    (G, P) int64 array; rows and columns follow the sorted distinct labels present, so
    every row and column has a positive sum.
    """
    gt = np.asarray(gt_labels).reshape(-1)
    pred = np.asarray(pred_labels).reshape(-1)
    if gt.shape != pred.shape:
        raise ValueError(f"gt_labels and pred_labels differ in size: {gt.size} vs {pred.size}")
    gi, n_gt = _compact(gt)
    pi, n_pred = _compact(pred)
    flat = np.bincount(gi * n_pred + pi, minlength=n_gt * n_pred)
    return flat.reshape(n_gt, n_pred).astype(np.int64, copy=False)


def _entropy_bits(counts: np.ndarray, total: int) -> float:
    p = counts[counts > 0] / total
    return float(-(p * np.log2(p)).sum())


def plane_segmentation_metrics(gt_labels: np.ndarray, pred_labels: np.ndarray) -> dict[str, float]:
    """VOI, RI and SC between two labelings of the same elements (§2.4.4, §3.4.1).

    Parameters
    ----------
    gt_labels, pred_labels : integer arrays of the same shape, non-empty
        Plane ids per element (mesh vertex or pixel); any integers, label 0 included as
        an ordinary cluster.

    Returns
    -------
    dict with float values
        ``voi`` = H(GT|P) + H(P|GT) in bits (lower is better; equals the sum of the two
        outputs of ``skimage.metrics.variation_of_information``);
        ``ri`` = fraction of element pairs on which the two labelings agree (same/different
        cluster), 1.0 for fewer than two elements (as ``sklearn.metrics.rand_score``);
        ``sc`` = ½ [Σ_g |g|/N · max_p IoU(g, p) + Σ_p |p|/N · max_g IoU(p, g)], the mean
        of the covering of GT by the prediction and of the prediction by GT, which is what
        PlanarRecon's ``compute_sc`` reports.

    Notes
    -----
    All three come from one contingency table. PlanarRecon's ``compute_sc`` takes the
    best-match IoU by position in a table whose first row/column belongs to label 0 even
    when no element has label 0; then every covering weight is paired with the IoU of the
    previous label (and the last label's IoU is dropped). Here each region is paired with
    its own IoU, the intended computation; the two agree whenever both labelings contain
    label 0 (the usual case: non-planar vertices).
    """
    table = contingency_table(gt_labels, pred_labels)
    n = int(table.sum())
    if n == 0:
        raise ValueError("plane_segmentation_metrics needs at least one labelled element")
    rows = table.sum(axis=1)
    cols = table.sum(axis=0)
    nz = table[table > 0]

    h_joint = _entropy_bits(nz, n)
    voi = 2.0 * h_joint - _entropy_bits(rows, n) - _entropy_bits(cols, n)

    # Pair counts in exact int64: N² ≤ 9e18 holds for N up to 3e9 elements.
    pairs_total = n * (n - 1) // 2
    same_both = int((nz * (nz - 1) // 2).sum())
    same_gt = int((rows * (rows - 1) // 2).sum())
    same_pred = int((cols * (cols - 1) // 2).sum())
    agree = pairs_total + 2 * same_both - same_gt - same_pred
    ri = 1.0 if pairs_total == 0 else agree / pairs_total

    iou = table / (rows[:, None] + cols[None, :] - table)
    sc_gt = float(rows @ iou.max(axis=1)) / n
    sc_pred = float(cols @ iou.max(axis=0)) / n
    # VOI can come out as -1e-16 for identical partitions through rounding.
    return {"voi": max(voi, 0.0), "ri": float(ri), "sc": 0.5 * (sc_gt + sc_pred)}


def transfer_labels(gt_vertices: np.ndarray, pred_vertices: np.ndarray, pred_labels: np.ndarray) -> np.ndarray:
    """Label every GT vertex with the label of its nearest predicted vertex (§2.4.4).

    PlanarRecon's 3D evaluation (``project_to_mesh`` with ``dist_thresh=None``): no
    distance cut-off, so far-away GT vertices still take the nearest predicted label.
    Unlike that code, labels keep their integer dtype (it casts them to uint8, which wraps
    ids above 255) and an empty prediction gives one label per GT vertex.

    Parameters
    ----------
    gt_vertices : (V, 3) float array
    pred_vertices : (U, 3) float array
    pred_labels : (U,) integer array

    Returns
    -------
    (V,) array of ``pred_labels``' dtype; all 0 when U = 0. Ties in distance go to the
    neighbour cKDTree returns first.
    """
    gt_v = np.asarray(gt_vertices, dtype=np.float64).reshape(-1, 3)
    pred_v = np.asarray(pred_vertices, dtype=np.float64).reshape(-1, 3)
    labels = np.asarray(pred_labels).reshape(-1)
    if len(labels) != len(pred_v):
        raise ValueError(f"{len(pred_v)} predicted vertices but {len(labels)} labels")
    if len(pred_v) == 0:
        return np.zeros(len(gt_v), dtype=labels.dtype)
    if len(gt_v) == 0:
        return labels[:0].copy()
    return labels[cKDTree(pred_v).query(gt_v, k=1)[1]]
