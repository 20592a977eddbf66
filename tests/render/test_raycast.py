import numpy as np
import pytest
import trimesh

from semstruct.data.synth.rooms import random_room
from semstruct.data.synth.trajectories import walkthrough
from semstruct.render.raycast import _prepared, default_intrinsics, render_rgbd, render_sequence, scale_intrinsics
from semstruct.types.plane_scene import PlaneScene
from semstruct.types.rgbd_frame import RGBDFrame

# OpenCV camera looking straight down (z_cam = −Z), image x along +X, image down along −Y.
DOWN = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])


def pose(rotation: np.ndarray, position) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, position
    return out


@pytest.fixture(scope="module")
def floor() -> PlaneScene:
    corners = [[-10, -10, 0], [10, -10, 0], [10, 10, 0], [-10, 10, 0]]
    mesh = trimesh.Trimesh(corners, [[0, 1, 2], [0, 2, 3]], process=False)
    return PlaneScene(mesh, np.array([1, 1], np.int32), np.array([[0.0, 0, 1, 0]]), np.array([0, 0], np.int32))


@pytest.fixture(scope="module")
def room():
    scene = random_room(np.random.default_rng(3))
    return scene, walkthrough(scene, np.random.default_rng(0), 40)


def test_default_intrinsics_are_scannet_like():
    K = default_intrinsics()
    np.testing.assert_allclose(K, [[577.87, 0, 319.5], [0, 577.87, 239.5], [0, 0, 1]])
    np.testing.assert_allclose(scale_intrinsics(K, 0.5), default_intrinsics(320, 240))
    with pytest.raises(ValueError):
        default_intrinsics(0, 480)


def test_floor_seen_from_above_has_exact_depth(floor):
    frame = render_rgbd(floor, default_intrinsics(), pose(DOWN, (0.3, -0.2, 2.0)), 640, 480)
    assert isinstance(frame, RGBDFrame)
    assert frame.depth.dtype == np.float32 and frame.depth.shape == (480, 640)
    assert (frame.depth == 2.0).all()
    assert frame.plane_ids.dtype == np.int32 and (frame.plane_ids == 1).all()
    assert frame.face_ids.dtype == np.int64 and set(np.unique(frame.face_ids)) <= {0, 1}
    assert frame.color.dtype == np.uint8 and frame.color.shape == (480, 640, 3) and frame.color.any(axis=2).all()


def test_misses_are_empty(floor):
    up = DOWN @ np.diag([1.0, -1, -1])  # looking up at the sky
    frame = render_rgbd(floor, default_intrinsics(), pose(up, (0, 0, 1.0)), 64, 48, scale=1.0)
    assert (frame.face_ids == -1).all() and (frame.depth == 0).all()
    assert (frame.plane_ids == 0).all() and (frame.color == 0).all()


def backproject(frame: RGBDFrame, K: np.ndarray, cam_to_world: np.ndarray) -> np.ndarray:
    h, w = frame.depth.shape
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    rays = np.stack([u, v, np.ones_like(u)], -1).reshape(-1, 3) @ np.linalg.inv(K).T
    cam = rays * frame.depth.reshape(-1, 1).astype(np.float64)
    return cam @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]


def test_backprojected_depth_lies_on_the_gt_planes(room):
    scene, poses = room
    K = default_intrinsics(320, 240)
    for i in (0, 25):
        frame = render_rgbd(scene, K, poses[i], 320, 240)
        assert (frame.face_ids >= 0).all(), "a closed room: every ray hits"
        assert (frame.depth > 0).all()
        points = backproject(frame, K, poses[i])
        ids = frame.plane_ids.ravel()
        assert (ids > 0).mean() > 0.5
        plane = scene.planes[ids[ids > 0] - 1]
        residual = np.einsum("pi,pi->p", points[ids > 0], plane[:, :3]) - plane[:, 3]
        assert np.abs(residual).max() < 1e-5
        np.testing.assert_array_equal(frame.plane_ids, scene.face_plane_ids[frame.face_ids])


