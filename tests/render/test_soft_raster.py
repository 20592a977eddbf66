import numpy as np
import pytest
import torch
import trimesh

from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import default_intrinsics
from semstruct.render.soft_raster import combine_meshes, project_points, rasterize

pytestmark = pytest.mark.usefixtures("one_torch_thread")

W = H = 64
K = default_intrinsics(W, H)
K32 = default_intrinsics(32, 32)
EYE = np.eye(4)[None]  # camera at the origin looking along +z: world = camera frame


def unproject(uv, z):
    """Camera-frame points (N, 3) at pixel coordinates (N, 2) and z-depths (N,)."""
    return np.column_stack([(uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1], np.ones(len(uv))]) * z[:, None]


def pixel_grid():
    v, u = np.mgrid[0:H, 0:W]
    return np.column_stack([u.ravel(), v.ravel()]).astype(float)


def inside_2d(tri_uv, pts):
    """Pixel centres (N, 2) inside a 2D triangle (3, 2), by half-plane tests of either orientation."""
    sides = []
    for i in range(3):
        a, b = tri_uv[i], tri_uv[(i + 1) % 3]
        sides.append((b[0] - a[0]) * (pts[:, 1] - a[1]) - (b[1] - a[1]) * (pts[:, 0] - a[0]))
    sides = np.stack(sides)
    return (sides > 0).all(0) | (sides < 0).all(0)


def fronto_triangle(tri_uv, z):
    return torch.tensor(unproject(np.asarray(tri_uv, float), np.full(3, z)))


TRI_UV = np.array([[10.3, 12.7], [50.6, 20.2], [25.4, 55.1]])


def test_project_points_matches_pinhole_model():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (20, 3))
    poses = np.stack([orbit_pose(30, 10), orbit_pose(200, 45, 3.0)])
    out = project_points(torch.tensor(pts), poses, K).numpy()
    assert out.shape == (2, 20, 3)
    for b in range(2):
        cam = (np.linalg.inv(poses[b]) @ np.column_stack([pts, np.ones(20)]).T)[:3].T
        uvw = cam @ K.T
        np.testing.assert_allclose(out[b, :, :2], uvw[:, :2] / uvw[:, 2:], atol=1e-9)
        np.testing.assert_allclose(out[b, :, 2], cam[:, 2], atol=1e-12)
    # Per-view points: view b projects points[b].
    per_view = project_points(torch.tensor(np.stack([pts, pts + 0.1])), poses, K).numpy()
    np.testing.assert_allclose(per_view[1], project_points(torch.tensor(pts + 0.1), poses[1:], K).numpy()[0])


def test_single_triangle_coverage_face_ids_and_depth():
    verts = fronto_triangle(TRI_UV, 2.0).float()
    faces = torch.tensor([[0, 1, 2]])
    out = rasterize(verts, faces, torch.ones(3, 1), EYE, K, W, H, sigma=1e-3)
    inside = inside_2d(TRI_UV, pixel_grid()).reshape(H, W)
    assert 300 < inside.sum() < 1500
    np.testing.assert_array_equal(out.alpha[0].numpy() > 0.5, inside)
    np.testing.assert_array_equal(out.face_ids[0].numpy(), np.where(inside, 0, -1))
    np.testing.assert_allclose(out.depth[0].numpy()[inside], 2.0, rtol=1e-6)
    assert (out.depth[0].numpy()[~inside] == 0).all()
    # Far from the triangle nothing is enumerated: exact background.
    assert out.alpha[0, 0, 63] == 0 and out.image[0, 0, 0, 63] == 1.0
    assert out.image.shape == (1, 1, H, W) and out.face_ids.dtype == torch.long


def test_soft_band_follows_sigmoid_of_squared_edge_distance():
    verts = fronto_triangle(TRI_UV, 2.0).float()
    sigma = 2.0
    out = rasterize(verts, torch.tensor([[0, 1, 2]]), torch.zeros(3, 1), EYE, K, W, H, sigma=sigma)
    # Pixel (30, 15) lies outside, ~1.3 px above the edge (10.3, 12.7)–(50.6, 20.2).
    a, b, p = TRI_UV[0], TRI_UV[1], np.array([30.0, 15.0])
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    d2 = np.sum((p - a - t * (b - a)) ** 2)
    assert out.alpha[0, 15, 30].item() == pytest.approx(1 / (1 + np.exp(d2 / sigma)), rel=1e-4)
    # Band pixels take the colour of the nearest face (0 here) blended over the white background.
    assert out.image[0, 0, 15, 30].item() == pytest.approx(1 - out.alpha[0, 15, 30].item(), abs=1e-6)
    assert out.face_ids[0, 15, 30] == -1 and out.depth[0, 15, 30] == 0


