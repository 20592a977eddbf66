import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from semstruct.data.synth.rooms import ROOM_SHAPES, random_room
from semstruct.data.synth.trajectories import fragments, free_space, look_rotation, pose_noise, select_keyframes, walkthrough

N = 200


@pytest.fixture(scope="module", params=[(seed, shape) for seed in (0, 1) for shape in ROOM_SHAPES])
def walk(request):
    seed, shape = request.param
    scene = random_room(np.random.default_rng(seed), shape=shape)
    return scene, walkthrough(scene, np.random.default_rng(100 + seed), N)


def assert_rigid(poses):
    R = poses[:, :3, :3]
    np.testing.assert_allclose(R.transpose(0, 2, 1) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    np.testing.assert_array_equal(poses[:, 3], np.broadcast_to([0, 0, 0, 1], (len(poses), 4)))


def test_walkthrough_poses_are_rigid_and_inside_the_free_space(walk):
    scene, poses = walk
    assert poses.shape == (N, 4, 4)
    assert_rigid(poses)
    # 0.3 m clearance for the smooth path, minus a few mm of hand-held jitter.
    assert free_space(scene, poses[:, :2, 3], margin=0.28).all()
    assert (poses[:, 2, 3] >= 1.3).all() and (poses[:, 2, 3] <= 1.7).all()


def test_walkthrough_is_smooth_and_looks_slightly_down(walk):
    _, poses = walk
    steps = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    assert steps.max() < 0.05  # 0.3 m/s at 10 fps is 0.03 m per frame
    assert abs(np.median(steps) - 0.03) < 0.005
    rel = Rotation.from_matrix(poses[:-1, :3, :3].transpose(0, 2, 1) @ poses[1:, :3, :3]).magnitude()
    assert np.rad2deg(rel).max() < 5.0
    forward = poses[:, :3, 2]
    assert (forward[:, 2] < 0).all() and (forward[:, 2] > -0.6).all()
    # Camera y (image down) points roughly down in the world: no large roll.
    assert (poses[:, 2, 1] < -0.7).all()


def test_walkthrough_is_deterministic_and_validates():
    scene = random_room(np.random.default_rng(3))
    a = walkthrough(scene, np.random.default_rng(5), 30, speed=0.5, fps=15)
    np.testing.assert_array_equal(a, walkthrough(scene, np.random.default_rng(5), 30, speed=0.5, fps=15))
    assert walkthrough(scene, np.random.default_rng(5), 1).shape == (1, 4, 4)
    with pytest.raises(ValueError, match="n_frames"):
        walkthrough(scene, np.random.default_rng(5), 0)
    with pytest.raises(ValueError, match="height"):
        walkthrough(scene, np.random.default_rng(5), 10, height=(1.8, 1.2))


def test_long_and_short_walkthroughs():
    scene = random_room(np.random.default_rng(4), shape="l_shaped")
    long = walkthrough(scene, np.random.default_rng(0), 3000)  # 5 minutes, many waypoints
    assert free_space(scene, long[:, :2, 3], margin=0.28).all()
    assert np.linalg.norm(np.diff(long[:, :3, 3], axis=0), axis=1).max() < 0.05
    short = walkthrough(scene, np.random.default_rng(0), 2)
    assert np.linalg.norm(short[1, :3, 3] - short[0, :3, 3]) < 0.05


def test_look_rotation_is_opencv_frame():
    R = look_rotation(np.array([[1.0, 0.0, 0.0]]))[0]
    np.testing.assert_allclose(R, [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-12)


def hand_made(yaw_deg_per_frame: float, step: float, n: int) -> np.ndarray:
    poses = np.tile(np.eye(4), (n, 1, 1))
    poses[:, :3, :3] = Rotation.from_euler("z", (np.arange(n) * yaw_deg_per_frame)[:, None], degrees=True).as_matrix()
    poses[:, 0, 3] = np.arange(n) * step
    return poses


def test_keyframes_follow_the_neuralrecon_rule():
    # Translation 0.04 m per frame: 0.08 is not > 0.1, 0.12 is.
    np.testing.assert_array_equal(select_keyframes(hand_made(0.0, 0.04, 10)), [0, 3, 6, 9])
    # Rotation 4° per frame: 16° > 15° after four frames.
    np.testing.assert_array_equal(select_keyframes(hand_made(4.0, 0.0, 13)), [0, 4, 8, 12])
    # Either criterion triggers; thresholds are parameters.
    np.testing.assert_array_equal(select_keyframes(hand_made(4.0, 0.04, 7)), [0, 3, 6])
    np.testing.assert_array_equal(select_keyframes(hand_made(4.0, 0.0, 7), rotation_deg=5.0), [0, 2, 4, 6])
    # A static camera: only the first frame.
    np.testing.assert_array_equal(select_keyframes(hand_made(0.0, 0.0, 5)), [0])


def test_keyframes_of_a_walkthrough(walk):
    _, poses = walk
    keys = select_keyframes(poses)
    assert keys[0] == 0 and (np.diff(keys) > 0).all()
    assert 10 < len(keys) < N


def test_fragments_are_consecutive_groups():
    keys = np.arange(0, 200, 10)[:20]
    groups = fragments(keys)
    assert [len(g) for g in groups] == [9, 9]
    np.testing.assert_array_equal(np.concatenate(groups), keys[:18])
    assert fragments(keys[:8]) == []
    assert [len(g) for g in fragments(keys, size=5)] == [5, 5, 5, 5]
    with pytest.raises(ValueError):
        fragments(keys, size=0)


def test_pose_noise():
    poses = hand_made(3.0, 0.05, 2000)
    noisy = pose_noise(poses, np.random.default_rng(0), rotation_deg=1.0, translation=0.02)
    assert_rigid(noisy)
    dt = noisy[:, :3, 3] - poses[:, :3, 3]
    np.testing.assert_allclose(dt.std(axis=0), 0.02, rtol=0.1)
    dR = Rotation.from_matrix(noisy[:, :3, :3] @ poses[:, :3, :3].transpose(0, 2, 1)).as_rotvec(degrees=True)
    np.testing.assert_allclose(dR.std(axis=0), 1.0, rtol=0.1)
    np.testing.assert_array_equal(pose_noise(poses, np.random.default_rng(0), 0.0, 0.0), poses)
    with pytest.raises(ValueError):
        pose_noise(poses, np.random.default_rng(0), -1.0, 0.0)
