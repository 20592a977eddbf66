import numpy as np
import pytest
import torch

from ea3d_settings import distill_settings, dmtet_config

from semstruct.methods.ea3d.distill import (
    DistillTargets,
    distill_dmtets,
    grid_occupancy,
    init_dmtet,
    render_dmtet,
)
from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import default_intrinsics

pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


class Box(torch.nn.Module):
    """Occupancy 0.9 inside the box |x| < 0.4, |y| < 0.25, |z| < 0.3, 0.1 outside."""

    def forward(self, x):
        inside = (x.abs() < torch.tensor([0.4, 0.25, 0.3])).all(dim=-1)
        return torch.where(inside, 0.9, 0.1)


def test_grid_occupancy_and_mask_initialisation_follow_eqs_5_11_to_5_14():
    dmtet, losses = init_dmtet(Box(), dmtet_config(grid_resolution=12), "mask", iterations=150)
    occupied = grid_occupancy(Box(), dmtet)
    v = dmtet.grid_vertices
    assert torch.equal(occupied, (v.abs() < torch.tensor([0.4, 0.25, 0.3])).all(dim=-1))
    verts, _ = dmtet.mesh()
    extent = verts.amax(0) - verts.amin(0)
    assert torch.allclose(extent, torch.tensor([0.8, 0.5, 0.6]), atol=2.5 * dmtet.cell_size)
    assert losses[-1] < losses[0]
    sphere, _ = init_dmtet(None, dmtet_config(grid_resolution=12), "sphere", iterations=150)
    assert sphere.mesh()[0].norm(dim=1).mean().item() == pytest.approx(0.5, abs=sphere.cell_size)


def test_init_dmtet_rejects_unknown_inits_and_empty_masks():
    with pytest.raises(ValueError, match="init must be one of"):
        init_dmtet(Box(), dmtet_config(grid_resolution=4), "cube")
    empty = lambda x: torch.zeros(x.shape[0])  # noqa: E731
    with pytest.raises(ValueError, match="claims no grid vertex"):
        init_dmtet(empty, dmtet_config(grid_resolution=4))
    with pytest.raises(ValueError, match="threshold"):
        grid_occupancy(Box(), init_dmtet(None, dmtet_config(grid_resolution=4), "sphere", iterations=1)[0], threshold=1.5)


def test_distillation_lowers_eq_5_15_and_learns_the_target_colour():
    """Targets: a red box on black (I ∗ R_rm(O) with a binary mask); the DMTet starts from the box's mask."""
    K = default_intrinsics(32, 32)
    poses = np.stack([orbit_pose(a, 20.0) for a in np.linspace(0, 360, 6, endpoint=False)])
    dmtet, _ = init_dmtet(Box(), dmtet_config(grid_resolution=12), "mask", iterations=150)
    with torch.no_grad():
        alpha = render_dmtet(dmtet, poses, K, 32, 32).alpha
    images = torch.zeros(6, 3, 32, 32)
    images[:, 0] = 0.8
    targets = DistillTargets(poses, K, images, (alpha > 0.5).float()[None])
    assert torch.equal(targets.target(0)[:, 1], torch.zeros(6, 32, 32))
    history = distill_dmtets([dmtet], targets, distill_settings(iterations=40, albedo_warmup=10), progress=False)
    assert history["loss"].iloc[-5:].mean() < 0.3 * history["loss"].iloc[:3].mean()
    with torch.no_grad():
        colour = dmtet.albedo(dmtet.mesh()[0]).mean(0)
    assert colour[0] > 0.6 and colour[1] < 0.25
    with pytest.raises(ValueError, match="one DMTet per occupancy mask"):
        distill_dmtets([dmtet, dmtet], targets, distill_settings(iterations=1), progress=False)
    with pytest.raises(ValueError, match="albedo_warmup"):
        distill_settings(albedo_warmup=-1)


def test_distillation_removes_a_surface_where_the_mask_is_empty_even_when_it_is_black():
    """Over a black background a black surface would match an all-black target; the random backgrounds make coverage cost."""
    K = default_intrinsics(24, 24)
    poses = np.stack([orbit_pose(a, 20.0) for a in np.linspace(0, 360, 6, endpoint=False)])
    dmtet, _ = init_dmtet(Box(), dmtet_config(grid_resolution=10), "mask", iterations=100)
    targets = DistillTargets(poses, K, torch.zeros(6, 3, 24, 24), torch.zeros(1, 6, 24, 24))
    with torch.no_grad():
        before = render_dmtet(dmtet, poses, K, 24, 24).alpha.mean()
    distill_dmtets([dmtet], targets, distill_settings(iterations=60, albedo_warmup=10, lr=1e-2), progress=False)
    with torch.no_grad():
        after = render_dmtet(dmtet, poses, K, 24, 24).alpha.mean()
    assert before > 0.05 and after < 0.3 * before
