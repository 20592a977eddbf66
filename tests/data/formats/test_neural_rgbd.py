import numpy as np
import pytest
from PIL import Image

from semstruct.data.formats.neural_rgbd import (
    NeuralRGBDFormatError,
    NeuralRGBDScene,
    neural_rgbd_intrinsics,
    opengl_to_opencv,
    read_neural_rgbd_scene,
    write_neural_rgbd_scene,
)
from semstruct.data.synth.rooms import random_room
from semstruct.data.synth.trajectories import walkthrough
from semstruct.render.raycast import default_intrinsics, render_rgbd

H, W = 48, 64
K = default_intrinsics(W, H)  # principal point at ((W - 1)/2, (H - 1)/2), as the layout needs


def _random_pose(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    pose = np.eye(4)
    pose[:3, :3] = q * np.sign(np.linalg.det(q))
    pose[:3, 3] = rng.normal(size=3) * 3
    return pose


def _scene(n=4, seed=0):
    rng = np.random.default_rng(seed)
    colors = [rng.integers(0, 256, size=(H, W, 3)).astype(np.uint8) for _ in range(n)]  # PNG is lossless
    depths = []
    for _ in range(n):
        depth = rng.uniform(0.3, 9.0, size=(H, W))
        depth[rng.random(depth.shape) < 0.1] = 0.0  # invalid pixels
        depths.append(depth)
    poses = np.stack([_random_pose(rng) for _ in range(n)])
    return colors, depths, poses


@pytest.fixture
def scene_dir(tmp_path):
    colors, depths, poses = _scene()
    return write_neural_rgbd_scene(tmp_path / "breakfast_room", colors, depths, poses, K)


def test_opengl_to_opencv_flips_camera_y_and_z_and_is_an_involution():
    pose = _random_pose(np.random.default_rng(3))
    flipped = opengl_to_opencv(pose)
    np.testing.assert_array_equal(flipped[:, 0], pose[:, 0])
    np.testing.assert_array_equal(flipped[:, 1:3], -pose[:, 1:3])
    np.testing.assert_array_equal(flipped[:, 3], pose[:, 3])
    np.testing.assert_array_equal(opengl_to_opencv(flipped), pose)


def test_intrinsics_put_the_principal_point_at_the_image_centre():
    expected = [[554.25, 0, 319.5], [0, 554.25, 239.5], [0, 0, 1]]
    np.testing.assert_array_equal(neural_rgbd_intrinsics(554.25, 640, 480), expected)
    with pytest.raises(ValueError, match="focal"):
        neural_rgbd_intrinsics(0.0, 640, 480)


def test_round_trip(tmp_path):
    colors, depths, poses = _scene(n=5)
    trainval = poses.copy()
    trainval[:, :3, 3] += 0.01
    folder = write_neural_rgbd_scene(tmp_path / "s", colors, depths, poses, K, trainval_poses=trainval)
    assert sorted(p.name for p in (folder / "images").iterdir()) == sorted(f"img{i}.png" for i in range(5))
    assert sorted(p.name for p in (folder / "depth_filtered").iterdir()) == sorted(f"depth{i}.png" for i in range(5))
    assert float((folder / "focal.txt").read_text()) == K[0, 0]
    # poses.txt holds OpenGL camera-to-world matrices, 4 lines per camera.
    stored = np.loadtxt(folder / "poses.txt").reshape(-1, 4, 4)
    np.testing.assert_array_equal(stored, poses @ np.diag([1.0, -1.0, -1.0, 1.0]))
    with Image.open(folder / "depth_filtered" / "depth4.png") as depth_png:
        assert depth_png.mode == "I;16"

    scene = read_neural_rgbd_scene(folder)
    assert isinstance(scene, NeuralRGBDScene) and len(scene) == 5
    assert scene.frame_ids == [0, 1, 2, 3, 4] and scene.skipped == []
    assert scene.image_size == (W, H) and scene.depth_scale == 1000.0
    assert (scene.pose_file, scene.depth_folder) == ("poses.txt", "depth_filtered")
    np.testing.assert_allclose(scene.poses, poses, rtol=0, atol=1e-9)
    np.testing.assert_allclose(scene.K, K, rtol=0, atol=1e-12)
    for frame_id, color, depth in zip(scene.frame_ids, colors, depths):
        np.testing.assert_array_equal(scene.color(frame_id), color)
        got_depth = scene.depth(frame_id)
        assert got_depth.shape == (H, W) and got_depth.dtype == np.float32
        assert np.abs(got_depth - depth).max() <= 0.0005 + 1e-6
        np.testing.assert_array_equal(got_depth == 0, depth == 0)

    other = read_neural_rgbd_scene(folder, pose_file="trainval_poses.txt")
    np.testing.assert_allclose(other.poses, trainval, rtol=0, atol=1e-9)


def test_other_depth_folder(tmp_path):
    colors, depths, poses = _scene(n=2)
    folder = write_neural_rgbd_scene(tmp_path / "s", colors, depths, poses, K, depth_folder="depth")
    with pytest.raises(FileNotFoundError, match="depth_filtered"):
        read_neural_rgbd_scene(folder)
    scene = read_neural_rgbd_scene(folder, depth_folder="depth")
    assert np.abs(scene.depth(1) - depths[1]).max() <= 0.0005 + 1e-6
    with pytest.raises(ValueError, match="depth_folder"):
        read_neural_rgbd_scene(folder, depth_folder="depths")


def _back_project(depth, K, cam_to_world):
    v, u = np.nonzero(depth > 0)
    rays = np.column_stack([u, v, np.ones(len(u))]) @ np.linalg.inv(K).T
    points = rays * depth[v, u, None].astype(np.float64)
    return points @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]


