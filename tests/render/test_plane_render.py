import numpy as np
import pytest
import torch
import trimesh
from torch.nn import functional as F

from semstruct.data.synth.rooms import canonical_planes
from semstruct.render.plane_render import (
    TexturedPlanes,
    camera_rays,
    planes_from_set,
    render_planes,
    sample_maps,
    texel_centers,
    trace_rays,
)
from semstruct.render.raycast import default_intrinsics, render_rgbd
from semstruct.types.plane_scene import PlaneScene
from semstruct.types.plane_set import PlaneSet

W, H = 80, 60
# Quads by corners (counter-clockwise): floor, back wall, an occluding board, a tilted ramp.
QUADS = [
    [[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]],
    [[0, 2, 0], [2, 2, 0], [2, 2, 1.5], [0, 2, 1.5]],
    [[0.5, 1, 0], [1.2, 1, 0], [1.2, 1, 0.8], [0.5, 1, 0.8]],
    [[1.3, 0.6, 0], [1.9, 0.6, 0], [1.9, 1.4, 0.5], [1.3, 1.4, 0.5]],
]


def look_at(position, target) -> np.ndarray:
    """Camera-to-world pose (OpenCV frame, z forward, y down) at ``position`` looking at ``target``."""
    z = np.subtract(target, position, dtype=float)
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0, 1])
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = np.c_[x, np.cross(z, x), z], position
    return pose


@pytest.fixture(scope="module")
def quads():
    """The quad scene and a PlaneSet of its planes with dense grid points (5 mm) on every quad."""
    corners = np.array(QUADS, dtype=float)
    faces = np.concatenate([[[4 * q, 4 * q + 1, 4 * q + 2], [4 * q, 4 * q + 2, 4 * q + 3]] for q in range(len(QUADS))])
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 3] - corners[:, 0])
    planes = canonical_planes(normals, np.einsum("qi,qi->q", normals, corners[:, 0]))
    scene = PlaneScene(
        trimesh.Trimesh(corners.reshape(-1, 3), faces, process=False),
        np.repeat(np.arange(1, len(QUADS) + 1), 2).astype(np.int32),
        planes,
        np.repeat([0, 1, 4, 3], 2).astype(np.int32),
    )
    points, labels = [], []
    for q, c in enumerate(corners):
        a, b = np.meshgrid(*(np.linspace(0, 1, int(np.ceil(np.linalg.norm(e) / 0.005)) + 1) for e in (c[1] - c[0], c[3] - c[0])))
        points.append(c[0] + a.reshape(-1, 1) * (c[1] - c[0]) + b.reshape(-1, 1) * (c[3] - c[0]))
        labels.append(np.full(a.size, q + 1))
    plane_set = PlaneSet(planes, np.vstack(points), np.concatenate(labels), voxel_size=0.005)
    return scene, plane_set, planes_from_set(plane_set, texel=0.01, resolution=256, dilation=0.0)


CAMERAS = [look_at((1.0, -1.2, 1.1), (1.0, 1.5, 0.3)), look_at((0.2, -0.5, 0.6), (1.6, 1.6, 0.4)), look_at((1.9, 0.2, 1.6), (0.8, 1.6, 0.0))]


@pytest.mark.parametrize("pose", CAMERAS)
def test_render_planes_matches_ray_casting(quads, pose):
    scene, _, tp = quads
    K = default_intrinsics(W, H)
    ref = render_rgbd(scene, K, pose, W, H)
    out = render_planes(tp, K, pose, W, H)
    assert out["color"].shape == (H, W, 3) and out["depth"].shape == (H, W) and out["plane_index"].dtype == torch.long
    index, depth = out["plane_index"].numpy(), out["depth"].detach().numpy()
    assert np.mean((index >= 0) == (ref.face_ids >= 0)) >= 0.98
    both = (index >= 0) & (ref.face_ids >= 0)
    assert np.mean(np.abs(depth - ref.depth)[both] < 1e-4) >= 0.98
    assert np.mean(index[both] == ref.plane_ids[both] - 1) >= 0.98
    np.testing.assert_array_equal(out["alpha"].numpy(), index >= 0)
    assert (depth[index < 0] == 0).all()


def test_charts_have_orthonormal_frames_on_their_planes(quads):
    _, plane_set, tp = quads
    n = tp.planes[:, :3]
    u, v = tp.axes[:, 0], tp.axes[:, 1]
    torch.testing.assert_close(torch.cross(u, v, dim=1), n, atol=1e-6, rtol=0)
    torch.testing.assert_close(torch.einsum("kai,kbi->kab", tp.axes, tp.axes), torch.eye(2).expand(len(tp), 2, 2), atol=1e-6, rtol=0)
    torch.testing.assert_close(torch.einsum("ki,ki->k", n, tp.origins), tp.planes[:, 3], atol=1e-5, rtol=0)
    # Every quad fits 256 texels of 1 cm; at 64 texels the 2 m floor needs coarser ones, the 0.7 × 0.8 m board not.
    assert tp.texel.tolist() == pytest.approx([0.01] * 4)
    coarse = planes_from_set(plane_set, texel=0.01, resolution=64, dilation=0.0)
    assert coarse.texel[0].item() == pytest.approx(2.0 / 64, rel=1e-3) and coarse.texel[2].item() == pytest.approx(0.8 / 64, rel=1e-3)
    # The board (0.7 m × 0.8 m) covers about its area in texels.
    assert tp.support[2].sum().item() * 0.01**2 == pytest.approx(0.7 * 0.8, rel=0.05)
    centres = texel_centers(tp, 2)[tp.support[2]]
    assert centres[:, 0].min() > 0.49 and centres[:, 0].max() < 1.21 and torch.allclose(centres[:, 1], torch.ones(1), atol=1e-5)


