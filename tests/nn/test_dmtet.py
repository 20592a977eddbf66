import math

import numpy as np
import pytest
import torch

from ea3d_settings import dmtet_config

from semstruct.nn.dmtet import (
    DMTet,
    cube_tet_grid,
    fit_sdf_to_occupancy,
    marching_tetrahedra,
    mesh_to_trimesh,
    occupancy_sdf,
    sphere_init,
)

pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


def _signed_volumes(vertices, tets):
    corners = vertices[tets].double()
    return torch.linalg.det(corners[:, 1:] - corners[:, :1]) / 6.0


def _face_normals(verts, faces):
    tri = verts[faces].double()
    return torch.linalg.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])


# --- cube_tet_grid -------------------------------------------------------------------------


def test_grid_counts_positions_and_tiling():
    r, bound = 3, 1.5
    grid = cube_tet_grid(r, bound)
    n, h = r + 1, 2 * bound / r
    assert grid.vertices.shape == (n**3, 3) and grid.tets.shape == (6 * r**3, 4)
    assert grid.tets.dtype == torch.long
    ijk = torch.stack(torch.meshgrid(*[torch.arange(n)] * 3, indexing="ij"), dim=-1)
    torch.testing.assert_close(grid.vertices.reshape(n, n, n, 3), -bound + h * ijk.float())
    volumes = _signed_volumes(grid.vertices, grid.tets)
    torch.testing.assert_close(volumes, torch.full_like(volumes, h**3 / 6))
    assert volumes.sum().item() == pytest.approx((2 * bound) ** 3)
    # A conforming tiling: each triangle is shared by two tetrahedra, except on the box boundary.
    faces = torch.cat([grid.tets[:, [1, 2, 3]], grid.tets[:, [0, 2, 3]], grid.tets[:, [0, 1, 3]], grid.tets[:, [0, 1, 2]]])
    _, counts = torch.unique(faces.sort(dim=1).values, dim=0, return_counts=True)
    assert set(counts.tolist()) == {1, 2}
    assert int((counts == 1).sum()) == 6 * 2 * r**2


@pytest.mark.parametrize(("args", "message"), [((0,), "resolution must be a positive integer, got 0"),
                                               ((2.5,), "resolution must be a positive integer, got 2.5"),
                                               ((4, -1.0), "bound must be a positive finite number, got -1.0")])
def test_grid_validation(args, message):
    with pytest.raises(ValueError, match=message):
        cube_tet_grid(*args)


# --- marching_tetrahedra -------------------------------------------------------------------


@pytest.mark.parametrize("case", range(16))
def test_every_case_of_the_table(case):
    """One skewed, positively oriented tetrahedron; the SDF is linear, so its zero set is a plane the triangles must tile."""
    vertices = torch.tensor([[0.1, -0.2, 0.0], [1.3, 0.1, 0.2], [0.2, 0.9, -0.1], [0.3, 0.2, 1.1]], dtype=torch.float64)
    tets = torch.tensor([[0, 1, 2, 3]])
    assert _signed_volumes(vertices, tets).item() > 0
    inside = torch.tensor([(case >> i) & 1 for i in range(4)], dtype=torch.bool)
    sdf = torch.where(inside, -1.0, 1.0).double() * torch.tensor([0.3, 0.7, 1.1, 0.5], dtype=torch.float64)
    verts, faces = marching_tetrahedra(vertices, tets, sdf)
    n_inside = int(inside.sum())
    assert faces.shape == ({0: 0, 1: 1, 2: 2, 3: 1, 4: 0}[n_inside], 3)
    assert verts.shape == ({0: 0, 1: 3, 2: 4, 3: 3, 4: 0}[n_inside], 3)
    if not len(faces):
        return
    # sdf(x) = g·x + c, the linear interpolant of the vertex values.
    coeffs = torch.linalg.solve(torch.cat([vertices, torch.ones(4, 1, dtype=torch.float64)], dim=1), sdf)
    g, c = coeffs[:3], coeffs[3]
    torch.testing.assert_close(verts @ g + c, torch.zeros(len(verts), dtype=torch.float64), atol=1e-12, rtol=0)
    normals = _face_normals(verts, faces)
    assert (normals @ g > 0).all()  # outward: from negative towards positive SDF
    assert len(torch.unique(faces)) == len(verts)


