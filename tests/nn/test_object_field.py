import math

import numpy as np
import pytest
import torch
import trimesh

from semstruct.nn.object_field import (
    ObjectField,
    ObjectFieldConfig,
    export_mesh,
    extract_object_mesh,
    ray_box,
    ray_samples,
    render_rays,
    render_views,
    view_rays,
)
from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import default_intrinsics

pytestmark = pytest.mark.usefixtures("one_torch_thread")


class ConstantField:
    """``σ`` inside the ball of radius ``radius`` (everywhere for ``radius=None``), colour ``rgb``."""

    def __init__(self, sigma, rgb=(0.2, 0.4, 0.6), radius=None):
        self.sigma, self.rgb, self.radius = sigma, torch.tensor(rgb), radius

    def __call__(self, x):
        inside = torch.ones(len(x), dtype=torch.bool) if self.radius is None else x.norm(dim=-1) < self.radius
        return torch.where(inside, self.sigma, 0.0), self.rgb.expand(len(x), 3)


class SphereDensity(torch.nn.Module):
    """Smooth analytic density ``100 (ρ − ‖x‖) + 10``, so the level set 10 is the sphere of radius ``ρ``."""

    def __init__(self, radius=0.6, rgb=(0.2, 0.4, 0.6)):
        super().__init__()
        self.radius, self.rgb = radius, torch.tensor(rgb)

    def density(self, x):
        return (100.0 * (self.radius - x.norm(dim=-1)) + 10.0).clamp_min(0.0)

    def forward(self, x):
        return self.density(x), self.rgb.expand(len(x), 3)


SMALL = ObjectFieldConfig(levels=4, log2_table=12, base_resolution=8, finest_resolution=32, hidden_dim=16)


