"""Hostile RGB-D scene folders (ScanNet, Replica, Neural RGB-D): poses that are not cameras and scenes with no usable frame."""

import numpy as np
import pytest

from semstruct.data.formats.neural_rgbd import NeuralRGBDFormatError, read_neural_rgbd_scene, write_neural_rgbd_scene
from semstruct.data.formats.replica import ReplicaFormatError, read_replica_scene, write_replica_scene
from semstruct.data.formats.scannet import ScanNetFormatError, read_scannet_scene, write_scannet_scene
from semstruct.render.raycast import default_intrinsics

H, W = 12, 16
K = default_intrinsics(W, H)

LAYOUTS = {
    "scannet": (lambda d, c, z, p: write_scannet_scene(d, c, z, p, K), read_scannet_scene, ScanNetFormatError, "pose"),
    "replica": (lambda d, c, z, p: write_replica_scene(d, c, z, p, K), lambda d: read_replica_scene(d, K, (W, H)), ReplicaFormatError, "traj.txt"),
    "neural_rgbd": (lambda d, c, z, p: write_neural_rgbd_scene(d, c, z, p, K), read_neural_rgbd_scene, NeuralRGBDFormatError, "poses.txt"),
}


def _write(tmp_path, layout, poses):
    write, read, error, source = LAYOUTS[layout]
    n = len(poses)
    colors = [np.full((H, W, 3), 128, np.uint8) for _ in range(n)]
    depths = [np.full((H, W), 2.0) for _ in range(n)]
    write(tmp_path / "scene", colors, depths, poses)
    return read, error, source


def _poses(n=3):
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    poses[:, 0, 3] = np.arange(n)
    return poses


@pytest.mark.parametrize("layout", LAYOUTS)
def test_a_lost_frame_is_skipped_and_the_rest_read(tmp_path, layout):
    poses = _poses()
    poses[1] = -np.inf
    read, _, _ = _write(tmp_path, layout, poses)
    scene = read(tmp_path / "scene")
    assert scene.frame_ids == [0, 2] and scene.skipped == [1]


@pytest.mark.parametrize("value", [np.nan, -np.inf])
@pytest.mark.parametrize("layout", LAYOUTS)
def test_no_valid_frame_is_an_error(tmp_path, layout, value):
    read, error, source = _write(tmp_path, layout, np.full((3, 4, 4), value))
    with pytest.raises(error, match=rf"{source}: no frame has a valid pose \(all 3 are non-finite"):
        read(tmp_path / "scene")


@pytest.mark.parametrize(
    ("edit", "what"),
    [
        (lambda p: p.__setitem__(1, 0.0), "off orthonormal by 1, last row [0.0, 0.0, 0.0, 0.0]"),
        (lambda p: p[1, :3, :3].__imul__(2.0), "off orthonormal by 3"),
        (lambda p: p[1, :3, :3].__imul__(-1.0), "rigid"),  # a reflection, det -1
        (lambda p: p[1, 3].__setitem__(slice(None), [0.0, 0.0, 1.0, 1.0]), "last row [0.0, 0.0, "),  # Neural RGB-D stores it in the OpenGL frame
    ],
)
@pytest.mark.parametrize("layout", LAYOUTS)
def test_a_finite_pose_that_is_not_a_camera_names_the_frame(tmp_path, layout, edit, what):
    poses = _poses()
    edit(poses)
    read, error, source = _write(tmp_path, layout, poses)
    with pytest.raises(error, match=rf"{source}: pose of frame 1 is not a rigid camera-to-world transform") as err:
        read(tmp_path / "scene")
    assert what in str(err.value)
