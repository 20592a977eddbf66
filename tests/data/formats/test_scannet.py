import numpy as np
import pytest
from PIL import Image

from semstruct.data.formats.scannet import ScanNetFormatError, ScanNetScene, read_scannet_scene, write_scannet_scene

H, W = 48, 64
K = np.array([[60.0, 0.0, 31.5], [0.0, 60.0, 23.5], [0.0, 0.0, 1.0]])


def _smooth_color(rng):
    """A smooth random image (JPEG-friendly, unlike per-pixel noise)."""
    coarse = rng.integers(0, 256, size=(4, 5, 3)).astype(np.uint8)
    return np.array(Image.fromarray(coarse).resize((W, H), Image.Resampling.BILINEAR))


def _random_pose(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    pose = np.eye(4)
    pose[:3, :3] = q * np.sign(np.linalg.det(q))
    pose[:3, 3] = rng.normal(size=3) * 3
    return pose


def _scene(n=4, seed=0):
    rng = np.random.default_rng(seed)
    colors = [_smooth_color(rng) for _ in range(n)]
    depths = []
    for _ in range(n):
        depth = rng.uniform(0.3, 9.0, size=(H // 2, W // 2))
        depth[rng.random(depth.shape) < 0.1] = 0.0  # invalid pixels
        depths.append(depth)
    poses = np.stack([_random_pose(rng) for _ in range(n)])
    return colors, depths, poses


@pytest.fixture
def scene_dir(tmp_path):
    colors, depths, poses = _scene()
    k_depth = K.copy()
    k_depth[:2] /= 2
    write_scannet_scene(tmp_path / "scene0000_00", colors, depths, poses, K, k_depth)
    return tmp_path / "scene0000_00"


def test_round_trip(tmp_path):
    colors, depths, poses = _scene(n=5)
    k_depth = K.copy()
    k_depth[:2] /= 2
    ids = [0, 3, 10, 11, 250]
    folder = write_scannet_scene(tmp_path / "s", colors, depths, poses, K, k_depth, frame_ids=ids)
    assert sorted(p.name for p in (folder / "color").iterdir()) == sorted(f"{i}.jpg" for i in ids)
    with Image.open(folder / "depth" / "250.png") as depth_png:
        assert depth_png.mode == "I;16"
    with Image.open(folder / "color" / "0.jpg") as color_jpg:
        assert (color_jpg.format, color_jpg.mode) == ("JPEG", "RGB")

    scene = read_scannet_scene(folder)
    assert isinstance(scene, ScanNetScene) and len(scene) == 5
    assert scene.frame_ids == ids and scene.skipped == []
    np.testing.assert_allclose(scene.poses, poses, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(scene.intrinsic_color[:3, :3], K)
    np.testing.assert_array_equal(scene.intrinsic_color[3], [0, 0, 0, 1])
    np.testing.assert_array_equal(scene.intrinsic_depth[:3, :3], k_depth)
    for frame_id, color, depth in zip(ids, colors, depths):
        got_color = scene.color(frame_id)
        assert got_color.shape == (H, W, 3) and got_color.dtype == np.uint8
        assert np.abs(got_color.astype(int) - color).mean() < 3
        got_depth = scene.depth(frame_id)
        assert got_depth.shape == (H // 2, W // 2) and got_depth.dtype == np.float32
        assert np.abs(got_depth - depth).max() <= 0.0005 + 1e-6
        np.testing.assert_array_equal(got_depth == 0, depth == 0)


def test_intrinsic_depth_defaults_to_colour_and_4x4_is_kept(tmp_path):
    colors, depths, poses = _scene(n=3)
    k4 = np.eye(4)
    k4[:3, :3] = K
    scene = read_scannet_scene(write_scannet_scene(tmp_path / "s", colors, depths, poses, k4))
    np.testing.assert_array_equal(scene.intrinsic_color, k4)
    np.testing.assert_array_equal(scene.intrinsic_depth, k4)


def test_invalid_poses_are_skipped(tmp_path):
    colors, depths, poses = _scene(n=5)
    poses[1] = -np.inf  # ScanNet's mark for lost tracking
    poses[3, 2, 1] = np.nan
    folder = write_scannet_scene(tmp_path / "s", colors, depths, poses, K)
    assert "-inf" in (folder / "pose" / "1.txt").read_text()
    scene = read_scannet_scene(folder)
    assert scene.frame_ids == [0, 2, 4] and scene.skipped == [1, 3] and len(scene) == 3
    np.testing.assert_allclose(scene.poses, poses[[0, 2, 4]], atol=1e-6)
    with pytest.raises(KeyError, match="skipped"):
        scene.depth(1)
    with pytest.raises(KeyError, match="no frame 7"):
        scene.color(7)


def test_writer_rejects_bad_inputs(tmp_path):
    colors, depths, poses = _scene(n=3)
    too_far = [d.copy() for d in depths]
    too_far[2][0, 0] = 65.6
    with pytest.raises(ValueError, match="65.535"):
        write_scannet_scene(tmp_path / "a", colors, too_far, poses, K)
    assert not (tmp_path / "a").exists()  # checked before anything is written
    negative = [d.copy() for d in depths]
    negative[0][0, 0] = -1.0
    with pytest.raises(ValueError, match="use 0 for invalid"):
        write_scannet_scene(tmp_path / "a", colors, negative, poses, K)
    with pytest.raises(ValueError, match="uint8"):
        write_scannet_scene(tmp_path / "a", [c.astype(float) for c in colors], depths, poses, K)
    with pytest.raises(ValueError, match="poses"):
        write_scannet_scene(tmp_path / "a", colors, depths, poses[:2], K)
    with pytest.raises(ValueError, match="distinct"):
        write_scannet_scene(tmp_path / "a", colors, depths, poses, K, frame_ids=[0, 1, 1])
    write_scannet_scene(tmp_path / "a", colors, depths, poses, K)
    with pytest.raises(FileExistsError, match="color"):
        write_scannet_scene(tmp_path / "a", colors, depths, poses, K)


def test_missing_folder_subfolder_and_intrinsic(tmp_path, scene_dir):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        read_scannet_scene(tmp_path / "nowhere")
    (scene_dir / "intrinsic" / "intrinsic_depth.txt").unlink()
    with pytest.raises(FileNotFoundError, match="intrinsic_depth.txt"):
        read_scannet_scene(scene_dir)
    for path in (scene_dir / "pose").iterdir():
        path.unlink()
    (scene_dir / "pose").rmdir()
    with pytest.raises(FileNotFoundError, match="pose"):
        read_scannet_scene(scene_dir)


def test_pose_not_4x4_names_file_and_shape(scene_dir):
    np.savetxt(scene_dir / "pose" / "2.txt", np.eye(4)[:3])
    with pytest.raises(ScanNetFormatError, match=r"2\.txt.*found shape 3x4"):
        read_scannet_scene(scene_dir)
    (scene_dir / "pose" / "2.txt").write_text("1 0 0 0\n0 1 0\n0 0 1 0\n0 0 0 1\n")
    with pytest.raises(ScanNetFormatError, match=r"2\.txt.*lengths \[4, 3, 4, 4\]"):
        read_scannet_scene(scene_dir)
    (scene_dir / "pose" / "2.txt").write_text("1 0 0 0\n0 1 0 0\n0 0 one 0\n0 0 0 1\n")
    with pytest.raises(ScanNetFormatError, match=r"2\.txt.*numbers"):
        read_scannet_scene(scene_dir)
    (scene_dir / "pose" / "2.txt").write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ScanNetFormatError, match=r"2\.txt.*binary"):
        read_scannet_scene(scene_dir)


def test_intrinsic_not_4x4_names_file(scene_dir):
    np.savetxt(scene_dir / "intrinsic" / "intrinsic_color.txt", K)
    with pytest.raises(ScanNetFormatError, match=r"intrinsic_color\.txt.*3x3"):
        read_scannet_scene(scene_dir)


def test_mismatched_frames_name_ids_and_folders(scene_dir):
    (scene_dir / "depth" / "2.png").unlink()
    (scene_dir / "color" / "0.jpg").unlink()
    with pytest.raises(ScanNetFormatError, match=r"color/ lacks frame\(s\) 0; depth/ lacks frame\(s\) 2"):
        read_scannet_scene(scene_dir)


def test_unrelated_files_are_ignored(scene_dir):
    (scene_dir / "color" / ".DS_Store").write_bytes(b"\0")
    (scene_dir / "pose" / "notes.txt").write_text("hello")
    assert read_scannet_scene(scene_dir).frame_ids == [0, 1, 2, 3]


def test_truncated_depth_png_names_file(scene_dir):
    path = scene_dir / "depth" / "1.png"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    scene = read_scannet_scene(scene_dir)  # frames are lazy: reading the folder still works
    with pytest.raises(ScanNetFormatError, match=r"1\.png.*unreadable"):
        scene.depth(1)
    path.write_bytes(data[:20])
    with pytest.raises(ScanNetFormatError, match=r"1\.png.*unreadable"):
        scene.depth(1)


def test_8bit_depth_png_names_file_and_mode(scene_dir):
    Image.fromarray(np.full((H // 2, W // 2), 7, np.uint8)).save(scene_dir / "depth" / "3.png")
    with pytest.raises(ScanNetFormatError, match=r"3\.png.*16-bit.*mode 'L'"):
        read_scannet_scene(scene_dir).depth(3)
    Image.fromarray(np.zeros((H // 2, W // 2, 3), np.uint8)).save(scene_dir / "depth" / "3.png")
    with pytest.raises(ScanNetFormatError, match=r"3\.png.*mode 'RGB'"):
        read_scannet_scene(scene_dir).depth(3)


def test_colour_not_8bit_rgb_names_file_and_mode(scene_dir):
    Image.fromarray(np.full((H, W), 90, np.uint8)).save(scene_dir / "color" / "2.jpg")
    with pytest.raises(ScanNetFormatError, match=r"2\.jpg.*8-bit RGB.*mode 'L'"):
        read_scannet_scene(scene_dir).color(2)
