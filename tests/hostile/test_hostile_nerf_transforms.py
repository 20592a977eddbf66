"""Hostile ``transforms.json`` folders: wrong types for intrinsics, poses that are not cameras, damaged images."""

import json

import numpy as np
import pytest

from semstruct.data.formats.nerf_transforms import NerfTransformsError, read_transforms, write_transforms
from semstruct.render.raycast import default_intrinsics


@pytest.fixture
def folder(tmp_path):
    images = np.full((2, 8, 8, 3), 100, np.uint8)
    poses = np.repeat(np.eye(4)[None], 2, axis=0)
    write_transforms(tmp_path, images, poses, default_intrinsics(8, 8))
    return tmp_path


def _edit(folder, change):
    path = folder / "transforms.json"
    meta = json.loads(path.read_text())
    change(meta)
    path.write_text(json.dumps(meta))
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda m: m.update(fl_x="554.3"), r"key 'fl_x' must be a finite number, got '554\.3'"),
        (lambda m: m.update(fl_y=None), r"key 'fl_y' must be a finite number, got None"),
        (lambda m: m.update(cx=None), r"key 'cx' must be a finite number, got None"),
        (lambda m: m.update(cy=[4]), r"key 'cy' must be a finite number, got \[4\]"),
        (lambda m: m.update(w="eight"), r"key 'w' must be a finite number, got 'eight'"),
        (lambda m: (m.pop("fl_x"), m.update(camera_angle_x=True)), r"key 'camera_angle_x' must be a finite number, got True"),
        (lambda m: m["frames"][1].update(transform_matrix=np.zeros((4, 4)).tolist()), r"pose of frame 1 is not a rigid camera-to-world transform"),
        (lambda m: m["frames"][0].update(transform_matrix="eye"), r"frames\[0\]\.transform_matrix must be a finite 4x4 matrix"),
        (lambda m: m["frames"][0].update(file_path=3), r"frames\[0\]\.file_path must be a string, got 3"),
    ],
)
def test_bad_values_name_key_and_file(folder, change, message):
    path = _edit(folder, change)
    with pytest.raises(NerfTransformsError, match=rf"^{path}: {message}"):
        read_transforms(folder)


def test_a_damaged_image_is_named(folder):
    image = folder / "images" / "r_001.png"
    image.write_bytes(image.read_bytes()[:30])
    with pytest.raises(NerfTransformsError, match=rf"^{image}: unreadable image"):
        read_transforms(folder)