def test_rendered_frame_back_projects_to_the_same_points(tmp_path):
    room = random_room(np.random.default_rng(0))
    pose = walkthrough(room, np.random.default_rng(1), 3)[1]
    frame = render_rgbd(room, K, pose, W, H)
    assert (frame.depth > 0).mean() > 0.9
    folder = write_neural_rgbd_scene(tmp_path / "s", [frame.color], [frame.depth], pose[None], K)
    scene = read_neural_rgbd_scene(folder)
    expected = _back_project(frame.depth, K, pose)
    got = _back_project(scene.depth(0), scene.K, scene.poses[0])
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-3)  # millimetre depth quantisation

    # The reference's own reading of the files (nerf_helpers.get_rays_np): OpenGL rays
    # ((u + 0.5 - W/2)/f, -(v + 0.5 - H/2)/f, -1) rotated by the stored pose, times depth.
    c2w = np.loadtxt(folder / "poses.txt")
    focal = float((folder / "focal.txt").read_text())
    depth = np.array(Image.open(folder / "depth_filtered" / "depth0.png")).astype(np.float64) / 1000.0
    v, u = np.nonzero(depth > 0)
    dirs = np.column_stack([(u + 0.5 - W * 0.5) / focal, -(v + 0.5 - H * 0.5) / focal, -np.ones(len(u))])
    reference = (dirs * depth[v, u, None]) @ c2w[:3, :3].T + c2w[:3, 3]
    np.testing.assert_allclose(reference, expected, rtol=0, atol=1e-3)


def test_nan_poses_are_skipped(tmp_path):
    colors, depths, poses = _scene(n=4)
    poses[1, 2, 2] = np.nan
    poses[3] = -np.inf
    folder = write_neural_rgbd_scene(tmp_path / "s", colors, depths, poses, K)
    lines = (folder / "poses.txt").read_text().splitlines()
    assert len(lines) == 16 and all(line.split() == ["nan"] * 4 for line in lines[4:8] + lines[12:16])
    scene = read_neural_rgbd_scene(folder)
    assert scene.frame_ids == [0, 2] and scene.skipped == [1, 3]
    np.testing.assert_allclose(scene.poses, poses[[0, 2]], atol=1e-9)
    with pytest.raises(KeyError, match="skipped"):
        scene.color(1)
    with pytest.raises(KeyError, match="no frame 8"):
        scene.depth(8)


def test_writer_rejects_bad_inputs(tmp_path):
    colors, depths, poses = _scene(n=3)
    too_far = [d.copy() for d in depths]
    too_far[2][0, 0] = 65.6
    with pytest.raises(ValueError, match="65.535"):
        write_neural_rgbd_scene(tmp_path / "a", colors, too_far, poses, K)
    assert not (tmp_path / "a").exists()  # checked before anything is written
    with pytest.raises(ValueError, match="use 0 for invalid"):
        write_neural_rgbd_scene(tmp_path / "a", colors, [-d for d in depths], poses, K)
    with pytest.raises(ValueError, match="uint8"):
        write_neural_rgbd_scene(tmp_path / "a", [c.astype(float) for c in colors], depths, poses, K)
    with pytest.raises(ValueError, match="poses"):
        write_neural_rgbd_scene(tmp_path / "a", colors, depths, poses[:2], K)
    with pytest.raises(ValueError, match="trainval_poses"):
        write_neural_rgbd_scene(tmp_path / "a", colors, depths, poses, K, trainval_poses=poses[:1])
    off_centre = K.copy()
    off_centre[0, 2] += 1.0
    with pytest.raises(ValueError, match="principal point"):
        write_neural_rgbd_scene(tmp_path / "a", colors, depths, poses, off_centre)
    anisotropic = K.copy()
    anisotropic[1, 1] *= 1.01
    with pytest.raises(ValueError, match="fx == fy"):
        write_neural_rgbd_scene(tmp_path / "a", colors, depths, poses, anisotropic)
    assert not (tmp_path / "a").exists()
    write_neural_rgbd_scene(tmp_path / "a", colors, depths, poses, K)
    with pytest.raises(FileExistsError, match="images"):
        write_neural_rgbd_scene(tmp_path / "a", colors, depths, poses, K)


