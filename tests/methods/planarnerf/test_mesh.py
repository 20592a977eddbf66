"""Tests of semstruct.methods.planarnerf.mesh.cull_to_views and semstruct.methods.planarnerf.views."""

import numpy as np
import planarnerf_settings
import torch

from semstruct.methods.planarnerf.mesh import cull_to_views
from semstruct.methods.planarnerf.views import render_field_view

K = np.array([[20.0, 0.0, 9.5], [0.0, 20.0, 7.5], [0.0, 0.0, 1.0]])


def _grid_mesh(z: float, n: int = 21, extent: float = 4.0):
    """A square grid mesh in the plane ``z`` over ``[-extent/2, extent/2]²`` (world), vertices (n², 3), faces (2(n−1)², 3)."""
    xs = np.linspace(-extent / 2, extent / 2, n)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    verts = np.stack([gx.ravel(), gy.ravel(), np.full(n * n, z)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    return verts, np.concatenate([np.stack([a, b, c], 1), np.stack([b, d, c], 1)])


def _camera_looking_down(height: float) -> np.ndarray:
    """Camera-to-world pose at (0, 0, height) whose +z (OpenCV forward) points to −z world."""
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = [0.0, 0.0, height]
    return pose


def test_culling_keeps_the_seen_part_and_drops_what_lies_behind_the_observed_surface():
    verts, faces = _grid_mesh(0.0)
    labels = np.arange(len(verts))
    pose = _camera_looking_down(1.0)
    depth = np.full((1, 16, 20), 1.0)  # the camera saw the plane z = 0 one metre below it
    v, f, lab = cull_to_views(verts, faces, labels, K, pose[None], depth, margin=0.1)
    # the frustum at 1 m covers x in [-0.5, 0.5], y in [-0.4, 0.4]: every kept vertex is inside it
    assert len(v) > 4 and np.all(np.abs(v[:, 0]) <= 0.5 + 1e-9) and np.all(np.abs(v[:, 1]) <= 0.4 + 1e-9)
    np.testing.assert_array_equal(verts[lab], v)  # labels follow their vertices
    assert f.max() < len(v) and f.min() >= 0
    # a plane 0.5 m behind the observed surface is not seen; 0.05 m behind is within the margin
    hidden, hidden_faces = _grid_mesh(-0.5)
    assert len(cull_to_views(hidden, hidden_faces, labels, K, pose[None], depth, margin=0.1)[0]) == 0
    near, near_faces = _grid_mesh(-0.05)
    assert len(cull_to_views(near, near_faces, labels, K, pose[None], depth, margin=0.1)[0]) == len(v)
    # invalid depth observes nothing
    assert len(cull_to_views(verts, faces, labels, K, pose[None], np.zeros((1, 16, 20)))[0]) == 0


def test_culling_checks_the_depth_stack():
    verts, faces = _grid_mesh(0.0)
    try:
        cull_to_views(verts, faces, np.zeros(len(verts)), K, np.eye(4)[None], np.ones((2, 16, 20)))
    except ValueError as err:
        assert "depths must be (N, H, W) with N = 1" in str(err)
    else:
        raise AssertionError("a depth stack of the wrong length must be refused")


class PlaneField(torch.nn.Module):
    """SDF of the floor z = 0 in truncation units, colour red, plane class 1 of 3."""

    def __init__(self):
        super().__init__()
        self.config = planarnerf_settings.field()
        self.block_plane_gradients = True

    def forward(self, x):
        logits = torch.zeros((*x.shape[:-1], 3))
        logits[..., 1] = 5.0
        rgb = torch.zeros((*x.shape[:-1], 3))
        rgb[..., 0] = 1.0
        return {"sdf": x[..., 2] / self.config.trunc, "rgb": rgb, "plane_logits": logits}


def test_rendered_view_of_a_floor_has_its_depth_colour_and_class():
    view = render_field_view(PlaneField(), K, _camera_looking_down(1.0), 20, 16, near=0.05, far=3.0, n_samples=256, chunk=100)
    assert view["depth"].shape == (16, 20) and view["rgb"].shape == (16, 20, 3)
    # z-depth of the floor is 1 m at every pixel (camera z is the optical axis); sample spacing is ~1.2 cm
    np.testing.assert_allclose(view["depth"], 1.0, atol=0.02)
    np.testing.assert_allclose(view["rgb"][..., 0], 1.0, atol=0.02)
    np.testing.assert_array_equal(view["plane"], 1)
    # looking up, the camera sees nothing
    up = _camera_looking_down(1.0)
    up[:3, :3] = np.eye(3)
    assert (render_field_view(PlaneField(), K, up, 20, 16, near=0.05, far=3.0, n_samples=64)["plane"] == -1).all()