def test_perspective_correct_interpolation_reproduces_world_points():
    # A tilted triangle seen by an orbit camera; attributes are the world positions.
    verts = torch.tensor([[-0.8, 0.3, -0.6], [0.9, -0.4, -0.2], [0.1, 0.2, 0.9]], dtype=torch.float32)
    pose = orbit_pose(25, 15)
    out = rasterize(verts, torch.tensor([[0, 2, 1]]), verts, pose[None], K, W, H, sigma=1e-3, background=0.0)
    covered = out.face_ids[0].numpy() == 0
    assert covered.sum() > 200
    uv = pixel_grid()[covered.ravel()]
    depth = out.depth[0].numpy()[covered].astype(float)
    world = (pose[:3, :3] @ unproject(uv, depth).T).T + pose[:3, 3]
    attrs = (out.image[0] / out.alpha[0]).permute(1, 2, 0).numpy()[covered]
    np.testing.assert_allclose(attrs, world, atol=1e-4)
    # Depth independently: the ray through each pixel meets the triangle's plane.
    v = verts.double().numpy()
    n = np.cross(v[1] - v[0], v[2] - v[0])
    rays = (pose[:3, :3] @ unproject(uv, np.ones(len(uv))).T).T  # camera-frame z = 1
    z = ((v[0] - pose[:3, 3]) @ n) / (rays @ n)
    np.testing.assert_allclose(depth, z, rtol=1e-5)


@pytest.mark.parametrize("near_first", [True, False])
def test_zbuffer_keeps_the_nearer_of_two_overlapping_triangles(near_first):
    tri_b = TRI_UV + [8.0, 5.0]
    near_tri, far_tri = fronto_triangle(TRI_UV, 2.0), fronto_triangle(tri_b, 3.0)
    verts = torch.cat([near_tri, far_tri] if near_first else [far_tri, near_tri]).float()
    faces = torch.tensor([[0, 1, 2], [3, 4, 5]])
    near_id = 0 if near_first else 1
    attrs = torch.zeros(6, 1)
    attrs[3 * near_id : 3 * near_id + 3] = 1.0
    out = rasterize(verts, faces, attrs, EYE, K, W, H, sigma=1e-3, background=0.5)
    pts = pixel_grid()
    in_near, in_far = inside_2d(TRI_UV, pts).reshape(H, W), inside_2d(tri_b, pts).reshape(H, W)
    both = in_near & in_far
    assert both.sum() > 200 and (in_far & ~in_near).sum() > 20
    ids, depth, img = out.face_ids[0].numpy(), out.depth[0].numpy(), out.image[0, 0].numpy()
    assert (ids[in_near] == near_id).all()
    assert (ids[in_far & ~in_near] == 1 - near_id).all()
    np.testing.assert_allclose(depth[both], 2.0, rtol=1e-6)
    np.testing.assert_allclose(depth[in_far & ~in_near], 3.0, rtol=1e-6)
    assert img[both].min() > 0.99


def cube(size, centre, rgb):
    box = trimesh.creation.box(extents=[size] * 3)
    verts = torch.tensor(box.vertices + centre, dtype=torch.float32)
    return verts, torch.tensor(box.faces), torch.tensor(rgb, dtype=torch.float32).expand(len(verts), 3)


def test_combine_meshes_offsets_faces_and_moved_part_occludes():
    red = cube(1.0, [0, 0, 0], [1, 0, 0])
    green_behind = cube(0.3, [0, -1.0, 0], [0, 1, 0])  # the camera is at +y
    verts, faces, attrs = combine_meshes([red, green_behind])
    assert verts.shape == (16, 3) and faces.shape == (24, 3) and attrs.shape == (16, 3)
    np.testing.assert_array_equal(faces[12:].numpy(), red[1].numpy() + 8)
    pose = orbit_pose(0, 0)[None]
    out = rasterize(verts, faces, attrs, pose, K, W, H)
    assert (out.face_ids[0] < 12).all()  # the small cube hides behind the big one
    # Eq. (5.17): the same part moved in front (transform G = translation by +2 in y).
    moved = (green_behind[0] + torch.tensor([0.0, 2.0, 0.0]), green_behind[1], green_behind[2])
    out = rasterize(*combine_meshes([red, moved]), pose, K, W, H)
    ids = out.face_ids[0]
    assert (ids[28:36, 28:36] >= 12).all()
    np.testing.assert_allclose(out.image[0, :, 31, 31].numpy(), [0, 1, 0], atol=1e-5)
    assert ((ids >= 0) & (ids < 12)).sum() > 100  # the red cube still shows around it
    with pytest.raises(ValueError, match="at least one"):
        combine_meshes([])
    with pytest.raises(ValueError, match=r"meshes\[1\] attrs"):
        combine_meshes([red, (moved[0], moved[1], moved[2][:3])])