def test_missing_folder_subfolder_focal_and_poses(tmp_path, scene_dir):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        read_neural_rgbd_scene(tmp_path / "nowhere")
    (scene_dir / "trainval_poses.txt").unlink()
    with pytest.raises(FileNotFoundError, match="trainval_poses.txt"):
        read_neural_rgbd_scene(scene_dir, pose_file="trainval_poses.txt")
    (scene_dir / "poses.txt").unlink()
    with pytest.raises(FileNotFoundError, match="poses.txt"):
        read_neural_rgbd_scene(scene_dir)
    (scene_dir / "focal.txt").unlink()
    with pytest.raises(FileNotFoundError, match="focal.txt"):
        read_neural_rgbd_scene(scene_dir)
    for path in (scene_dir / "images").iterdir():
        path.unlink()
    (scene_dir / "images").rmdir()
    with pytest.raises(FileNotFoundError, match="images"):
        read_neural_rgbd_scene(scene_dir)


def test_truncated_poses_names_file(scene_dir):
    path = scene_dir / "poses.txt"
    text = path.read_text()
    lines = text.splitlines(keepends=True)
    path.write_text("".join(lines[:14]))  # cut between lines
    with pytest.raises(NeuralRGBDFormatError, match=r"poses\.txt: expected 4 rows per camera.*found 14 rows"):
        read_neural_rgbd_scene(scene_dir)
    path.write_text("".join(lines[:15]) + " ".join(lines[15].split()[:2]))  # cut inside a line
    with pytest.raises(NeuralRGBDFormatError, match=r"poses\.txt: line 16: expected 4 numbers, found 2"):
        read_neural_rgbd_scene(scene_dir)
    path.write_text("".join(lines[:12]))  # a whole camera lost
    with pytest.raises(NeuralRGBDFormatError, match=r"poses\.txt: mismatched frames: 3 cameras for 4 frames"):
        read_neural_rgbd_scene(scene_dir)
    path.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(NeuralRGBDFormatError, match=r"poses\.txt.*binary"):
        read_neural_rgbd_scene(scene_dir)


def test_bad_focal_names_file(scene_dir):
    (scene_dir / "focal.txt").write_text("554.2 554.2\n")
    with pytest.raises(NeuralRGBDFormatError, match=r"focal\.txt.*one positive number"):
        read_neural_rgbd_scene(scene_dir)
    (scene_dir / "focal.txt").write_text("")
    with pytest.raises(NeuralRGBDFormatError, match=r"focal\.txt"):
        read_neural_rgbd_scene(scene_dir)


def test_mismatched_frames_name_ids_and_folders(scene_dir):
    (scene_dir / "depth_filtered" / "depth2.png").unlink()
    (scene_dir / "images" / "img0.png").unlink()
    with pytest.raises(
        NeuralRGBDFormatError, match=r"images/ lacks frame\(s\) 0; depth_filtered/ lacks frame\(s\) 2"
    ):
        read_neural_rgbd_scene(scene_dir)


def test_unrelated_files_are_ignored(scene_dir):
    (scene_dir / "images" / ".DS_Store").write_bytes(b"\0")
    (scene_dir / "depth_filtered" / "notes.txt").write_text("hello")
    assert read_neural_rgbd_scene(scene_dir).frame_ids == [0, 1, 2, 3]


def test_depth_png_of_wrong_dtype_names_file_and_mode(scene_dir):
    Image.fromarray(np.full((H, W), 7, np.uint8)).save(scene_dir / "depth_filtered" / "depth3.png")
    with pytest.raises(NeuralRGBDFormatError, match=r"depth3\.png.*16-bit.*mode 'L'"):
        read_neural_rgbd_scene(scene_dir).depth(3)
    Image.fromarray(np.zeros((H, W, 3), np.uint8)).save(scene_dir / "depth_filtered" / "depth3.png")
    with pytest.raises(NeuralRGBDFormatError, match=r"depth3\.png.*mode 'RGB'"):
        read_neural_rgbd_scene(scene_dir).depth(3)


def test_truncated_depth_png_and_bad_colour_name_file(scene_dir):
    path = scene_dir / "depth_filtered" / "depth1.png"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    scene = read_neural_rgbd_scene(scene_dir)  # frames are lazy: reading the folder still works
    with pytest.raises(NeuralRGBDFormatError, match=r"depth1\.png.*unreadable"):
        scene.depth(1)
    Image.fromarray(np.full((H, W), 90, np.uint8)).save(scene_dir / "images" / "img2.png")
    with pytest.raises(NeuralRGBDFormatError, match=r"img2\.png.*8-bit RGB.*mode 'L'"):
        scene.color(2)
