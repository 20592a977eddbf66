import numpy as np
import pytest
import torch

from semstruct.methods.ominiplane.model import (
    RansacSettings,
    TrainSettings,
    compact_labels,
    detection_guided_ransac,
    instance_targets,
    matching_loss,
    point_features,
    predict_masks,
    train_query_net,
)
from semstruct.metrics.segmentation import plane_segmentation_metrics
from semstruct.types.point_cloud import PointCloud, aggregate

pytestmark = pytest.mark.trains


def box_cloud(rng, n_per_face=150, size=(3.0, 4.0, 2.5), noise=0.005, frame=0):
    """Points on the six faces of an axis-aligned box, with GT plane ids 1..6 and outward normals."""
    size = np.array(size)
    points, normals, ids = [], [], []
    for axis in range(3):
        for side, sign in ((0, -1.0), (1, 1.0)):
            p = rng.random((n_per_face, 3)) * size
            p[:, axis] = side * size[axis]
            n = np.zeros((n_per_face, 3))
            n[:, axis] = sign
            points.append(p + rng.normal(0, noise, p.shape))
            normals.append(n)
            ids.append(np.full(n_per_face, 2 * axis + side + 1))
    points, normals, ids = np.concatenate(points), np.concatenate(normals), np.concatenate(ids)
    n = len(points)
    return PointCloud(points, normals, ids % 3, ids, np.full(n, frame), np.arange(n))


def test_aggregate_concatenates_and_thins():
    rng = np.random.default_rng(0)
    clouds = [box_cloud(rng, 20, frame=f) for f in range(3)]
    merged = aggregate(clouds, None, rng)
    assert len(merged) == 360 and set(merged.frame) == {0, 1, 2}
    thinned = aggregate(clouds, 100, rng)
    assert len(thinned) == 100 and np.all(np.diff(thinned.frame) >= 0)


def test_detection_guided_ransac_with_perfect_masks_recovers_every_plane():
    rng = np.random.default_rng(1)
    cloud = box_cloud(rng)
    n_q = 8
    mask = np.zeros((len(cloud), n_q))
    mask[np.arange(len(cloud)), cloud.plane_ids - 1] = 0.95
    plane_prob = np.array([0.9] * 6 + [0.1] * 2)
    planes, labels = detection_guided_ransac(cloud.points, mask, plane_prob, rng, RansacSettings(threshold=0.03, max_iterations=200, class_thresh=0.5, mask_thresh=0.5, min_points=30))
    assert len(planes) == 6
    seg = plane_segmentation_metrics(cloud.plane_ids, labels)
    assert seg["ri"] > 0.99 and seg["voi"] < 0.1
    # every recovered plane is one of the box faces, in the n·x − d = 0, d ≥ 0 convention
    assert np.all(planes[:, 3] >= 0)
    assert np.allclose(np.sort(np.abs(planes[:, :3]).max(axis=1)), 1.0, atol=1e-2)


def test_compact_labels_drops_small_planes_and_renumbers():
    planes = np.arange(12.0).reshape(3, 4)
    labels = np.array([0, 1, 1, 1, 2, 3, 3, 3])
    kept, relabelled = compact_labels(planes, labels, 3)
    assert np.array_equal(kept, planes[[0, 2]])
    assert relabelled.tolist() == [0, 1, 1, 1, 0, 2, 2, 2]


def test_matching_loss_prefers_the_right_masks():
    rng = np.random.default_rng(2)
    cloud = box_cloud(rng, 40)
    targets = instance_targets(cloud.plane_ids, 10)
    assert targets.shape == (240, 6)
    right = torch.full((240, 8), -8.0)
    right[:, :6] = torch.where(targets > 0, 8.0, -8.0)
    classes = torch.tensor([[-4.0, 4.0]] * 6 + [[4.0, -4.0]] * 2)
    random = torch.randn(240, 8)
    assert matching_loss(right, classes, targets) < 0.1 < matching_loss(random, classes, targets)


def test_point_features_without_normals_drop_them():
    cloud = box_cloud(np.random.default_rng(3), 10)
    assert point_features(cloud, 4).shape == (60, 3 + 3 + 1 + 4)
    assert point_features(cloud, 4, use_normals=False).shape == (60, 3 + 4)


def test_training_lowers_the_loss_and_predicts_masks():
    rng = np.random.default_rng(4)
    clouds = [box_cloud(rng, 60, size=rng.uniform(2, 5, 3)) for _ in range(6)]
    settings = TrainSettings(epochs=25, lr=3e-3, min_points=10, n_queries=8, width=32, use_normals=True)
    net, losses = train_query_net(clouds, 3, settings, seed=0, progress=False)
    assert losses[-12:].mean() < 0.7 * losses[:12].mean()
    mask_prob, plane_prob = predict_masks(net, clouds[0], 3)
    assert mask_prob.shape == (360, 8) and plane_prob.shape == (8,)
    assert np.all((mask_prob >= 0) & (mask_prob <= 1))
