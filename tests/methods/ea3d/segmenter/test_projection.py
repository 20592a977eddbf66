import numpy as np
import pytest

from semstruct.methods.ea3d.segmenter.projection import project_box_prompt, project_point_prompt
from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import default_intrinsics

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def pinhole(K, pose, point):
    """Hand-written projection: world → camera with the inverse pose, then K."""
    R, C = pose[:3, :3], pose[:3, 3]
    x, y, z = R.T @ (np.asarray(point, float) - C)
    return np.array([K[0, 0] * x / z + K[0, 2], K[1, 1] * y / z + K[1, 2]]), z


def test_project_point_prompt_is_the_pinhole_projection():
    K = default_intrinsics(64, 48)
    poses = np.stack([orbit_pose(a, e) for a, e in [(0, 10), (70, 35), (200, -5)]])
    p = np.array([0.1, -0.2, 0.3])
    uv = project_point_prompt(p, poses, K)
    assert uv.shape == (3, 2)
    for i, pose in enumerate(poses):
        np.testing.assert_allclose(uv[i], pinhole(K, pose, p)[0], atol=1e-9)
    # The origin projects onto the principal point of an orbit camera.
    np.testing.assert_allclose(project_point_prompt(np.zeros(3), poses, K), np.tile(K[:2, 2], (3, 1)), atol=1e-9)
    # A point behind the camera has no click.
    behind = poses[0][:3, 3] * 1.5
    assert np.isnan(project_point_prompt(behind, poses[:1], K)).all()


def test_project_box_prompt_bounds_the_eight_corners():
    K = default_intrinsics(64, 64)
    poses = np.stack([orbit_pose(30, 20), orbit_pose(135, 45)])
    lo, hi = np.array([-0.2, -0.1, 0.0]), np.array([0.3, 0.2, 0.4])
    boxes = project_box_prompt(lo, hi, poses, K)
    for i, pose in enumerate(poses):
        corners = np.array([pinhole(K, pose, [x, y, z])[0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        np.testing.assert_allclose(boxes[i], [*corners.min(0), *corners.max(0)], atol=1e-9)
    # A box around the camera cannot be projected.
    centre = poses[0][:3, 3]
    assert np.isnan(project_box_prompt(centre - 1, centre + 1, poses[:1], K)).all()
    with pytest.raises(ValueError, match="box_min <= box_max"):
        project_box_prompt(hi, lo, poses, K)
    with pytest.raises(ValueError, match=r"poses must have shape \(N, 4, 4\)"):
        project_point_prompt(lo, np.eye(4), K)
