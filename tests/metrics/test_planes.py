"""Tests of semstruct.metrics.planes on hand-made id maps and brute-force references."""

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from semstruct.metrics.planes import chamfer_distance, mask_iou, match_masks, plane_precision_recall

# A 4×6 image: plane 1 left half, plane 2 right half, bottom row non-planar.
GT = np.array(
    [
        [1, 1, 1, 2, 2, 2],
        [1, 1, 1, 2, 2, 2],
        [1, 1, 1, 2, 2, 2],
        [0, 0, 0, 0, 0, 0],
    ]
)
GT_PLANES = np.array([[1.0, 0, 0, 2.0], [0, 1.0, 0, 3.0]])


def test_match_masks_against_loop():
    rng = np.random.default_rng(0)
    gt, pred = rng.random((4, 8, 9)) < 0.4, rng.random((6, 8, 9)) < 0.3
    rows, cols, iou = match_masks(gt, pred)
    ref = np.array([[np.sum(g & p) / np.sum(g | p) for p in pred] for g in gt])
    np.testing.assert_allclose(iou, ref)
    assert len(rows) == 4 and len(set(cols)) == 4
    # Hungarian optimum: no single swap with an unused column improves the total.
    total = iou[rows, cols].sum()
    for r in range(4):
        for c in set(range(6)) - set(cols):
            trial = cols.copy()
            trial[r] = c
            assert iou[rows, trial].sum() <= total + 1e-12


def test_match_masks_empty():
    rows, cols, iou = match_masks(np.zeros((0, 5), bool), np.ones((2, 5), bool))
    assert rows.size == cols.size == 0 and iou.shape == (0, 2)


def test_perfect_prediction():
    pred = np.where(GT == 1, 7, np.where(GT == 2, 3, 0))  # ids permuted
    pred_planes = np.zeros((7, 4))
    pred_planes[6], pred_planes[2] = GT_PLANES[0], GT_PLANES[1]
    assert mask_iou(GT, pred) == 1.0
    r = plane_precision_recall(GT, pred, GT_PLANES, pred_planes)
    assert r == {"precision": 1.0, "recall": 1.0, "tp": 2, "n_pred": 2, "n_gt": 2}


def test_split_plane():
    pred = GT.copy()
    pred[:, 5] = np.where(GT[:, 5] == 2, 3, 0)  # plane 2 split into 6 + 3 pixels
    pred_planes = np.vstack([GT_PLANES, GT_PLANES[1]])
    assert mask_iou(GT, pred) == pytest.approx((1.0 + 6 / 9) / 2)
    r = plane_precision_recall(GT, pred, GT_PLANES, pred_planes)
    assert r["tp"] == 2 and r["recall"] == 1.0 and r["precision"] == pytest.approx(2 / 3)
    strict = plane_precision_recall(GT, pred, GT_PLANES, pred_planes, iou_thresh=0.7)
    assert strict["tp"] == 1


def test_label_zero_is_ignored_but_counts_in_union():
    pred = GT.copy()
    pred[3, :3] = 1  # plane 1 leaks into the non-planar row
    assert mask_iou(GT, pred) == pytest.approx((9 / 12 + 1.0) / 2)


def test_wrong_normal_or_offset_is_not_tp():
    tilted = GT_PLANES.copy()
    angle = np.radians(15)
    tilted[0, :3] = [np.cos(angle), np.sin(angle), 0]
    assert plane_precision_recall(GT, GT, GT_PLANES, tilted)["tp"] == 1
    slight = GT_PLANES.copy()
    slight[0, :3] = [np.cos(np.radians(5)), np.sin(np.radians(5)), 0]
    assert plane_precision_recall(GT, GT, GT_PLANES, slight)["tp"] == 2
    flipped = GT_PLANES.copy()
    flipped[0, :3] *= -1  # opposite orientation is a different plane under d >= 0
    assert plane_precision_recall(GT, GT, GT_PLANES, flipped)["tp"] == 1
    shifted = GT_PLANES + [0, 0, 0, 0.2]
    assert plane_precision_recall(GT, GT, GT_PLANES, shifted)["tp"] == 0
    assert plane_precision_recall(GT, GT, GT_PLANES, shifted, offset=0.3)["tp"] == 2


def test_per_point_ids_and_empty_prediction():
    gt, pred = GT.reshape(-1), np.zeros(GT.size, int)
    assert mask_iou(gt, pred) == 0.0
    r = plane_precision_recall(gt, pred, GT_PLANES, np.zeros((0, 4)))
    assert r["recall"] == 0.0 and np.isnan(r["precision"]) and r["n_gt"] == 2
    assert np.isnan(mask_iou(pred, gt))
    with pytest.raises(ValueError):
        plane_precision_recall(GT, GT, GT_PLANES[:1], GT_PLANES)


def test_chamfer_against_cdist():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(200, 3)), rng.normal(size=(120, 3)) + 0.5
    d = cdist(a, b)
    assert chamfer_distance(a, b) == pytest.approx((d.min(1).mean() + d.min(0).mean()) / 2)
    assert chamfer_distance(a, a) == 0.0
    assert chamfer_distance(a, np.zeros((0, 3))) == np.inf
