"""The TUM RGB-D reader: associate.py's matching on hand-made timestamps, and small sequences written here."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

from rgbd_folders import write_tum as _sequence

from semstruct.data.formats.tum_rgbd import TUM_DEFAULT_K, TUMFormatError, associate, read_tum_scene, read_tum_trajectory


def test_association_is_greedy_by_difference_one_to_one_and_strict():
    rgb = np.array([0.000, 0.033, 0.066, 0.100, 0.500])
    depth = np.array([0.010, 0.030, 0.070, 0.1199, 0.1200])
    # 0.033 takes 0.030 (diff 0.003) before 0.000 could; 0.000 then takes 0.010; 0.066-0.070;
    # 0.100 takes 0.1199 (diff 0.0199 < 0.02); 0.1200 is 0.02 away (not < 0.02); 0.5 has none.
    np.testing.assert_array_equal(associate(rgb, depth, 0.02), [[0, 0], [1, 1], [2, 2], [3, 3]])
    np.testing.assert_array_equal(associate(rgb, depth, 0.005), [[1, 1], [2, 2]])
    # A contested depth goes to the closer colour frame; the other finds nothing.
    np.testing.assert_array_equal(associate([1.0, 1.012], [1.010], 0.02), [[1, 0]])
    assert associate([], [1.0]).shape == (0, 2)
    with pytest.raises(ValueError, match="max_difference"):
        associate([1.0], [1.0], 0.0)


def test_sequence_reads_pairs_depth_scale_and_nearest_ground_truth(tmp_path):
    scene = read_tum_scene(_sequence(tmp_path / "seq"))
    assert scene.frame_ids == [0, 1, 2, 3] and scene.image_size == (8, 6)
    np.testing.assert_array_equal(scene.K, TUM_DEFAULT_K)
    np.testing.assert_allclose(scene.timestamps[:, 1] - scene.timestamps[:, 0], 0.004, atol=1e-6)
    assert scene.depth(2)[0, 0] == pytest.approx(3.0)  # 15000 / 5000
    assert scene.color(3)[0, 0, 0] == 30
    # frame i at t = i/30 is nearest GT sample k = 4 i (t = k/120 + 1 ms): x = 0.4 i, yaw 0.04 i
    np.testing.assert_allclose(scene.poses[:, 0, 3], 0.4 * np.arange(4))
    np.testing.assert_allclose(scene.poses[1, :3, :3], Rotation.from_euler("z", 0.04).as_matrix(), atol=1e-12)


def test_sequence_without_ground_truth_has_no_poses(tmp_path):
    scene = read_tum_scene(_sequence(tmp_path / "seq", gt=False))
    assert scene.poses is None and len(scene) == 4


def test_pairs_beyond_the_window_are_not_frames(tmp_path):
    folder = _sequence(tmp_path / "seq", depth_dt=1.0)
    with pytest.raises(TUMFormatError, match="no colour frame .* within 0.02 s"):
        read_tum_scene(folder)
    # Greedy by difference, as associate.py: (rgb 3, depth 0) at 0.9 s first, then (2, 1); the rest are used up.
    np.testing.assert_allclose(read_tum_scene(folder, max_difference=1.01).timestamps[:, 1] - 101, [1 / 30, 0], atol=1e-5)


@pytest.mark.parametrize(
    ("file", "line", "text", "message"),
    [
        ("rgb.txt", 3, "abc rgb/x.png", r"rgb\.txt: line 3: timestamp 'abc' is not a number"),
        ("depth.txt", 2, "100.0", r"depth\.txt: line 2: expected 'timestamp filename', found 1 fields"),
        ("depth.txt", 2, "100.0 ../../etc/passwd", r"depth\.txt: line 2: file '\.\./\.\./etc/passwd' is outside"),
        ("rgb.txt", 3, "100.0 rgb/missing.png", r"rgb\.txt: line 3: file 'rgb/missing\.png' not found"),
        ("groundtruth.txt", 2, "100.0 1 2 3 0 0 0", r"groundtruth\.txt: line 2: expected 'timestamp tx ty tz qx qy qz qw', found 7"),
        ("groundtruth.txt", 2, "100.0 1 2 3 0 0 0 0", r"groundtruth\.txt: line 2: quaternion .* zero length"),
        ("groundtruth.txt", 2, "100.0 1 2 nan 0 0 0 1", r"groundtruth\.txt: line 2: values must be finite"),
    ],
)
def test_malformed_lines_name_file_and_line(tmp_path, file, line, text, message):
    folder = _sequence(tmp_path / "seq")
    lines = (folder / file).read_text().splitlines()
    lines[line - 1] = text
    (folder / file).write_text("\n".join(lines) + "\n")
    with pytest.raises(TUMFormatError, match=message):
        read_tum_scene(folder)


def test_bad_depth_png_and_missing_list(tmp_path):
    folder = _sequence(tmp_path / "seq")
    scene = read_tum_scene(folder)
    scene._depth_files[1].write_bytes(b"not a png")
    with pytest.raises(TUMFormatError, match=r"depth/.*\.png: unreadable image"):
        scene.depth(1)
    (folder / "depth.txt").unlink()
    with pytest.raises(FileNotFoundError, match=r"depth\.txt: missing file"):
        read_tum_scene(folder)


def test_trajectory_normalises_quaternions(tmp_path):
    path = tmp_path / "traj.txt"
    path.write_text("1.0 0 0 0 0 0 0 2\n2.0 1 2 3 0 0 1 1\n")
    stamps, poses = read_tum_trajectory(path)
    np.testing.assert_array_equal(stamps, [1.0, 2.0])
    np.testing.assert_allclose(poses[0], np.eye(4))
    np.testing.assert_allclose(poses[1, :3, :3], Rotation.from_euler("z", np.pi / 2).as_matrix(), atol=1e-12)
    np.testing.assert_array_equal(poses[1, :3, 3], [1, 2, 3])