def test_sphere_is_watertight_outward_and_on_the_sphere():
    r, radius = 24, 0.6
    grid = cube_tet_grid(r)
    verts, faces = marching_tetrahedra(grid.vertices, grid.tets, grid.vertices.norm(dim=1) - radius)
    mesh = mesh_to_trimesh(verts, faces)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.euler_number == 2
    assert mesh.volume == pytest.approx(4 / 3 * math.pi * radius**3, rel=0.02)
    h = 2.0 / r
    assert (verts.norm(dim=1) - radius).abs().max().item() < 0.1 * h
    centres = verts[faces].double().mean(dim=1)
    assert ((_face_normals(verts, faces) * centres).sum(dim=1) > 0).all()


@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (0.3, -0.5, 0.8)])
def test_plane_gives_a_flat_mesh_on_the_plane(normal):
    grid = cube_tet_grid(8)
    n = torch.tensor(normal) / torch.tensor(normal).norm()
    offset = 0.137
    verts, faces = marching_tetrahedra(grid.vertices, grid.tets, grid.vertices @ n - offset)
    assert len(faces) > 0
    torch.testing.assert_close(verts @ n, torch.full((len(verts),), offset), atol=1e-6, rtol=0)
    normals = _face_normals(verts, faces)
    areas = normals.norm(dim=1) / 2
    assert (areas > 0).all()
    torch.testing.assert_close(normals / (2 * areas[:, None]), n.double().expand_as(normals), atol=1e-5, rtol=0)
    if normal == (0.0, 0.0, 1.0):
        assert areas.sum().item() == pytest.approx(4.0)  # the whole cross-section of [−1, 1]³


def test_constant_sign_gives_an_empty_mesh():
    grid = cube_tet_grid(4)
    for sdf in (torch.rand(len(grid.vertices)) + 0.1, torch.zeros(len(grid.vertices)), -torch.rand(len(grid.vertices)) - 0.1):
        verts, faces = marching_tetrahedra(grid.vertices, grid.tets, sdf)
        assert verts.shape == (0, 3) and faces.shape == (0, 3) and faces.dtype == torch.long


def test_gradients_match_finite_differences():
    grid = cube_tet_grid(3)
    vertices = grid.vertices.double().requires_grad_()
    sdf = (grid.vertices.norm(dim=1) - 0.7 + 0.05 * torch.randn(len(grid.vertices), generator=torch.Generator().manual_seed(0))).double()
    assert sdf.abs().min() > 1e-3  # finite differences must not flip a sign
    assert torch.autograd.gradcheck(lambda v, s: marching_tetrahedra(v, grid.tets, s)[0], (vertices, sdf.requires_grad_()))


def test_raising_the_sdf_shrinks_the_surface():
    grid = cube_tet_grid(16)
    sdf = (grid.vertices.norm(dim=1) - 0.6).double().requires_grad_()
    verts, _ = marching_tetrahedra(grid.vertices.double(), grid.tets, sdf)
    verts.norm(dim=1).mean().backward()
    assert (sdf.grad <= 1e-12).all() and (sdf.grad < 0).sum() > 0
    # The SDF is a distance, so raising it everywhere by δ moves the surface in by about δ.
    assert sdf.grad.sum().item() == pytest.approx(-1.0, abs=0.05)


