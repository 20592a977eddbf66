"""Tests of semstruct.metrics.geometry against brute-force computations."""

import numpy as np
import pytest
import trimesh
from scipy.spatial.distance import cdist

from semstruct.geometry.plane_voxels import voxel_down_sample
from semstruct.metrics.geometry import geometry_metrics, mesh_geometry_metrics


def brute_metrics(pred, gt, threshold):
    d = cdist(pred, gt)
    d_pg, d_gp = d.min(axis=1), d.min(axis=0)
    p, r = np.mean(d_pg < threshold), np.mean(d_gp < threshold)
    return {"acc": d_pg.mean(), "comp": d_gp.mean(), "prec": p, "recall": r, "fscore": 2 * p * r / (p + r) if p + r else 0.0}


def brute_voxel_mean(points, voxel):
    """One point per voxel of the grid anchored at min - voxel/2, by a Python dict."""
    origin = points.min(axis=0) - voxel / 2
    groups = {}
    for p in points:
        groups.setdefault(tuple(int(np.floor(c)) for c in (p - origin) / voxel), []).append(p)
    return np.array([np.mean(v, axis=0) for v in groups.values()])


def sort_rows(a):
    return a[np.lexsort(a.T[::-1])]


def test_matches_cdist_without_down_sampling():
    rng = np.random.default_rng(0)
    pred, gt = rng.uniform(0, 1, (300, 3)), rng.uniform(0, 1, (250, 3))
    for threshold in (0.05, 0.1, 0.2):
        ours = geometry_metrics(pred, gt, threshold=threshold, down_sample=None)
        ref = brute_metrics(pred, gt, threshold)
        for k, v in ref.items():
            assert ours[k] == pytest.approx(v, abs=1e-12), k
    assert 0 < geometry_metrics(pred, gt, threshold=0.05, down_sample=None)["prec"] < 1


def test_voxel_down_sample_matches_brute_force():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.3, 0.5, (2000, 3))
    ours = voxel_down_sample(pts, 0.1)
    ref = brute_voxel_mean(pts, 0.1)
    assert ours.shape == ref.shape
    np.testing.assert_allclose(sort_rows(ours), sort_rows(ref), atol=1e-12)


def test_down_sampling_is_applied_to_both_clouds():
    rng = np.random.default_rng(2)
    pred, gt = rng.uniform(0, 1, (3000, 3)), rng.uniform(0, 1, (3000, 3))
    ours = geometry_metrics(pred, gt, threshold=0.05, down_sample=0.1)
    ref = brute_metrics(brute_voxel_mean(pred, 0.1), brute_voxel_mean(gt, 0.1), 0.05)
    for k, v in ref.items():
        assert ours[k] == pytest.approx(v, abs=1e-12), k


def test_identical_clouds_are_perfect():
    pts = np.random.default_rng(3).uniform(0, 2, (5000, 3))
    m = geometry_metrics(pts, pts.copy())
    assert m["acc"] == 0 and m["comp"] == 0
    assert m["prec"] == m["recall"] == m["fscore"] == 1.0


def test_threshold_with_known_offset():
    # A grid shifted by 3 cm along z: every distance is exactly 0.03.
    g = np.stack(np.meshgrid(np.arange(10), np.arange(10), [0.0]), -1).reshape(-1, 3) * 0.5
    shifted = g + [0, 0, 0.03]
    inside = geometry_metrics(shifted, g, threshold=0.05, down_sample=None)
    assert inside["acc"] == pytest.approx(0.03) and inside["comp"] == pytest.approx(0.03)
    assert inside["fscore"] == 1.0
    outside = geometry_metrics(shifted, g, threshold=0.02, down_sample=None)
    assert outside["prec"] == outside["recall"] == outside["fscore"] == 0.0


def test_precision_and_recall_are_not_swapped():
    gt = np.zeros((1, 3))
    pred = np.array([[0.0, 0, 0], [1.0, 0, 0]])  # half the prediction is off, all GT covered
    m = geometry_metrics(pred, gt, down_sample=None)
    assert m["prec"] == 0.5 and m["recall"] == 1.0
    assert m["acc"] == pytest.approx(0.5) and m["comp"] == 0.0


def test_empty_inputs():
    pts = np.ones((4, 3))
    for pred, gt in ((np.zeros((0, 3)), pts), (pts, np.zeros((0, 3))), (np.zeros((0, 3)),) * 2):
        m = geometry_metrics(pred, gt)
        assert m == {"acc": np.inf, "comp": np.inf, "prec": 0.0, "recall": 0.0, "fscore": 0.0}


def test_mesh_metrics_seeded_and_sensible():
    box = trimesh.creation.box(extents=(1, 1, 1))
    moved = box.copy()
    moved.apply_translation([0.2, 0, 0])
    a = mesh_geometry_metrics(box, box, n_samples=20_000, rng=0)
    assert a["fscore"] > 0.95 and a["acc"] < 0.02
    b = mesh_geometry_metrics(moved, box, n_samples=20_000, rng=0)
    assert b == mesh_geometry_metrics(moved, box, n_samples=20_000, rng=0)
    assert b["fscore"] < a["fscore"] and b["acc"] > 0.05
    empty = mesh_geometry_metrics(trimesh.Trimesh(), box, n_samples=1000, rng=0)
    assert empty["fscore"] == 0.0 and empty["acc"] == np.inf


def test_voxel_grid_is_anchored_like_open3d():
    # Open3D's grid starts half a voxel below the minimum: 0 and 0.015 fall in different
    # 2 cm voxels (an origin-anchored grid would merge them), 0 and 0.009 in the same one.
    assert len(voxel_down_sample(np.array([[0.0, 0, 0], [0.015, 0, 0]]), 0.02)) == 2
    np.testing.assert_allclose(voxel_down_sample(np.array([[0.0, 0, 0], [0.009, 0, 0]]), 0.02), [[0.0045, 0, 0]])


def test_voxel_down_sample_huge_extent():
    # Too many cells for one int64 key per cell: the row-wise fallback must agree.
    rng = np.random.default_rng(4)
    pts = np.vstack([rng.uniform(0, 0.01, (50, 3)), rng.uniform(1e7, 1e7 + 0.01, (50, 3))])
    np.testing.assert_allclose(sort_rows(voxel_down_sample(pts, 1e-3)), sort_rows(brute_voxel_mean(pts, 1e-3)), rtol=1e-12)