def test_constant_density_opacity_matches_closed_form_transmittance():
    sigma = 1.7
    origins = torch.zeros(5, 3)
    dirs = torch.tensor([[1.0, 0, 0], [0, 2.0, 0], [0, 0, 0.5], [1, 1, 1], [3, 0, 4]])
    near = torch.tensor([0.0, 0.1, 0.5, 0.2, 0.0])
    far = torch.tensor([1.0, 0.6, 2.5, 0.9, 0.3])
    out = render_rays(ConstantField(sigma), origins, dirs, near, far, 8)
    length = (far - near) * dirs.norm(dim=-1)  # δ is measured in world units
    torch.testing.assert_close(out.opacity, 1 - torch.exp(-sigma * length))
    torch.testing.assert_close(out.weights.sum(1), out.opacity)
    assert out.rgb.shape == (5, 3) and out.depth.shape == (5,) and out.weights.shape == (5, 8)
    # Jittered samples change where the field is evaluated, not the quadrature of a constant field.
    jittered = render_rays(ConstantField(sigma), origins, dirs, near, far, 8, perturb=True, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(jittered.opacity, out.opacity)
    # The returned t are the samples' ray parameters: bin centres, or one draw inside each bin.
    bins = near[:, None] + (far - near)[:, None] / 8 * torch.arange(9)
    torch.testing.assert_close(out.t, (bins[:, :-1] + bins[:, 1:]) / 2)
    assert bool(((jittered.t >= bins[:, :-1]) & (jittered.t <= bins[:, 1:])).all())
    torch.testing.assert_close(jittered.t, ray_samples(origins, dirs, near, far, 8, perturb=True, generator=torch.Generator().manual_seed(0)).t)


def test_weights_follow_exponential_transmittance_and_depth():
    # Constant σ along [0, L]: w_i = exp(−σ t_i^−) (1 − exp(−σ δ)), the depth the mean of the truncated exponential.
    sigma, length, n = 2.0, 3.0, 2000
    out = render_rays(ConstantField(sigma), torch.zeros(1, 3), torch.tensor([[0.0, 0, 1]]), 0.0, length, n)
    delta = length / n
    lower = torch.arange(n) * delta
    torch.testing.assert_close(out.weights[0], torch.exp(-sigma * lower) * (1 - math.exp(-sigma * delta)))
    mean = 1 / sigma - length * math.exp(-sigma * length) / (1 - math.exp(-sigma * length))
    assert out.depth.item() == pytest.approx(mean * (1 - math.exp(-sigma * length)), rel=1e-3)


def test_background_compositing():
    origins, dirs = torch.zeros(2, 3), torch.tensor([[0.0, 0, 1], [1.0, 0, 0]])
    empty = render_rays(ConstantField(0.0), origins, dirs, 0.0, 1.0, 4, background=(0.1, 0.5, 0.9))
    torch.testing.assert_close(empty.rgb, torch.tensor([[0.1, 0.5, 0.9]] * 2))
    assert empty.opacity.abs().max() == 0 and empty.depth.abs().max() == 0
    opaque = render_rays(ConstantField(1e4), origins, dirs, 0.0, 1.0, 4, background=0.0)
    torch.testing.assert_close(opaque.rgb, torch.tensor([[0.2, 0.4, 0.6]] * 2))
    half = render_rays(ConstantField(math.log(2.0)), origins, dirs, 0.0, 1.0, 4)  # opacity 1/2, white behind
    torch.testing.assert_close(half.rgb, (0.5 * torch.tensor([0.2, 0.4, 0.6]) + 0.5).expand(2, 3))
    with pytest.raises(ValueError, match="background"):
        render_rays(ConstantField(1.0), origins, dirs, 0.0, 1.0, 4, background=(1.0, 1.0))


def test_ray_box_intersections():
    origins = torch.tensor([[0.0, 2.5, 0.0], [0.0, 2.5, 0.0], [0.0, 0.0, 0.0]])
    dirs = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    near, far = ray_box(origins, dirs)
    torch.testing.assert_close(near, torch.tensor([1.5, 0.0, 0.0]))
    torch.testing.assert_close(far, torch.tensor([3.5, 0.0, 0.5]))  # the second ray misses: far = near


def test_render_views_of_a_sphere_matches_the_chord_through_its_centre():
    sigma, radius, size = 1.5, 0.8, 9  # odd size: the centre pixel's ray passes through the origin
    poses = np.stack([orbit_pose(a, e) for a, e in [(0, 0), (90, 30), (-135, 60)]])
    images = render_views(ConstantField(sigma, radius=radius), poses, default_intrinsics(size, size), size, size, n_samples=512, background=0.0)
    assert images.shape == (3, 3, size, size)
    expected = (1 - math.exp(-sigma * 2 * radius)) * torch.tensor([0.2, 0.4, 0.6])
    torch.testing.assert_close(images[:, :, size // 2, size // 2], expected.expand(3, 3), atol=3e-3, rtol=0)
    assert images[:, :, 0, 0].abs().max() == 0  # corners miss the sphere


def test_view_rays_follow_the_camera_convention():
    pose = orbit_pose(0.0, 0.0)
    K = default_intrinsics(5, 5)
    origins, dirs = view_rays(pose[None], K, 5, 5)
    assert origins.shape == dirs.shape == (1, 25, 3)
    torch.testing.assert_close(dirs[0, 12], torch.tensor([0.0, -1.0, 0.0]))  # centre pixel looks at the object (−y)
    torch.testing.assert_close(origins[0, 0], torch.tensor([0.0, 2.5, 0.0]))
    assert dirs[0, 0, 2] > 0  # the top row looks up (+z)
    per_view = view_rays(np.stack([pose, pose]), np.stack([K, K]), 5, 5)[1]
    torch.testing.assert_close(per_view[1], dirs[0])


def test_render_views_shapes_range_and_gradients_reach_every_part_of_the_field():
    field = ObjectField(SMALL)
    poses = np.stack([orbit_pose(a, 15) for a in (0, 120, 240)])
    images = render_views(field, poses, default_intrinsics(12, 10), 12, 10, n_samples=12, perturb=True, generator=torch.Generator().manual_seed(0))
    assert images.shape == (3, 3, 10, 12)
    assert float(images.detach().min()) >= 0 and float(images.detach().max()) <= 1
    images.mean().backward()
    for name, p in field.named_parameters():
        assert p.grad is not None and p.grad.abs().sum() > 0, name


def test_object_field_starts_from_a_centred_density_blob_and_is_seeded():
    field = ObjectField(SMALL)
    points = torch.tensor([[0.0, 0, 0], [0.3, 0, 0], [0.0, 0.9, 0]])
    sigma, albedo = field(points)
    assert sigma[0] > sigma[1] > sigma[2] and sigma[0] > 5
    assert albedo.shape == (3, 3) and ((albedo > 0) & (albedo < 1)).all()
    torch.testing.assert_close(field.density(points), sigma)
    state = torch.random.get_rng_state()
    again = ObjectField(SMALL)
    assert torch.equal(torch.random.get_rng_state(), state)
    for a, b in zip(field.parameters(), again.parameters()):
        assert torch.equal(a, b)
    other = ObjectField(ObjectFieldConfig(**{**SMALL.__dict__, "seed": 1}))
    assert not torch.equal(other.density_net[0].weight, field.density_net[0].weight)
    blob = ObjectField(ObjectFieldConfig(**{**SMALL.__dict__, "one_blob_bins": 4, "density_activation": "trunc_exp"}))
    assert blob.density_net[0].in_features == SMALL.levels * SMALL.features + 12
    assert blob(points)[0][0] > 1e3  # exp(10): the blob through the exponential


def test_trunc_exp_clamps_the_gradient():
    field = ObjectField(ObjectFieldConfig(**{**SMALL.__dict__, "density_activation": "trunc_exp"}))
    raw = torch.tensor([1.0, 20.0], requires_grad=True)
    out = field._activate(raw)
    out.sum().backward()
    torch.testing.assert_close(out.detach(), torch.exp(raw.detach()))
    torch.testing.assert_close(raw.grad, torch.tensor([math.e, math.exp(15.0)]))


@pytest.mark.parametrize(
    "change, match",
    [
        ({"levels": 0}, "levels"),
        ({"finest_resolution": 4}, "finest_resolution"),
        ({"one_blob_bins": -1}, "one_blob_bins"),
        ({"density_activation": "relu"}, "density_activation"),
        ({"blob_scale": -1.0}, "blob_scale"),
        ({"blob_radius": 0.0}, "blob_radius"),
    ],
)
def test_config_validation(change, match):
    with pytest.raises(ValueError, match=match):
        ObjectFieldConfig(**change)


def test_mesh_of_an_analytic_sphere_is_watertight_with_the_right_radius():
    mesh = extract_object_mesh(SphereDensity(0.6), resolution=48, threshold=10.0)
    assert mesh.is_watertight
    radii = np.linalg.norm(mesh.vertices, axis=1)
    assert abs(radii.mean() - 0.6) < 0.005 and radii.std() < 0.005
    assert mesh.volume == pytest.approx(4 / 3 * math.pi * 0.6**3, rel=0.03)  # positive: normals point outwards
    np.testing.assert_array_equal(np.unique(mesh.visual.vertex_colors, axis=0), [[51, 102, 153, 255]])
    assert extract_object_mesh(SphereDensity(0.6), resolution=16, threshold=1e6).is_empty
    with pytest.raises(ValueError, match="resolution"):
        extract_object_mesh(SphereDensity(0.6), resolution=1)


def test_mesh_of_a_fresh_object_field_is_its_density_blob():
    mesh = extract_object_mesh(ObjectField(SMALL), resolution=24, threshold=5.0)
    radii = np.linalg.norm(mesh.vertices, axis=1)
    assert len(mesh.faces) > 0 and 0.1 < radii.mean() < 0.5


@pytest.mark.parametrize("suffix", [".ply", ".obj"])
def test_export_round_trip(tmp_path, suffix):
    mesh = extract_object_mesh(SphereDensity(0.5), resolution=20, threshold=10.0)
    path = export_mesh(mesh, tmp_path / "out" / f"sphere{suffix}")
    loaded = trimesh.load(path, process=False)
    assert loaded.vertices.shape == mesh.vertices.shape and loaded.faces.shape == mesh.faces.shape
    np.testing.assert_allclose(loaded.vertices, mesh.vertices, atol=1e-5)
    np.testing.assert_array_equal(loaded.visual.vertex_colors[:, :3], mesh.visual.vertex_colors[:, :3])


def test_export_rejects_other_suffixes(tmp_path):
    with pytest.raises(ValueError, match=r"\.ply.*\.obj.*sphere\.stl"):
        export_mesh(trimesh.creation.icosphere(), tmp_path / "sphere.stl")
