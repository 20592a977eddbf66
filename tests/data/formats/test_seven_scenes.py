"""The 7-Scenes / KinectFusion reader: the real sample, and small folders written here for the error paths."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy.spatial import cKDTree

from realdata import REDKITCHEN as SAMPLE
from realdata import needs_redkitchen as needs_sample
from rgbd_folders import write_seven_scenes as _write

from semstruct.data.formats.seven_scenes import SEVEN_SCENES_K, SevenScenesFormatError, read_seven_scenes
from semstruct.geometry.camera import backproject



def test_small_folder_reads_poses_depth_and_the_default_camera(tmp_path):
    scene = read_seven_scenes(_write(tmp_path / "s"))
    assert scene.frame_ids == [0, 1, 2] and scene.image_size == (8, 6)
    assert scene.intrinsics_source == "7-Scenes default"
    np.testing.assert_array_equal(scene.K, SEVEN_SCENES_K)
    np.testing.assert_array_equal(scene.poses[:, 0, 3], [0, 1, 2])
    depth = scene.depth(1)
    assert depth.dtype == np.float32 and depth[0, 0] == 0 and depth[0, 1] == 0  # 0 and 65535 are no reading
    assert depth[3, 3] == pytest.approx(1.5)
    assert scene.color(2)[0, 0].tolist() == [80, 80, 80]


def test_intrinsics_file_and_argument(tmp_path):
    folder = _write(tmp_path / "s", intrinsics="500 0 4\n0 501 3\n0 0 1\n")
    assert read_seven_scenes(folder).K[1, 1] == 501 and read_seven_scenes(folder).intrinsics_source == "camera-intrinsics.txt"
    assert read_seven_scenes(folder, K=np.diag([7.0, 7.0, 1.0])).K[0, 0] == 7


def test_malformed_pose_names_file_and_line(tmp_path):
    folder = _write(tmp_path / "s")
    (folder / "frame-000001.pose.txt").write_text("1 0 0 0\n0 1 0 0\n0 0 1 x\n0 0 0 1\n")
    with pytest.raises(SevenScenesFormatError, match=r"frame-000001\.pose\.txt: line 3"):
        read_seven_scenes(folder)


def test_bad_intrinsics_line_and_missing_frames(tmp_path):
    folder = _write(tmp_path / "s", intrinsics="500 0 4\n0 501\n0 0 1\n")
    with pytest.raises(SevenScenesFormatError, match=r"camera-intrinsics\.txt: line 2: expected 3 numbers"):
        read_seven_scenes(folder)
    (folder / "camera-intrinsics.txt").unlink()
    (folder / "frame-000002.depth.png").unlink()
    with pytest.raises(SevenScenesFormatError, match=r"depth files lack frame\(s\) 2"):
        read_seven_scenes(folder)
    with pytest.raises(FileNotFoundError, match="not found"):
        read_seven_scenes(tmp_path / "nothing")


def test_bad_depth_png_is_named(tmp_path):
    folder = _write(tmp_path / "s")
    Image.fromarray(np.zeros((6, 8, 3), np.uint8)).save(folder / "frame-000001.depth.png")  # 8-bit RGB, not 16-bit
    scene = read_seven_scenes(folder)
    with pytest.raises(SevenScenesFormatError, match=r"frame-000001\.depth\.png: depth must be a 16-bit"):
        scene.depth(1)
    (folder / "frame-000002.depth.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    with pytest.raises(SevenScenesFormatError, match=r"frame-000002\.depth\.png: unreadable image"):
        scene.depth(2)


@needs_sample
def test_real_sample_backprojects_as_an_independent_computation_and_frames_agree():
    scene = read_seven_scenes(SAMPLE)
    assert len(scene) == 150 and scene.image_size == (640, 480) and scene.intrinsics_source == "camera-intrinsics.txt"
    raw = np.array(Image.open(SAMPLE / "frame-000000.depth.png")).astype(np.float64)
    pose = np.loadtxt(SAMPLE / "frame-000000.pose.txt")
    v, u = np.nonzero((raw > 0) & (raw < 65535))
    z = raw[v, u] / 1000.0
    cam = np.stack([(u - 320.0) * z / 585.0, (v - 240.0) * z / 585.0, z], axis=1)
    expected = cam @ pose[:3, :3].T + pose[:3, 3]
    points, _ = backproject(scene.depth(0).astype(np.float64), scene.K, scene.poses[0])
    np.testing.assert_allclose(points, expected, atol=1e-5)
    # Camera-to-world poses: frame 10's points land on frame 0's surface (Kinect noise ~1 cm).
    later, _ = backproject(scene.depth(10).astype(np.float64), scene.K, scene.poses[10])
    dist = cKDTree(expected[::7]).query(later[::7])[0]
    assert np.median(dist) < 0.02