def test_batch_and_per_view_vertices_match_single_views():
    sphere = trimesh.creation.icosphere(subdivisions=2)
    verts = torch.tensor(sphere.vertices, dtype=torch.float32)
    faces = torch.tensor(sphere.faces)
    attrs = verts * 0.5 + 0.5
    poses = np.stack([orbit_pose(0, 10), orbit_pose(120, 40)])
    per_view = torch.stack([verts, verts + torch.tensor([0.2, 0.0, 0.1])])
    out = rasterize(per_view, faces, attrs, poses, K32, 32, 32)
    for b in range(2):
        single = rasterize(per_view[b], faces, attrs, poses[b : b + 1], K32, 32, 32)
        for name in ("image", "alpha", "depth", "face_ids"):
            torch.testing.assert_close(getattr(out, name)[b], getattr(single, name)[0])
    covered = out.face_ids >= 0
    assert 0.2 < covered.float().mean() < 0.8
    assert out.alpha[covered].mean() > 0.97  # interior of a closed mesh is nearly opaque


def test_faces_behind_near_and_empty_mesh_are_not_drawn():
    verts = torch.cat([fronto_triangle(TRI_UV, 2.0), fronto_triangle(TRI_UV, 2.0)]).float()
    verts[4, 2] = -0.5  # second triangle crosses the camera plane
    out = rasterize(verts, torch.tensor([[3, 4, 5]]), torch.zeros(6, 1), EYE, K, W, H)
    assert (out.face_ids == -1).all() and (out.alpha == 0).all() and (out.image == 1).all()
    empty = rasterize(verts, torch.zeros((0, 3), dtype=torch.long), torch.zeros(6, 2), EYE, K, 8, 8, background=[0.2, 0.4])
    assert (empty.face_ids == -1).all()
    np.testing.assert_allclose(empty.image[0, :, 3, 3].numpy(), [0.2, 0.4])


def test_silhouette_gradient_points_towards_the_target_shift():
    verts = fronto_triangle(TRI_UV, 2.0).float()
    faces = torch.tensor([[0, 1, 2]])
    shift = torch.tensor([0.04, 0.0, 0.0])  # ≈ 1.2 px to the right at z = 2
    target = rasterize(verts + shift, faces, torch.ones(3, 1), EYE, K, W, H, sigma=1.0).alpha
    v = verts.clone().requires_grad_(True)
    loss = (rasterize(v, faces, torch.ones(3, 1), EYE, K, W, H, sigma=1.0).alpha - target).square().sum()
    loss.backward()
    step = -v.grad.sum(0)
    assert step[0] > 0
    assert step[0] > 5 * step[1:].abs().max()


def test_vertex_gradient_matches_finite_differences():
    torch.manual_seed(0)
    verts = torch.tensor([[-0.3, -0.2, 2.0], [0.35, -0.1, 2.3], [0.0, 0.3, 1.8], [0.4, 0.35, 2.6]], dtype=torch.float64)
    faces = torch.tensor([[0, 1, 2], [1, 3, 2]])
    attrs = torch.rand(4, 3, dtype=torch.float64)
    kw = dict(width=24, height=24, sigma=1.5, background=0.3)
    K24 = default_intrinsics(24, 24)
    target = rasterize(verts + torch.tensor([0.03, -0.02, 0.0], dtype=torch.float64), faces, attrs.flip(0), EYE, K24, **kw)

    def loss(v):
        out = rasterize(v, faces, attrs, EYE, K24, **kw)
        return (out.image - target.image).square().sum() + (out.alpha - target.alpha).square().sum()

    v = verts.clone().requires_grad_(True)
    loss(v).backward()
    numeric = torch.zeros_like(verts)
    h = 1e-6
    for i in range(4):
        for j in range(3):
            dv = torch.zeros_like(verts)
            dv[i, j] = h
            numeric[i, j] = (loss(verts + dv) - loss(verts - dv)) / (2 * h)
    assert numeric.abs().max() > 1.0
    torch.testing.assert_close(v.grad, numeric, rtol=1e-2, atol=1e-2 * numeric.abs().max().item())


