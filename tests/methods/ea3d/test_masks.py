import numpy as np
import pytest
import torch

from ea3d_settings import occupancy_config, occupancy_settings

from semstruct.methods.ea3d.masks import (
    MaskViews,
    OccupancyNetwork,
    expected_depth,
    fit_occupancy_fields,
    max_along_ray,
    nerf_occupancy,
    object_mask,
    render_nerf_views,
    render_occupancy_masks,
    rest_mask,
    visible_part_labels,
)
from semstruct.nn.object_field import ray_samples
from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import default_intrinsics

pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


class BallField(torch.nn.Module):
    """Density 50 inside a ball of radius 0.5 at the origin, white albedo."""

    def density(self, x):
        return 50.0 * (x.norm(dim=-1) < 0.5).float()

    def forward(self, x):
        return self.density(x), torch.ones(x.shape[0], 3)


def test_expected_depth_is_the_weighted_mean_depth_and_vanishes_on_empty_rays():
    t = torch.tensor([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]])
    w = torch.tensor([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    h = expected_depth(w, t, eps=0.0 + 1e-12)
    assert h[0].item() == pytest.approx(2.0)
    assert h[1].item() == 0.0
    # with the default ε an opaque ray keeps 2/3 of its depth (o d / (o + ε), o = 1, ε = 0.5)
    assert expected_depth(w, t)[0].item() == pytest.approx(2.0 / 1.5)
    with pytest.raises(ValueError, match="shape"):
        expected_depth(w, t[:, :2])


def test_object_and_rest_masks_follow_eqs_5_4_and_5_5():
    depth = np.array([[[0.0, 1.5], [2.0, 0.2]]])
    m = object_mask(depth, 1.0)
    assert m.tolist() == [[[False, True], [True, False]]]
    s = np.array([[[False, True], [False, True]]])
    assert rest_mask(m, s).tolist() == [[[False, False], [True, False]]]
    two = np.stack([s, np.array([[[False, False], [True, False]]])])
    assert not rest_mask(m, two).any()
    with pytest.raises(ValueError, match="part_masks"):
        rest_mask(m, np.zeros((1, 2, 2, 2), bool))


def test_nerf_occupancy_is_clamped_alpha():
    sigma = torch.tensor([0.0, 1.0, 1e6, -1.0])
    o = nerf_occupancy(sigma, 0.1)
    assert o[0] == 0 and o[2] == 1 and o[3] == 0
    assert o[1].item() == pytest.approx(1 - np.exp(-0.1))


def test_max_along_ray_takes_the_maximum_and_its_gradient_goes_to_the_argmax_sample():
    net = OccupancyNetwork(occupancy_config(seed=3))
    origins = torch.tensor([[0.0, -2.0, 0.0]])
    dirs = torch.tensor([[0.0, 1.0, 0.0]])
    samples = ray_samples(origins, dirs, torch.tensor([1.0]), torch.tensor([3.0]), 16)
    points = samples.points.clone().requires_grad_(True)
    b = max_along_ray(net, points)
    values = net(samples.points.reshape(-1, 3)).detach()
    assert b.item() == pytest.approx(values.max().item())
    b.sum().backward()
    nonzero = points.grad[0].abs().sum(dim=1) > 0
    assert nonzero.sum() == 1 and nonzero.nonzero().item() == values.argmax().item()
    assert samples.delta.item() == pytest.approx(2.0 / 16)
    with pytest.raises(ValueError, match="points"):
        max_along_ray(net, points[0])


def _ring(n=8, elevation=20.0):
    return np.stack([orbit_pose(a, elevation) for a in np.linspace(0, 360, n, endpoint=False)])


def test_render_nerf_views_masks_the_ball_silhouette():
    K = default_intrinsics(24, 24)
    poses = _ring(2)
    views = render_nerf_views(BallField(), poses, K, 24, 24, depth_threshold=1.0)
    assert views.images.dtype == np.uint8 and views.images.shape == (2, 24, 24, 3)
    # the ball (radius 0.5 at distance 2.5) covers a disk of angular radius asin(0.2)
    v, u = np.mgrid[:24, :24]
    ray = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)
    angle = np.arccos(1 / np.linalg.norm(ray, axis=-1))
    inside = angle < np.arcsin(0.5 / 2.5) - 0.02
    outside = angle > np.arcsin(0.5 / 2.5) + 0.04
    assert views.object_mask[0][inside].all() and not views.object_mask[0][outside].any()
    # z-depth of the sphere along each pixel ray: |o + t r| = 0.5 with r of camera-frame z = 1
    r = ray @ poses[0][:3, :3].T
    o = poses[0][:3, 3]
    a, b, c = (r * r).sum(-1), 2 * (r @ o), o @ o - 0.25
    z = (-b - np.sqrt(np.maximum(b * b - 4 * a * c, 0))) / (2 * a)
    assert np.allclose(views.depth[0][inside], z[inside] / 1.5, atol=0.06)


def test_fit_occupancy_fields_separates_a_prompted_half_of_the_ball():
    """The prompted part is the ball's x > 0 half (S from its projection); the rest is the other half."""
    K = default_intrinsics(24, 24)
    poses = _ring(8)
    field = BallField()
    views = render_nerf_views(field, poses, K, 24, 24, depth_threshold=1.0)
    # S: pixels whose first hit on the ball has x > 0
    from semstruct.nn.object_field import ray_box, view_rays

    o, d = view_rays(poses, K, 24, 24)
    d = d / d.norm(dim=-1, keepdim=True)
    b = (o * d).sum(-1)
    c = (o * o).sum(-1) - 0.25
    t = -b - torch.sqrt((b * b - c).clamp_min(0))
    hit = (o + t[..., None] * d)[..., 0] > 0
    s = (hit.reshape(8, 24, 24).numpy() & views.object_mask)[None]
    nets, history = fit_occupancy_fields(
        field, MaskViews(poses, K, s, views.object_mask), occupancy_settings(iterations=150, rays_per_step=512, n_samples=24), occupancy_config(),
        progress=False
    )
    assert len(nets) == 2
    assert history["local"].iloc[-10:].mean() < 0.5 * history["local"].iloc[:10].mean()
    probe = torch.tensor([[0.3, 0.0, 0.0], [-0.3, 0.0, 0.0], [0.0, 0.0, 0.9]])
    with torch.no_grad():
        part, rest = nets[0](probe), nets[1](probe)
    assert part[0] > 0.5 > part[1] and rest[1] > 0.5 > rest[0]
    assert part[2] < 0.5 and rest[2] < 0.5
    labels = visible_part_labels(nets, poses[:1], K, 24, 24)
    masks = render_occupancy_masks(nets, poses[:1], K, 24, 24)
    assert masks.shape == (2, 1, 24, 24) and labels.shape == (1, 24, 24)
    agree = (labels[0] == 0) == s[0, 0]
    assert agree.mean() > 0.9


def test_fit_occupancy_fields_checks_its_inputs():
    K = default_intrinsics(8, 8)
    with pytest.raises(ValueError, match="object_mask"):
        fit_occupancy_fields(BallField(), MaskViews(_ring(2), K, np.zeros((1, 2, 8, 8), bool), np.zeros((2, 8, 7), bool)), occupancy_settings(), occupancy_config())
    with pytest.raises(ValueError, match="iterations"):
        occupancy_settings(iterations=0)
    with pytest.raises(ValueError, match="finest_resolution"):
        occupancy_config(base_resolution=16, finest_resolution=8)
