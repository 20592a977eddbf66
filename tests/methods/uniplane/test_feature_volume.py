import numpy as np
import torch

from semstruct.methods.uniplane.feature_volume import feature_volume
from semstruct.render.raycast import default_intrinsics

W, H, w, h, WALL_Z = 80, 60, 20, 15, 3.0
RNG = np.random.default_rng(0)
FREQ, PHASE = RNG.uniform(1.5, 3.0, (4, 2)), RNG.uniform(0, 2 * np.pi, 4)


def _texture(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(4, ...) smooth random feature of the wall point (x, y, WALL_Z)."""
    return np.sin(FREQ[:, :1, None] * x + FREQ[:, 1:, None] * y + PHASE[:, None, None])


def _pose(x: float) -> np.ndarray:
    pose = np.eye(4)
    pose[0, 3] = x
    return pose  # looks along +z at the wall z = 3


def _feature_maps(K: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Feature maps (V, 4, h, w) of the wall seen by each camera and the feature-resolution intrinsics."""
    Kf = K.copy()
    Kf[0, 0], Kf[1, 1] = K[0, 0] * w / W, K[1, 1] * h / H
    Kf[0, 2], Kf[1, 2] = (K[0, 2] + 0.5) * w / W - 0.5, (K[1, 2] + 0.5) * h / H - 0.5
    v, u = np.mgrid[0:h, 0:w].astype(float)
    maps = [_texture((u - Kf[0, 2]) / Kf[0, 0] * WALL_Z + p[0, 3], (v - Kf[1, 2]) / Kf[1, 1] * WALL_Z) for p in poses]
    return np.stack(maps), Kf


def _bilinear(img: np.ndarray, u: float, v: float) -> np.ndarray:
    u0, v0 = int(np.floor(u)), int(np.floor(v))
    a, b = u - u0, v - v0
    return (1 - a) * (1 - b) * img[:, v0, u0] + a * (1 - b) * img[:, v0, u0 + 1] + (1 - a) * b * img[:, v0 + 1, u0] + a * b * img[:, v0 + 1, u0 + 1]


def _two_views():
    K = default_intrinsics(W, H)
    poses = np.stack([_pose(-0.5), _pose(0.5)])
    maps, Kf = _feature_maps(K, poses)
    return torch.tensor(maps, dtype=torch.float32), K, Kf, poses


ORIGIN, DIMS, VOXEL = np.array([-0.5, -0.5, 1.0]), (3, 3, 5), 0.5  # voxel (1, 1, k) is (0, 0, 1 + k/2)


def test_std_low_on_wall_high_in_free_space():
    feats, K, _, poses = _two_views()
    volume, seen = feature_volume(feats, K, (W, H), poses, ORIGIN, DIMS, VOXEL)
    assert volume.shape == (2 * 4 + 1, *DIMS) and seen.shape == DIMS
    std = volume[4:8]
    on_wall, free = std[:, 1, 1, 4].mean(), std[:, 1, 1, 1].mean()
    assert seen[1, 1, 4] == 2 and seen[1, 1, 1] == 2
    assert on_wall < 0.05 and free > 0.2 and free > 5 * on_wall
    assert torch.allclose(volume[-1, 1, 1, 1], torch.tensor(1.0))


def test_mean_matches_direct_numpy_projection():
    feats, K, Kf, poses = _two_views()
    volume, _ = feature_volume(feats, K, (W, H), poses, ORIGIN, DIMS, VOXEL)
    voxel = ORIGIN + np.array([2, 1, 3]) * VOXEL  # (0.5, 0, 2.5)
    samples = []
    for pose, img in zip(poses, feats.numpy()):
        cam = pose[:3, :3].T @ (voxel - pose[:3, 3])
        samples.append(_bilinear(img, Kf[0, 0] * cam[0] / cam[2] + Kf[0, 2], Kf[1, 1] * cam[1] / cam[2] + Kf[1, 2]))
    samples = np.stack(samples)
    np.testing.assert_allclose(volume[:4, 2, 1, 3].numpy(), samples.mean(0), atol=1e-5)
    np.testing.assert_allclose(volume[4:8, 2, 1, 3].numpy(), samples.std(0), atol=1e-5)


def test_unseen_voxels_are_zero_and_mean_only_variant():
    feats, K, _, poses = _two_views()
    volume, seen = feature_volume(feats, K, (W, H), poses, np.array([20.0, 0.0, 1.0]), (2, 2, 2), VOXEL, use_std=False)
    assert volume.shape == (5, 2, 2, 2)
    assert seen.sum() == 0 and torch.count_nonzero(volume) == 0


def test_differentiable_in_features():
    feats, K, _, poses = _two_views()
    feats.requires_grad_(True)
    volume, _ = feature_volume(feats, K, (W, H), poses, ORIGIN, DIMS, VOXEL)
    volume.sum().backward()
    assert feats.grad is not None and feats.grad.abs().sum() > 0
