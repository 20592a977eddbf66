"""Tests of semstruct.geometry.peac (PEAC agglomerative plane extraction)."""

import numpy as np
import pytest

from semstruct.data.synth.plane_fragments import make_fragment_scene
from semstruct.geometry.peac import peac_planes
from semstruct.metrics.segmentation import plane_segmentation_metrics
from semstruct.render.raycast import default_intrinsics
from semstruct.types.fragments import FragmentSettings


def _plane_depth(K, h, w, normal, d):
    """z-depth of the camera-frame plane n·x = d."""
    vv, uu = np.mgrid[0:h, 0:w].astype(float)
    rays = np.stack([(uu - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1], np.ones_like(uu)], -1)
    return d / (rays @ normal)


def test_single_tilted_plane_in_world_frame():
    K = default_intrinsics(80, 60)
    normal = np.array([0.2, -0.3, -1.0])
    normal /= np.linalg.norm(normal)
    depth = _plane_depth(K, 60, 80, normal, -2.0)
    assert (depth > 0).all()
    pose = np.eye(4)
    angle = np.radians(30)
    pose[:3, :3] = [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    pose[:3, 3] = [1.0, 2.0, 0.5]
    planes, labels = peac_planes(depth, K, pose)
    assert planes.shape == (1, 4)
    assert (labels == 1).all()
    n_w = pose[:3, :3] @ normal
    d_w = -2.0 + n_w @ pose[:3, 3]
    sign = np.sign(planes[0, :3] @ n_w)
    assert np.allclose(sign * planes[0], np.r_[n_w, d_w], atol=1e-6)


def test_two_planes_with_a_depth_step():
    K = default_intrinsics(80, 60)
    depth = np.full((60, 80), 2.0)
    depth[:, 40:] = 3.0
    planes, labels = peac_planes(depth, K)
    assert len(planes) == 2
    assert len(np.unique(labels[:, :38])) == 1 and len(np.unique(labels[:, 42:])) == 1
    assert labels[0, 0] != labels[0, -1]
    assert np.allclose(sorted(np.abs(planes[:, 3])), [2.0, 3.0])
    empty_planes, empty = peac_planes(np.zeros((60, 80)), K)
    assert len(empty_planes) == 0 and (empty == 0).all()
    with pytest.raises(ValueError):
        peac_planes(np.zeros(10), K)


def test_rendered_room_view():
    room = make_fragment_scene(0, np.random.default_rng(0), FragmentSettings(max_fragments=1))
    f = room.fragments[0]
    for view in (0, 4):
        planes, labels = peac_planes(f.depths[view], f.K, f.poses[view])
        seen = f.depths[view] > 0
        gt = f.plane_ids[view]
        m = plane_segmentation_metrics(gt[seen], labels[seen])
        # Measured: VOI 0.57 / 0.65, purity 0.97 / 0.94, 93–94 % of pixels on a plane.
        assert m["voi"] < 1.0 and m["ri"] > 0.95
        purity = sum(np.bincount(gt[labels == k]).max() for k in range(1, len(planes) + 1)) / (labels > 0).sum()
        assert purity > 0.9
        assert (labels[seen] > 0).mean() > 0.85
        # Each plane is close to the scene plane of its majority GT id.
        for k in range(1, len(planes) + 1):
            g = np.bincount(gt[labels == k]).argmax()
            if g == 0:
                continue
            truth = room.scene.planes[g - 1]
            assert abs(truth[:3] @ planes[k - 1, :3]) > 0.98
