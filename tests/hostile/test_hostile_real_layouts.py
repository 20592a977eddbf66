"""Hostile TUM RGB-D and 7-Scenes folders: file lists that point outside the sequence, poses that are not cameras."""

import os

import numpy as np
import pytest
from rgbd_folders import write_seven_scenes, write_tum

from semstruct.data.formats.seven_scenes import SevenScenesFormatError, read_seven_scenes
from semstruct.data.formats.tum_rgbd import TUMFormatError, read_tum_scene


@pytest.mark.parametrize("name", ["/etc/hostname", "../outside.png", "rgb/../../outside.png", "link.png"])
def test_list_entries_leaving_the_folder_are_refused(tmp_path, name):
    folder = write_tum(tmp_path / "seq")
    (tmp_path / "outside.png").write_bytes(b"")
    os.symlink(tmp_path / "outside.png", folder / "link.png")
    lines = (folder / "rgb.txt").read_text().splitlines()
    lines[2] = f"100.0 {name}"
    (folder / "rgb.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(TUMFormatError, match=r"rgb\.txt: line 3: file .* is outside the sequence folder"):
        read_tum_scene(folder)


def test_a_pose_that_is_not_a_rigid_transform_is_refused(tmp_path):
    folder = write_seven_scenes(tmp_path / "s")
    np.savetxt(folder / "frame-000001.pose.txt", np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(SevenScenesFormatError, match="pose of frame 1 is not a rigid camera-to-world transform"):
        read_seven_scenes(folder)


def test_binary_junk_in_text_files_is_a_format_error(tmp_path):
    folder = write_tum(tmp_path / "seq")
    (folder / "groundtruth.txt").write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(TUMFormatError, match=r"groundtruth\.txt: expected text lines, found binary data"):
        read_tum_scene(folder)
    seven = write_seven_scenes(tmp_path / "s")
    (seven / "frame-000000.pose.txt").write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(SevenScenesFormatError, match=r"frame-000000\.pose\.txt: expected a 4x4 matrix of numbers, found binary data"):
        read_seven_scenes(seven)
