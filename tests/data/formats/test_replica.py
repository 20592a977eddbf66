import numpy as np
import pytest
from PIL import Image

from semstruct.data.formats.replica import (
    REPLICA_DEPTH_SCALE,
    REPLICA_IMAGE_SIZE,
    REPLICA_K,
    ReplicaFormatError,
    ReplicaScene,
    read_replica_scene,
    write_replica_scene,
)
from semstruct.data.synth.rooms import random_room
from semstruct.data.synth.trajectories import walkthrough
from semstruct.render.raycast import default_intrinsics, render_rgbd

H, W = 48, 64
K = default_intrinsics(W, H)
STEP = 1.0 / REPLICA_DEPTH_SCALE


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
        depth = rng.uniform(0.3, 9.9, size=(H, W))
        depth[rng.random(depth.shape) < 0.1] = 0.0  # invalid pixels
        depths.append(depth)
    poses = np.stack([_random_pose(rng) for _ in range(n)])
    return colors, depths, poses


def _read(folder, **kwargs):
    return read_replica_scene(folder, K, (W, H), **kwargs)


@pytest.fixture
def scene_dir(tmp_path):
    colors, depths, poses = _scene()
    return write_replica_scene(tmp_path / "room0", colors, depths, poses, K)


def test_defaults_are_nice_slam_replica_camera():
    assert REPLICA_DEPTH_SCALE == 6553.5
    assert REPLICA_IMAGE_SIZE == (1200, 680)
    np.testing.assert_array_equal(REPLICA_K, [[600, 0, 599.5], [0, 600, 339.5], [0, 0, 1]])