@pytest.mark.parametrize(("args", "message"), [
    ((torch.zeros(5, 2), torch.zeros(1, 4, dtype=torch.long), torch.zeros(5)), r"vertices must be a float tensor of shape \(V, 3\)"),
    ((torch.zeros(5, 3), torch.zeros(1, 3, dtype=torch.long), torch.zeros(5)), r"tets must be a long tensor of shape \(T, 4\)"),
    ((torch.zeros(5, 3), torch.full((1, 4), 5), torch.zeros(5)), r"tets must index vertices in \[0, 5\), got values in \[5, 5\]"),
    ((torch.zeros(5, 3), torch.zeros(1, 4, dtype=torch.long), torch.zeros(4)), r"sdf must be a float tensor of shape \(5,\)"),
])
def test_marching_validation(args, message):
    with pytest.raises(ValueError, match=message):
        marching_tetrahedra(*args)


# --- DMTet ---------------------------------------------------------------------------------


def test_dmtet_networks_deformation_bound_and_gradients():
    cfg = dmtet_config(grid_resolution=8, hidden_dim=16, frequencies=3, deform_scale=0.4)
    dmtet = DMTet(cfg)
    assert dmtet.grid_vertices.shape == (9**3, 3) and dmtet.cell_size == pytest.approx(0.25)
    sdf, offsets = dmtet.sdf_and_deformation()
    assert sdf.shape == (9**3,) and offsets.shape == (9**3, 3)
    assert (offsets == 0).all()  # starts from the regular grid
    with torch.no_grad():
        dmtet.deformation_net[-1].weight.normal_(0.0, 100.0)
        _, offsets = dmtet.sdf_and_deformation()
        assert offsets.abs().max().item() == pytest.approx(0.4 * 0.25)  # tanh saturates at deform_scale cells
        dmtet.deformation_net[-1].weight.normal_(0.0, 0.1)
    sphere_init(dmtet, 0.5, iterations=100)
    verts, faces = dmtet.mesh()
    assert len(faces) > 0
    (verts.norm(dim=1) - 0.3).square().mean().backward()
    for net in (dmtet.sdf_net, dmtet.deformation_net):
        assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in net.parameters())


def test_same_seed_same_networks_and_albedo_range():
    a, b = DMTet(dmtet_config(grid_resolution=4, seed=3)), DMTet(dmtet_config(grid_resolution=4, seed=3))
    c = DMTet(dmtet_config(grid_resolution=4, seed=4))
    points = torch.rand(50, 3) * 2 - 1
    torch.testing.assert_close(a.albedo(points), b.albedo(points))
    torch.testing.assert_close(a.sdf_and_deformation()[0], b.sdf_and_deformation()[0])
    assert not torch.allclose(a.sdf_and_deformation()[0], c.sdf_and_deformation()[0])
    rgb = a.albedo(points)
    assert rgb.shape == (50, 3) and (rgb > 0).all() and (rgb < 1).all()
    with pytest.raises(ValueError, match=r"points must have shape \(N, 3\), got \(50, 2\)"):
        a.albedo(points[:, :2])


def test_occupancy_sdf_against_brute_force():
    r, bound = 5, 1.0
    grid = cube_tet_grid(r, bound)
    h = 2 * bound / r
    occupied = (grid.vertices - torch.tensor([0.2, 0.0, -0.2])).norm(dim=1) < 0.7
    target = occupancy_sdf(occupied, r, bound)
    d = torch.cdist(grid.vertices.double(), grid.vertices.double())
    to_free = d[:, ~occupied].min(dim=1).values
    to_occupied = d[:, occupied].min(dim=1).values
    expected = torch.where(occupied, h / 2 - to_free, to_occupied - h / 2).clamp(-3 * h, 3 * h)
    torch.testing.assert_close(target.double(), expected, atol=1e-6, rtol=0)
    assert ((target < 0) == occupied).all()


