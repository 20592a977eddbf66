"""Tests for semstruct.geometry.plane_voxels (PlanarRecon-style voxel ground truth)."""

import numpy as np
import pytest

from semstruct.geometry.plane_voxels import frustum_volume, fuse_tsdf, occupancy, voxel_plane_labels
from semstruct.types.fragments import voxel_centers


def _camera():
    K = np.array([[20.0, 0, 16], [0, 20.0, 12], [0, 0, 1]])
    pose = np.eye(4)  # at the origin looking along +z
    return K, pose


def test_voxel_centers_order():
    c = voxel_centers(np.array([1.0, 2.0, 3.0]), (2, 3, 4), 0.5)
    assert c.shape == (24, 3)
    np.testing.assert_allclose(c[0], [1, 2, 3])
    np.testing.assert_allclose(c[1], [1, 2, 3.5])  # k varies fastest
    np.testing.assert_allclose(c[-1], [1.5, 3, 4.5])


def test_frustum_volume_covers_the_far_corners():
    K, pose = _camera()
    origin, dims = frustum_volume(K, pose[None], 32, 24, voxel_size=0.1, max_depth=2.0)
    # Far corners at z = 2: x = (0 - 16)/20·2 = -1.6 … +1.6, y = -1.2 … +1.2; the camera centre at z = 0.
    np.testing.assert_allclose(origin, [-1.6, -1.2, 0.0])
    np.testing.assert_array_equal(dims, [32, 24, 20])
    with pytest.raises(ValueError):
        frustum_volume(K, pose[None], 32, 24, voxel_size=0.0)


def test_plane_labels_take_the_nearest_plane_within_the_cutoff():
    floor = np.c_[np.random.default_rng(0).uniform(0, 1, (200, 2)), np.zeros(200)]
    wall = np.c_[np.zeros(100), np.random.default_rng(1).uniform(0, 1, (100, 2))]
    centers = np.array([[0.5, 0.5, 0.05], [0.05, 0.5, 0.5], [0.5, 0.5, 0.9], [5, 5, 5]])
    labels = voxel_plane_labels(centers, [floor, wall], cutoff=0.36)
    np.testing.assert_array_equal(labels, [0, 1, -1, -1])
    assert (voxel_plane_labels(centers, []) == -1).all()


def test_tsdf_of_a_fronto_parallel_wall():
    K, pose = _camera()
    depth = np.full((24, 32), 1.0)
    origin, dims, vs = np.array([-0.2, -0.2, 0.55]), (5, 5, 10), 0.1
    tsdf, weight = fuse_tsdf([depth, depth], K, pose[None].repeat(2, 0), origin, dims, vs, trunc_voxels=3)
    z = origin[2] + vs * np.arange(10)
    centre = tsdf[2, 2]
    expected = np.minimum(1.0, (1.0 - z) / 0.3)
    seen = (1.0 - z) >= -0.3
    np.testing.assert_allclose(centre[seen], expected[seen], atol=1e-6)
    assert (weight[2, 2][seen] == 2).all() and (weight[2, 2][~seen] == 0).all()
    occ = occupancy(tsdf, weight)
    np.testing.assert_array_equal(np.flatnonzero(occ[2, 2]), np.flatnonzero(seen & (np.abs(expected) < 1)))
