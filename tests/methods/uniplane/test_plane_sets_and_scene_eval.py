"""PlaneSet helpers, the Chapter 2 scene evaluation and the resource meter."""

import time

import numpy as np
import pytest

from semstruct.core.resource_usage import measure, median_seconds
from semstruct.data.synth.plane_fragments import make_fragment_scene
from semstruct.geometry.plane_sets import dense_plane_points, patch_mesh
from semstruct.methods.uniplane.evaluation import evaluate_scene, normal_errors
from semstruct.types.fragments import FragmentSettings
from semstruct.types.plane_set import PlaneSet


def _floor_set(z=0.05):
    xy = np.stack(np.meshgrid(np.arange(5) * 0.1, np.arange(4) * 0.1, indexing="ij"), -1).reshape(-1, 2)
    points = np.c_[xy, np.full(len(xy), z)]
    return PlaneSet(np.array([[0.0, 0, 1, 0]]), points, np.ones(len(points), np.int64), 0.1)


def test_dense_points_lie_on_the_plane_and_tile_each_voxel():
    points, labels = dense_plane_points(_floor_set(), per_side=2)
    assert points.shape == (20 * 4, 3) and np.all(labels == 1)
    np.testing.assert_allclose(points[:, 2], 0.0, atol=1e-12)
    # a voxel's four samples sit ±a quarter edge around its centre
    np.testing.assert_allclose(np.sort(np.abs(points[:4, :2] - [0, 0]).ravel()), np.full(8, 0.025), atol=1e-12)


def test_patch_mesh_covers_one_voxel_square_per_point():
    vertices, triangles, labels = patch_mesh(_floor_set())
    assert vertices.shape == (80, 3) and triangles.shape == (40, 3) and np.all(labels == 1)
    tri = vertices[triangles]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    np.testing.assert_allclose(area.sum(), 20 * 0.1**2)


def test_plane_set_rejects_bad_labels():
    with pytest.raises(ValueError, match="labels must lie in 0..1"):
        PlaneSet(np.array([[0.0, 0, 1, 0]]), np.zeros((1, 3)), np.array([2]), 0.1)


@pytest.fixture(scope="module")
def room():
    return make_fragment_scene(0, np.random.default_rng(5), FragmentSettings(max_fragments=1))


def _oracle(room):
    frag = room.fragments[0]
    labels = frag.labels.reshape(-1)
    keep = labels > 0
    return PlaneSet(room.scene.planes, frag.centers()[keep], labels[keep], frag.voxel_size)


def test_oracle_planes_score_well_and_empty_prediction_scores_zero(room):
    good = evaluate_scene(_oracle(room), room, threshold=0.08)
    assert good["fscore"] > 0.8 and good["sc"] > 0.7 and good["normal_error_deg"] < 15
    empty = evaluate_scene(PlaneSet.empty(0.16), room, threshold=0.08)
    assert empty["fscore"] == 0.0 and empty["comp"] == np.inf and empty["planes"] == 0


def test_normal_error_is_zero_where_the_transferred_plane_is_the_true_one_and_ignores_sign(room):
    oracle = _oracle(room)
    err = normal_errors(oracle, room)
    points, labels = dense_plane_points(oracle)
    from scipy.spatial import cKDTree

    transferred = labels[cKDTree(points).query(room.gt_points)[1]]
    same = transferred == room.gt_labels
    assert same.mean() > 0.8
    np.testing.assert_allclose(err[same], 0.0, atol=1e-5)
    flipped = PlaneSet(-oracle.planes, oracle.points, oracle.labels, oracle.voxel_size)
    np.testing.assert_allclose(normal_errors(flipped, room), err, atol=1e-5)


def test_measure_sees_a_large_allocation():
    with measure() as usage:
        block = np.ones((2000, 2000))
        block.sum()
    assert usage.peak_bytes >= 0.9 * block.nbytes and usage.seconds > 0


def test_median_seconds_warms_up_once_and_ignores_one_slow_call():
    delays = iter([0.3, 0.01, 0.2, 0.01, 0.01])  # the warm-up, then the timed calls
    calls = []

    def fn():
        calls.append(1)
        time.sleep(next(delays))

    assert median_seconds(fn, repeats=4) < 0.1 and len(calls) == 5