def test_fit_sdf_to_box_mask_recovers_the_box():
    dmtet = DMTet(dmtet_config(grid_resolution=16))
    lo, hi = torch.tensor([-0.4, -0.2, -0.3]), torch.tensor([0.3, 0.5, 0.35])
    occupied = ((dmtet.grid_vertices >= lo) & (dmtet.grid_vertices <= hi)).all(dim=1)
    losses = fit_sdf_to_occupancy(dmtet, occupied, iterations=200)
    assert len(losses) == 200 and losses[-1] < losses[0] / 20
    verts, faces = dmtet.mesh()
    mesh = mesh_to_trimesh(verts, faces)
    assert mesh.is_watertight and mesh.volume > 0
    # The mask sees the box only at vertices; the fitted surface lies within 1.5 cells of it.
    bounds = torch.as_tensor(np.array(mesh.bounds), dtype=torch.float32)
    assert (bounds - torch.stack([lo, hi])).abs().max().item() < 1.5 * dmtet.cell_size


def test_sphere_init_gives_the_sphere():
    dmtet = DMTet(dmtet_config(grid_resolution=16))
    losses = sphere_init(dmtet, radius=0.5, iterations=200)
    assert losses[-1] < losses[0] / 20
    verts, faces = dmtet.mesh()
    assert mesh_to_trimesh(verts, faces).is_watertight
    assert verts.norm(dim=1).mean().item() == pytest.approx(0.5, abs=0.25 * dmtet.cell_size)


def test_fit_validation():
    dmtet = DMTet(dmtet_config(grid_resolution=2))
    with pytest.raises(ValueError, match=r"occupied must be a bool tensor of shape \(27,\), got torch.float32 \(27,\)"):
        fit_sdf_to_occupancy(dmtet, torch.zeros(27))
    with pytest.raises(ValueError, match="occupied must mark some but not all of the 27 vertices, got 27 occupied"):
        fit_sdf_to_occupancy(dmtet, torch.ones(27, dtype=torch.bool))
    half = dmtet.grid_vertices[:, 0] < 0
    with pytest.raises(ValueError, match="iterations must be a positive integer, got 0"):
        fit_sdf_to_occupancy(dmtet, half, iterations=0)
    with pytest.raises(ValueError, match="lr must be a positive finite number, got -0.1"):
        fit_sdf_to_occupancy(dmtet, half, lr=-0.1)
    with pytest.raises(ValueError, match=r"radius must lie in \(0, bound = 1.0\), got 1.2"):
        sphere_init(dmtet, radius=1.2)


@pytest.mark.parametrize(("field", "value", "message"), [
    ("grid_resolution", 0, "DMTetConfig.grid_resolution must be a positive integer, got 0"),
    ("hidden_dim", 8.5, "DMTetConfig.hidden_dim must be a positive integer, got 8.5"),
    ("frequencies", -1, "DMTetConfig.frequencies must be a non-negative integer, got -1"),
    ("bound", 0.0, "DMTetConfig.bound must be a positive finite number, got 0.0"),
    ("deform_scale", 0.6, r"DMTetConfig.deform_scale must lie in \[0, 0.5\] \(cells\), got 0.6"),
    ("seed", -2, "DMTetConfig.seed must be a non-negative integer, got -2"),
])
def test_config_validation(field, value, message):
    with pytest.raises(ValueError, match=message):
        dmtet_config(**{field: value})


def test_mesh_to_trimesh_colours():
    verts = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    faces = torch.tensor([[0, 1, 2]])
    mesh = mesh_to_trimesh(verts, faces, torch.tensor([[0.0, 0.5, 1.0], [1, 1, 1], [0.2, 0.2, 0.2]]))
    np.testing.assert_array_equal(mesh.visual.vertex_colors[0], [0, 128, 255, 255])
    np.testing.assert_array_equal(np.asarray(mesh.faces), [[0, 1, 2]])
    assert mesh_to_trimesh(verts, faces).area == pytest.approx(0.5)
    with pytest.raises(ValueError, match=r"colors must have shape \(3, 3\) or \(3, 4\), got \(2, 3\)"):
        mesh_to_trimesh(verts, faces, torch.zeros(2, 3))
