import numpy as np
import pytest

from semstruct.data.synth.geometric_prior import DepthErrorModel, DUSt3RPrior, observe
from semstruct.geometry.camera import backproject, normals_from_depth

K = np.array([[100.0, 0, 32.0], [0, 100.0, 24.0], [0, 0, 1]])


def _looking_down(height=2.0):
    """Camera at (0, 0, height) looking straight down (OpenCV frame: z forward = world −Z)."""
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1]], float)
    pose[:3, 3] = [0, 0, height]
    return pose


def test_backprojected_floor_lies_on_the_floor_and_normals_point_up():
    depth = np.full((48, 64), 2.0)
    depth[0, 0] = 0.0
    pose = _looking_down()
    points, pixel = backproject(depth, K, pose)
    assert len(points) == 48 * 64 - 1 and 0 not in pixel
    np.testing.assert_allclose(points[:, 2], 0.0, atol=1e-12)
    normals = normals_from_depth(depth, K, pose)
    inner = normals[2:-2, 2:-2].reshape(-1, 3)
    np.testing.assert_allclose(inner, np.tile([0, 0, 1.0], (len(inner), 1)), atol=1e-9)


def test_observe_keeps_labels_with_their_pixels():
    depth = np.full((48, 64), 2.0)
    ids = np.arange(48 * 64).reshape(48, 64)
    cloud = observe(depth, K, _looking_down(), ids % 7, ids, frame_index=3, stride=2)
    assert np.all(cloud.plane_ids == cloud.pixel) and np.all(cloud.semantics == cloud.pixel % 7)
    v, u = np.divmod(cloud.pixel, 64)
    assert np.all(v % 2 == 0) and np.all(u % 2 == 0) and np.all(cloud.frame == 3)


def test_depth_error_model():
    rng = np.random.default_rng(0)
    depth = np.full((60, 80), 3.0)
    depth[:, 40:] = 1.5
    depth[0] = 0.0
    assert np.array_equal(DepthErrorModel(strength=0.0).apply(depth, rng), depth)
    noisy = DepthErrorModel().apply(depth, rng)
    assert np.array_equal(noisy > 0, depth > 0)
    rel = np.abs(noisy[depth > 0] / depth[depth > 0] - 1)
    assert 0 < np.median(rel) < 0.3
    stronger = DepthErrorModel(strength=3.0).apply(depth, np.random.default_rng(0))
    again = DepthErrorModel(strength=1.0).apply(depth, np.random.default_rng(0))
    assert np.abs(stronger - depth).mean() > np.abs(again - depth).mean()


def test_dust3r_adapter_reports_what_is_missing(tmp_path):
    with pytest.raises(FileNotFoundError, match="DUSt3R checkpoint not found"):
        DUSt3RPrior(tmp_path / "none.pth")
    ckpt = tmp_path / "model.pth"
    ckpt.write_bytes(b"0")
    with pytest.raises(ImportError, match="needs the dust3r package"):
        DUSt3RPrior(ckpt)
