"""Tests of semstruct.metrics.segmentation against sklearn, skimage and loop definitions."""

import numpy as np
import pytest
from scipy.spatial.distance import cdist
from skimage.metrics import variation_of_information
from sklearn.metrics import rand_score

from semstruct.metrics.segmentation import contingency_table, plane_segmentation_metrics, transfer_labels


def covering_loop(a, b):
    """Covering of segmentation a by b, from its definition: Σ_r |r|/N max_r' IoU(r, r')."""
    total = 0.0
    for r in np.unique(a):
        in_r = a == r
        best = max(np.sum(in_r & (b == s)) / np.sum(in_r | (b == s)) for s in np.unique(b))
        total += in_r.sum() / a.size * best
    return total


def labelings(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(50, 3000))
    gt = rng.integers(0, rng.integers(2, 30), n)
    # A noisy relabelled copy with a different number of labels, some negative/large ids.
    pred = np.where(rng.random(n) < 0.7, gt * 3 - 5, rng.integers(-2, rng.integers(1, 50), n))
    return gt, pred


@pytest.mark.parametrize("seed", range(8))
def test_against_references(seed):
    gt, pred = labelings(seed)
    m = plane_segmentation_metrics(gt, pred)
    # skimage rejects negative ids; relabelling to 0..K-1 leaves VOI unchanged.
    pred_nonneg = np.unique(pred, return_inverse=True)[1]
    assert m["voi"] == pytest.approx(variation_of_information(gt, pred_nonneg).sum(), abs=1e-9)
    assert m["ri"] == pytest.approx(rand_score(gt, pred), abs=1e-9)
    assert m["sc"] == pytest.approx(0.5 * (covering_loop(gt, pred) + covering_loop(pred, gt)), abs=1e-12)


def test_uniform_random_labels_with_zero():
    rng = np.random.default_rng(10)
    gt, pred = rng.integers(0, 40, 20_000), rng.integers(0, 60, 20_000)
    m = plane_segmentation_metrics(gt, pred)
    assert m["voi"] == pytest.approx(variation_of_information(gt, pred).sum(), abs=1e-9)
    assert m["ri"] == pytest.approx(rand_score(gt, pred), abs=1e-9)


def test_relabelled_permutation_is_perfect():
    rng = np.random.default_rng(11)
    gt = rng.integers(0, 12, 5000)
    perm = rng.permutation(12) * 7 + 100  # no label 0 in the prediction
    m = plane_segmentation_metrics(gt, perm[gt])
    assert m["voi"] == pytest.approx(0.0, abs=1e-12)
    assert m["ri"] == 1.0 and m["sc"] == pytest.approx(1.0)


def test_label_zero_is_an_ordinary_cluster():
    gt = np.array([0, 0, 0, 1, 1, 2])
    a = plane_segmentation_metrics(gt, gt)
    b = plane_segmentation_metrics(gt + 5, gt + 9)
    assert a == b and a["sc"] == 1.0


def test_sc_without_label_zero_uses_each_regions_own_iou():
    # GT {1,1,2,2}, pred {1,1,1,2}: IoU(g1,p1)=2/3, IoU(g2,p1)=1/3, IoU(g2,p2)=1/2.
    gt, pred = np.array([1, 1, 2, 2]), np.array([1, 1, 1, 2])
    gt_cover = (2 * 2 / 3 + 2 * 1 / 2) / 4
    pred_cover = (3 * 2 / 3 + 1 * 1 / 2) / 4
    assert plane_segmentation_metrics(gt, pred)["sc"] == pytest.approx((gt_cover + pred_cover) / 2)


def test_tiny_and_invalid_inputs():
    assert plane_segmentation_metrics([3], [7]) == {"voi": 0.0, "ri": 1.0, "sc": 1.0}
    with pytest.raises(ValueError):
        plane_segmentation_metrics([], [])
    with pytest.raises(ValueError):
        plane_segmentation_metrics([1, 2], [1])


def test_contingency_table_counts():
    t = contingency_table(np.array([[5, 5], [-1, 5]]), np.array([[0, 2], [2, 2]]))
    np.testing.assert_array_equal(t, [[0, 1], [1, 2]])  # rows -1, 5; columns 0, 2


def test_transfer_labels_against_brute_force():
    rng = np.random.default_rng(12)
    gt_v, pred_v = rng.uniform(0, 1, (400, 3)), rng.uniform(0, 1, (150, 3))
    labels = rng.integers(0, 1000, 150)
    ours = transfer_labels(gt_v, pred_v, labels)
    np.testing.assert_array_equal(ours, labels[cdist(gt_v, pred_v).argmin(axis=1)])
    assert ours.dtype == labels.dtype


def test_transfer_labels_empty():
    out = transfer_labels(np.ones((5, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.int32))
    np.testing.assert_array_equal(out, np.zeros(5))
    assert transfer_labels(np.zeros((0, 3)), np.ones((2, 3)), [1, 2]).shape == (0,)


def test_small_integer_dtypes_do_not_wrap():
    rng = np.random.default_rng(13)
    gt = rng.integers(-100, 101, 3000).astype(np.int8)
    pred = rng.integers(0, 255, 3000).astype(np.uint8)
    wide = plane_segmentation_metrics(gt.astype(np.int64), pred.astype(np.int64))
    assert plane_segmentation_metrics(gt, pred) == wide
    assert wide["ri"] == pytest.approx(rand_score(gt, pred), abs=1e-9)