def test_a_plane_without_points_is_never_hit():
    plane_set = PlaneSet(np.array([[0.0, 0, 1, 0], [0, 0, 1, 1]]), np.array([[0.0, 0, 0]]), np.array([1]), voxel_size=0.1)
    tp = planes_from_set(plane_set, resolution=8)
    assert tp.support[1].sum() == 0 and tp.support[0].sum() > 0
    origin, dirs = torch.tensor([0.0, 0, 2]), torch.tensor([[0.0, 0, -1], [0, 0, 1]])
    hits = trace_rays(tp, origin, dirs)
    assert hits.ray.tolist() == [0] and hits.plane.tolist() == [0] and hits.t.tolist() == pytest.approx([2.0])


def test_no_planes_render_empty():
    tp = planes_from_set(PlaneSet.empty(0.1), resolution=8)
    out = render_planes(tp, default_intrinsics(8, 6), np.eye(4), 8, 6)
    assert (out["plane_index"] == -1).all() and (out["depth"] == 0).all() and (out["color"] == 0).all()


def test_sample_maps_is_grid_sample_per_plane():
    torch.manual_seed(0)
    maps = torch.rand(3, 2, 16, 16)
    plane = torch.randint(0, 3, (200,))
    uv = torch.rand(200, 2) * 20 - 2  # some off the chart: border padding
    ours = sample_maps(maps, plane, uv)
    for k in range(3):
        sel = plane == k
        ref = F.grid_sample(maps[k : k + 1], (2 * uv[sel] / 16 - 1)[None, None], align_corners=False, padding_mode="border")
        torch.testing.assert_close(ours[sel], ref[0, :, 0].T, atol=1e-5, rtol=0)


def test_colour_is_differentiable_in_the_texture(quads):
    *_, tp = quads
    texture = tp.texture.clone().requires_grad_(True)
    out = render_planes(tp.with_maps(texture, tp.height), default_intrinsics(W, H), CAMERAS[0], W, H)
    out["color"].sum().backward()
    grad = texture.grad.abs().sum(1)  # (K, R, R)
    assert grad.sum() == pytest.approx(3 * (out["plane_index"] >= 0).sum().item(), rel=1e-4)  # bilinear weights sum to 1
    assert grad[~tp.support].sum() < 0.05 * grad.sum()  # only texels at (or next to) the support are used


def test_constant_height_moves_the_plane_exactly(quads):
    *_, tp = quads
    K, pose = default_intrinsics(W, H), CAMERAS[0]
    height = tp.height.clone()
    height[0] = 0.05  # floor raised by 5 cm along its normal (+z)
    out = render_planes(tp.with_maps(tp.texture, height), K, pose, W, H)
    origin, dirs = camera_rays(K, pose, W, H)
    floor = out["plane_index"].reshape(-1) == 0
    expected = (0.05 - origin[2]) / dirs[floor, 2]
    torch.testing.assert_close(out["depth"].reshape(-1)[floor], expected, atol=1e-5, rtol=0)


def test_depth_is_differentiable_in_the_height(quads):
    *_, tp = quads
    K, pose = default_intrinsics(W, H), CAMERAS[0]
    torch.manual_seed(1)
    base = 0.01 * torch.rand_like(tp.height)
    direction = torch.rand_like(tp.height)
    height = base.clone().requires_grad_(True)
    depth = render_planes(tp.with_maps(tp.texture, height), K, pose, W, H, height_steps=1)["depth"]
    depth.sum().backward()
    analytic = torch.sum(height.grad * direction)
    eps = 1e-3

    def total(h: torch.Tensor) -> float:
        return render_planes(tp.with_maps(tp.texture, h), K, pose, W, H, height_steps=1)["depth"].double().sum().item()

    numeric = (total(base + eps * direction) - total(base - eps * direction)) / (2 * eps)
    assert analytic.item() == pytest.approx(numeric, rel=2e-2)
    assert analytic.item() != 0


def test_textured_planes_check_shapes(quads):
    *_, tp = quads
    with pytest.raises(ValueError, match="texture"):
        TexturedPlanes(tp.planes, tp.origins, tp.axes, tp.texel, tp.support, tp.texture[:, :2], tp.height)
    with pytest.raises(ValueError):
        planes_from_set(PlaneSet.empty(0.1), texel=0.0)