def test_attribute_gradients_only_reach_visible_vertices():
    sphere = trimesh.creation.icosphere(subdivisions=2)
    verts = torch.tensor(sphere.vertices, dtype=torch.float32)
    faces = torch.tensor(sphere.faces)
    # An extra triangle hidden inside the sphere and one behind the camera.
    hidden = torch.tensor([[-0.3, 0.0, -0.2], [0.3, 0.0, -0.2], [0.0, 0.0, 0.3]])
    pose = orbit_pose(0, 0)
    behind = torch.tensor(pose[:3, 3], dtype=torch.float32) + torch.tensor([[0.0, 0.5, 0.1], [0.1, 0.5, -0.1], [-0.1, 0.5, 0.0]])
    n = len(verts)
    all_verts = torch.cat([verts, hidden, behind])
    all_faces = torch.cat([faces, torch.tensor([[n, n + 1, n + 2], [n + 3, n + 4, n + 5]])])
    attrs = torch.rand(n + 6, 3, requires_grad=True)
    out = rasterize(all_verts, all_faces, attrs, pose[None], K32, 32, 32)
    out.image.sum().backward()
    nonzero = attrs.grad.abs().sum(1) > 0
    assert not nonzero[n:].any()
    visible = torch.unique(all_faces[out.face_ids[out.face_ids >= 0]])
    assert nonzero[visible].all()
    facing = (verts @ torch.tensor(pose[:3, 2], dtype=torch.float32)) < -0.3  # normals facing the camera
    back = (verts @ torch.tensor(pose[:3, 2], dtype=torch.float32)) > 0.3
    assert nonzero[:n][facing].all() and not nonzero[:n][back].any()


def test_vertex_gradient_inside_faces_through_interpolation():
    verts = fronto_triangle(TRI_UV, 2.0).float().requires_grad_(True)
    out = rasterize(verts, torch.tensor([[0, 1, 2]]), torch.eye(3), EYE, K, W, H, sigma=1e-3)
    covered = out.face_ids[0] == 0
    out.depth[0][covered].sum().backward()
    # Pushing every vertex back by dz moves every covered depth by dz.
    assert verts.grad[:, 2].sum().item() == pytest.approx(covered.sum().item(), rel=1e-3)


def test_input_validation_messages():
    verts = fronto_triangle(TRI_UV, 2.0).float()
    faces = torch.tensor([[0, 1, 2]])
    attrs = torch.ones(3, 3)
    with pytest.raises(ValueError, match=r"verts must have shape \(V, 3\) or \(B, V, 3\), got \(3, 2\)"):
        rasterize(verts[:, :2], faces, attrs, EYE, K)
    with pytest.raises(ValueError, match=r"faces must index vertices in \[0, 3\), got indices in \[0, 3\]"):
        rasterize(verts, torch.tensor([[0, 1, 3]]), attrs, EYE, K)
    with pytest.raises(ValueError, match=r"faces must index vertices in \[0, 3\), got indices in \[-1, 1\]"):
        rasterize(verts, torch.tensor([[0, 1, -1]]), attrs, EYE, K)
    with pytest.raises(ValueError, match=r"faces must be an integer tensor of shape \(F, 3\)"):
        rasterize(verts, faces.float(), attrs, EYE, K)
    with pytest.raises(ValueError, match=r"faces must be an integer tensor of shape \(F, 3\), got torch.int64 of shape \(3,\)"):
        rasterize(verts, faces[0], attrs, EYE, K)
    with pytest.raises(ValueError, match=r"attrs must have shape \(3, C\), got \(2, 3\)"):
        rasterize(verts, faces, attrs[:2], EYE, K)
    with pytest.raises(ValueError, match=r"background must be a scalar or have shape \(3,\), got shape \(2,\)"):
        rasterize(verts, faces, attrs, EYE, K, background=[1.0, 1.0])
    with pytest.raises(ValueError, match=r"poses must have shape \(B, 4, 4\), got \(4, 4\)"):
        rasterize(verts, faces, attrs, EYE[0], K)
    with pytest.raises(ValueError, match=r"K must have shape \(3, 3\) or \(1, 3, 3\), got \(2, 3, 3\)"):
        rasterize(verts, faces, attrs, EYE, np.stack([K, K]))
    with pytest.raises(ValueError, match=r"per-view points must have shape \(1, V, 3\).*got \(2, 3, 3\)"):
        rasterize(verts.expand(2, 3, 3), faces, attrs, EYE, K)
    with pytest.raises(ValueError, match="width must be a positive integer, got 0"):
        rasterize(verts, faces, attrs, EYE, K, 0, 64)
    with pytest.raises(ValueError, match="sigma must be a positive number, got -1.0"):
        rasterize(verts, faces, attrs, EYE, K, sigma=-1.0)
    with pytest.raises(ValueError, match="near must be a positive number, got 0.0"):
        rasterize(verts, faces, attrs, EYE, K, near=0.0)
