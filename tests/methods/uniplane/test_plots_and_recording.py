"""Chapter 2 figures and recording helpers."""

import numpy as np
import pytest

from semstruct.data.synth.plane_fragments import make_fragment_scene
from semstruct.methods.uniplane.plots import aligned_labels, error_image, plane_image, splat
from semstruct.methods.uniplane.recording import log_fragment_occupancy, log_method_planes, log_room
from semstruct.types.fragments import FragmentSettings
from semstruct.types.plane_set import PlaneSet
from semstruct.viz.recording import close_recording, entity_paths, open_recording


def test_splat_keeps_the_nearest_point_per_pixel():
    K = np.array([[10.0, 0, 2], [0, 10.0, 2], [0, 0, 1]])
    pose = np.eye(4)
    points = np.array([[0.0, 0, 2.0], [0.0, 0, 1.0], [0.0, 0, -1.0]])  # far, near, behind the camera
    img = splat(points, np.array([1.0, 2.0, 3.0]), K, pose, 5, 5, radius=0)
    assert img[2, 2] == 2.0 and (img >= 0).sum() == 1
    grown = splat(points, np.array([1.0, 2.0, 3.0]), K, pose, 5, 5, radius=1)
    assert (grown == 2.0).sum() == 9


@pytest.fixture(scope="module")
def room():
    return make_fragment_scene(0, np.random.default_rng(2), FragmentSettings(max_fragments=1))


def _oracle(room):
    frag = room.fragments[0]
    labels = frag.labels.reshape(-1)
    keep = labels > 0
    used, compact = np.unique(labels[keep], return_inverse=True)
    return PlaneSet(room.scene.planes[used - 1], frag.centers()[keep], compact + 1, frag.voxel_size), used


def test_aligned_labels_give_an_oracle_prediction_its_gt_ids(room):
    oracle, used = _oracle(room)
    points, ids = aligned_labels(oracle, room)
    # most dense points take the GT id of the plane they sample
    own = used[np.repeat(oracle.labels, 9) - 1]
    assert np.mean(ids == own) > 0.8


def test_images_have_the_requested_size(room):
    oracle, _ = _oracle(room)
    points, ids = aligned_labels(oracle, room)
    img = plane_image(room, points, ids, 64, 48)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and (img != 255).any()
    err = error_image(room, np.zeros(len(room.gt_points)), 64, 48)
    assert np.nanmax(err) == 0.0


def test_recording_holds_cameras_occupancy_and_planes(room, tmp_path):
    oracle, _ = _oracle(room)
    rec = open_recording(tmp_path, "ch2_test")
    log_room(rec, "uniplane/a/room0", room)
    log_fragment_occupancy(rec, "uniplane/a/room0", room, [f.occupancy.astype(float) for f in room.fragments])
    log_method_planes(rec, "uniplane/a/room0", "uniplane", oracle)
    close_recording(rec)
    paths = set(entity_paths(tmp_path / "ch2_test.rrd"))
    for entity in ("gt/mesh", "gt/points", "camera", "camera/image", "occupancy", "uniplane/planes"):
        assert f"/uniplane/a/room0/{entity}" in paths