def test_round_trip(tmp_path):
    colors, depths, poses = _scene(n=5)
    folder = write_replica_scene(tmp_path / "s", colors, depths, poses, K)
    assert sorted(p.name for p in (folder / "results").iterdir()) == sorted(
        [f"frame{i:06d}.jpg" for i in range(5)] + [f"depth{i:06d}.png" for i in range(5)]
    )
    lines = (folder / "traj.txt").read_text().splitlines()
    assert len(lines) == 5 and all(len(line.split()) == 16 for line in lines)
    # traj.txt holds OpenCV camera-to-world matrices row-major, unflipped.
    np.testing.assert_array_equal(np.array(lines[2].split(), float).reshape(4, 4), poses[2])
    with Image.open(folder / "results" / "depth000004.png") as depth_png:
        assert depth_png.mode == "I;16"
    with Image.open(folder / "results" / "frame000000.jpg") as color_jpg:
        assert (color_jpg.format, color_jpg.mode) == ("JPEG", "RGB")

    scene = _read(folder)
    assert isinstance(scene, ReplicaScene) and len(scene) == 5
    assert scene.frame_ids == [0, 1, 2, 3, 4] and scene.skipped == []
    assert scene.image_size == (W, H) and scene.depth_scale == REPLICA_DEPTH_SCALE
    np.testing.assert_allclose(scene.poses, poses, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(scene.K, K)
    for frame_id, color, depth in zip(scene.frame_ids, colors, depths):
        got_color = scene.color(frame_id)
        assert got_color.shape == (H, W, 3) and got_color.dtype == np.uint8
        assert np.abs(got_color.astype(int) - color).mean() < 3
        got_depth = scene.depth(frame_id)
        assert got_depth.shape == (H, W) and got_depth.dtype == np.float32
        assert np.abs(got_depth - depth).max() <= STEP / 2 + 1e-6
        np.testing.assert_array_equal(got_depth == 0, depth == 0)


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
    folder = write_replica_scene(tmp_path / "s", [frame.color], [frame.depth], pose[None], K)
    scene = _read(folder)
    expected = _back_project(frame.depth, K, pose)
    got = _back_project(scene.depth(0), scene.K, scene.poses[0])
    # Depth quantisation (half a step along z) scaled by the ray length.
    np.testing.assert_allclose(got, expected, rtol=0, atol=STEP)

    # NICE-SLAM's own reading of the files: flip the y/z columns of the traj.txt pose and
    # cast OpenGL rays ((u - cx)/fx, -(v - cy)/fy, -1) scaled by depth.
    c2w = np.loadtxt(folder / "traj.txt").reshape(4, 4)
    c2w[:3, 1] *= -1
    c2w[:3, 2] *= -1
    depth = np.array(Image.open(folder / "results" / "depth000000.png")).astype(np.float64) / 6553.5
    v, u = np.nonzero(depth > 0)
    dirs = np.column_stack([(u - K[0, 2]) / K[0, 0], -(v - K[1, 2]) / K[1, 1], -np.ones(len(u))])
    nice_slam = (dirs * depth[v, u, None]) @ c2w[:3, :3].T + c2w[:3, 3]
    np.testing.assert_allclose(nice_slam, expected, rtol=0, atol=STEP)


def test_invalid_poses_are_skipped(tmp_path):
    colors, depths, poses = _scene(n=4)
    poses[2, 0, 3] = np.nan
    scene = _read(write_replica_scene(tmp_path / "s", colors, depths, poses, K))
    assert scene.frame_ids == [0, 1, 3] and scene.skipped == [2]
    np.testing.assert_allclose(scene.poses, poses[[0, 1, 3]], atol=1e-9)
    with pytest.raises(KeyError, match="skipped"):
        scene.depth(2)
    with pytest.raises(KeyError, match="no frame 9"):
        scene.color(9)


def test_writer_rejects_bad_inputs(tmp_path):
    colors, depths, poses = _scene(n=3)
    too_far = [d.copy() for d in depths]
    too_far[1][0, 0] = 10.01
    with pytest.raises(ValueError, match="beyond the 10.000 m"):
        write_replica_scene(tmp_path / "a", colors, too_far, poses, K)
    assert not (tmp_path / "a").exists()  # checked before anything is written
    negative = [d.copy() for d in depths]
    negative[0][0, 0] = -1.0
    with pytest.raises(ValueError, match="use 0 for invalid"):
        write_replica_scene(tmp_path / "a", colors, negative, poses, K)
    with pytest.raises(ValueError, match="uint8"):
        write_replica_scene(tmp_path / "a", [c.astype(float) for c in colors], depths, poses, K)
    with pytest.raises(ValueError, match="poses"):
        write_replica_scene(tmp_path / "a", colors, depths, poses[:2], K)
    with pytest.raises(ValueError, match=r"depths\[2\] must have shape"):
        write_replica_scene(tmp_path / "a", colors, [*depths[:2], depths[2][::2, ::2]], poses, K)
    with pytest.raises(ValueError, match="K must be"):
        write_replica_scene(tmp_path / "a", colors, depths, poses, K[:2])
    assert not (tmp_path / "a").exists()
    write_replica_scene(tmp_path / "a", colors, depths, poses, K)
    with pytest.raises(FileExistsError, match="results"):
        write_replica_scene(tmp_path / "a", colors, depths, poses, K)


def test_missing_folder_results_and_traj(tmp_path, scene_dir):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        _read(tmp_path / "nowhere")
    (scene_dir / "traj.txt").unlink()
    with pytest.raises(FileNotFoundError, match="traj.txt"):
        _read(scene_dir)
    for path in (scene_dir / "results").iterdir():
        path.unlink()
    (scene_dir / "results").rmdir()
    with pytest.raises(FileNotFoundError, match="results"):
        _read(scene_dir)


def test_truncated_traj_names_file_and_line(scene_dir):
    path = scene_dir / "traj.txt"
    text = path.read_text()
    path.write_text(text[: len(text) - 40])  # cut inside the last line
    with pytest.raises(ReplicaFormatError, match=r"traj\.txt: line 4: expected 16 numbers.*found \d+"):
        _read(scene_dir)
    path.write_text("".join(text.splitlines(keepends=True)[:3]))  # a whole line lost
    with pytest.raises(ReplicaFormatError, match=r"traj\.txt: mismatched frames: 3 poses for 4 frames"):
        _read(scene_dir)
    path.write_text(text.replace(text.split()[5], "one", 1))
    with pytest.raises(ReplicaFormatError, match=r"traj\.txt: line 1: expected 16 numbers"):
        _read(scene_dir)
    path.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(ReplicaFormatError, match=r"traj\.txt.*binary"):
        _read(scene_dir)


def test_mismatched_frames_name_ids(scene_dir):
    (scene_dir / "results" / "depth000002.png").unlink()
    (scene_dir / "results" / "frame000000.jpg").unlink()
    with pytest.raises(
        ReplicaFormatError, match=r"frame\*\.jpg lacks frame\(s\) 0; results/depth\*\.png lacks frame\(s\) 2"
    ):
        _read(scene_dir)


def test_extra_traj_lines_are_a_count_mismatch(scene_dir):
    path = scene_dir / "traj.txt"
    path.write_text(path.read_text() + path.read_text().splitlines()[0] + "\n")
    with pytest.raises(ReplicaFormatError, match="5 poses for 4 frames"):
        _read(scene_dir)


def test_wrong_image_size_names_file(scene_dir):
    with pytest.raises(ReplicaFormatError, match=r"depth000000\.png.*64x48.*1200x680"):
        read_replica_scene(scene_dir)  # NICE-SLAM defaults


def test_unrelated_files_are_ignored(scene_dir):
    (scene_dir / "results" / ".DS_Store").write_bytes(b"\0")
    (scene_dir / "results" / "mesh.ply").write_text("ply")
    assert _read(scene_dir).frame_ids == [0, 1, 2, 3]


def test_depth_png_of_wrong_dtype_names_file_and_mode(scene_dir):
    Image.fromarray(np.full((H, W), 7, np.uint8)).save(scene_dir / "results" / "depth000003.png")
    with pytest.raises(ReplicaFormatError, match=r"depth000003\.png.*16-bit.*mode 'L'"):
        _read(scene_dir).depth(3)
    Image.fromarray(np.zeros((H, W, 3), np.uint8)).save(scene_dir / "results" / "depth000003.png")
    with pytest.raises(ReplicaFormatError, match=r"depth000003\.png.*mode 'RGB'"):
        _read(scene_dir).depth(3)


def test_truncated_depth_png_names_file(scene_dir):
    path = scene_dir / "results" / "depth000001.png"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    scene = _read(scene_dir)  # frames are lazy: reading the folder still works
    with pytest.raises(ReplicaFormatError, match=r"depth000001\.png.*unreadable"):
        scene.depth(1)