def test_same_world_point_has_the_same_colour_from_two_cameras(room):
    scene, poses = room
    K = default_intrinsics(320, 240)
    frame = render_rgbd(scene, K, poses[5], 320, 240)
    points = backproject(frame, K, poses[5]).reshape(240, 320, 3)
    # A tiny camera whose centre pixel (10, 10) looks exactly at the point from elsewhere.
    K_small = np.array([[300.0, 0, 10], [0, 300.0, 10], [0, 0, 1]])
    rng = np.random.default_rng(0)
    matched = 0
    for v, u in zip(rng.integers(0, 240, 40), rng.integers(0, 320, 40)):
        target = points[v, u]
        eye = poses[5][:3, 3] + rng.normal(0, 0.3, 3)
        forward = (target - eye) / np.linalg.norm(target - eye)
        right = np.cross(forward, [0, 0, 1.0])
        right /= np.linalg.norm(right)
        other = render_rgbd(scene, K_small, pose(np.stack([right, np.cross(forward, right), forward], 1), eye), 21, 21)
        if other.face_ids[10, 10] != frame.face_ids[v, u]:
            continue  # occluded from the second viewpoint
        matched += 1
        assert np.abs(other.color[10, 10].astype(int) - frame.color[v, u]).max() <= 1
    assert matched >= 20


def test_scale_halves_the_image(room):
    scene, poses = room
    full = render_rgbd(scene, default_intrinsics(), poses[3], 640, 480)
    half = render_rgbd(scene, default_intrinsics(), poses[3], 640, 480, scale=0.5)
    assert half.depth.shape == (240, 320) and half.color.shape == (240, 320, 3)
    direct = render_rgbd(scene, default_intrinsics(320, 240), poses[3], 320, 240)
    np.testing.assert_array_equal(half.depth, direct.depth)
    # Pixel (2u + 0.5, 2v + 0.5) of the full image is pixel (u, v) of the half image: compare the plane labels.
    agree = full.plane_ids[::2, ::2] == half.plane_ids
    assert agree.mean() > 0.95


def test_depth_noise_model(room):
    scene, poses = room
    K = default_intrinsics(320, 240)
    clean = render_rgbd(scene, K, poses[0], 320, 240)
    noisy = render_rgbd(scene, K, poses[0], 320, 240, depth_noise=0.01, rng=np.random.default_rng(0))
    valid = noisy.depth > 0
    assert valid.mean() > 0.9
    z = clean.depth[valid].astype(np.float64)
    normalized = (noisy.depth[valid] - z) / (0.01 * z**2)
    assert abs(normalized.std() - 1.0) < 0.05 and abs(normalized.mean()) < 0.05
    np.testing.assert_array_equal(noisy.plane_ids, clean.plane_ids)
    np.testing.assert_array_equal(noisy.color, clean.color)
    with pytest.raises(ValueError, match="rng"):
        render_rgbd(scene, K, poses[0], 320, 240, depth_noise=0.01)


def test_render_sequence_matches_single_frames_and_caches_the_bvh(room):
    scene, poses = room
    K = default_intrinsics()
    frames = render_sequence(scene, K, poses[:3], 640, 480, scale=0.25)
    quiet = render_sequence(scene, K, poses[:3], 640, 480, progress=False, scale=0.25)
    assert len(frames) == 3 and frames[0].depth.shape == (120, 160)
    for a, b, p in zip(frames, quiet, poses[:3]):
        np.testing.assert_array_equal(a.depth, b.depth)
        np.testing.assert_array_equal(a.color, render_rgbd(scene, K, p, 640, 480, scale=0.25).color)
    assert _prepared(scene) is _prepared(scene)
    with pytest.raises(ValueError, match="poses"):
        render_sequence(scene, K, poses[0], 640, 480)
