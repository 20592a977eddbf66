import json

import numpy as np
import pytest
from PIL import Image

from semstruct.data.formats.nerf_transforms import NerfTransformsError, read_transforms, read_transforms_extra, write_transforms
from semstruct.data.synth.objects import make_object
from semstruct.render.object_views import orbit_pose, render_object, sample_orbit
from semstruct.render.raycast import default_intrinsics


def look_at_blender(eye):
    """Independent OpenGL/Blender camera-to-world: columns right, up, backward (= eye − target)."""
    back = eye / np.linalg.norm(eye)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    out = np.eye(4)
    out[:3, 0], out[:3, 1], out[:3, 2], out[:3, 3] = right, np.cross(back, right), back, eye
    return out


@pytest.fixture
def scene(tmp_path):
    rng = np.random.default_rng(0)
    obj = make_object("dog", rng)
    poses, az, el = sample_orbit(rng, 4)
    K = default_intrinsics(32, 24)
    views = [render_object(obj, K, p, 32, 24) for p in poses]
    rgba = np.stack([np.dstack([c, a.astype(np.uint8) * 255]) for c, a, _ in views])
    frames = [{"azimuth": float(a), "elevation": float(e)} for a, e in zip(az, el)]
    extra = {"category": obj.category, "caption": obj.caption}
    write_transforms(tmp_path, rgba, poses, K, extra=extra, frame_extra=frames)
    return tmp_path, rgba, poses, K, obj, frames


def test_round_trip(scene):
    folder, images, poses, K, obj, frames = scene
    assert sorted(p.name for p in (folder / "images").iterdir()) == [f"r_{i:03d}.png" for i in range(4)]
    got_images, got_poses, got_K = read_transforms(folder)
    np.testing.assert_array_equal(got_images, images)
    np.testing.assert_allclose(got_poses, poses, atol=1e-9)
    np.testing.assert_allclose(got_K, K, atol=1e-12)
    top, per_frame = read_transforms_extra(folder)
    assert top == {"category": "dog", "caption": obj.caption}
    assert per_frame == frames


def test_written_keys_follow_blender_and_instant_ngp(scene):
    folder, _, poses, K, _, _ = scene
    meta = json.loads((folder / "transforms.json").read_text())
    assert meta["w"] == 32 and meta["h"] == 24
    assert meta["camera_angle_x"] == pytest.approx(2 * np.arctan(16 / K[0, 0]))
    assert meta["fl_x"] == pytest.approx(K[0, 0])
    assert (meta["cx"], meta["cy"]) == pytest.approx((16.0, 12.0))
    assert meta["frames"][0]["file_path"] == "images/r_000.png"
    for frame, pose in zip(meta["frames"], poses):
        np.testing.assert_allclose(frame["transform_matrix"], look_at_blender(pose[:3, 3]), atol=1e-9)


def test_camera_on_z_axis_has_identity_rotation_in_blender_frame(tmp_path):
    # An OpenCV camera on +z looking down at the origin, image x along world +x.
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[2, 3] = 4.0
    write_transforms(tmp_path, np.zeros((1, 4, 4, 3), np.uint8), pose[None], default_intrinsics(4, 4))
    matrix = np.array(json.loads((tmp_path / "transforms.json").read_text())["frames"][0]["transform_matrix"])
    np.testing.assert_allclose(matrix[:3, :3], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(matrix[:3, 3], [0, 0, 4])
    # The orbit's front camera agrees with the independent construction.
    write_transforms(tmp_path, np.zeros((1, 4, 4, 3), np.uint8), orbit_pose(0, 25)[None], default_intrinsics(4, 4))
    matrix = json.loads((tmp_path / "transforms.json").read_text())["frames"][0]["transform_matrix"]
    np.testing.assert_allclose(matrix, look_at_blender(orbit_pose(0, 25)[:3, 3]), atol=1e-12)


def test_reads_blender_synthetic_style(tmp_path):
    """Only camera_angle_x, paths without extension: fx from the width, centred principal point."""
    (tmp_path / "train").mkdir()
    Image.fromarray(np.full((10, 20, 3), 9, np.uint8)).save(tmp_path / "train" / "r_0.png")
    frame = {"file_path": "./train/r_0", "rotation": 0.01, "transform_matrix": np.eye(4).tolist()}
    meta = {"camera_angle_x": 2 * np.arctan(0.5), "frames": [frame]}
    (tmp_path / "transforms.json").write_text(json.dumps(meta))
    images, poses, K = read_transforms(tmp_path)
    assert images.shape == (1, 10, 20, 3)
    np.testing.assert_allclose(K, [[20, 0, 9.5], [0, 20, 4.5], [0, 0, 1]])
    np.testing.assert_allclose(poses[0], np.diag([1.0, -1, -1, 1]))


def test_errors_name_file_and_key(scene, tmp_path_factory):
    folder = scene[0]
    path = folder / "transforms.json"
    meta = json.loads(path.read_text())

    def broken(edit):
        data = json.loads(json.dumps(meta))
        edit(data)
        path.write_text(json.dumps(data))
        with pytest.raises(NerfTransformsError) as err:
            read_transforms(folder)
        assert "transforms.json" in str(err.value)
        return str(err.value)

    assert "frames[2].transform_matrix" in broken(lambda d: d["frames"][2].update(transform_matrix=[[1, 0], [0, 1]]))
    assert "frames[1]" in broken(lambda d: d["frames"][1].pop("file_path"))
    assert "r_009" in broken(lambda d: d["frames"][0].update(file_path="images/r_009.png"))
    assert "'frames'" in broken(lambda d: d.pop("frames"))
    assert "'w'" in broken(lambda d: d.update(w=64))
    assert "camera_angle_x" in broken(lambda d: [d.pop(k) for k in ("fl_x", "camera_angle_x")])
    path.write_text("{not json")
    with pytest.raises(NerfTransformsError, match="not valid JSON"):
        read_transforms(folder)
    with pytest.raises(NerfTransformsError, match="file not found"):
        read_transforms(tmp_path_factory.mktemp("empty"))


def test_write_validates(tmp_path):
    K = default_intrinsics(4, 4)
    with pytest.raises(ValueError, match="poses_opencv"):
        write_transforms(tmp_path, np.zeros((2, 4, 4, 3), np.uint8), np.eye(4)[None], K)
    with pytest.raises(ValueError, match="overwrite"):
        write_transforms(tmp_path, np.zeros((1, 4, 4, 3), np.uint8), np.eye(4)[None], K, extra={"w": 3})
