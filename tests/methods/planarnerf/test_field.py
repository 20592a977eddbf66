"""Tests of semstruct.methods.planarnerf.field (PlanarNeRF field, Eqs. (3.2)–(3.5))."""

import planarnerf_settings
import pytest
import torch
from torch import nn

from semstruct.methods.planarnerf.field import (
    PlanarNeRFConfig,
    PlanarNeRFField,
    composite,
    depth_guided_samples,
    planarnerf_losses,
    plane_loss,
    render_rays,
    sdf_losses,
    sdf_to_weights,
)

TR = 0.1
SMALL = planarnerf_settings.field(levels=6, log2_table=11, base_resolution=4, voxel_sdf=32)
UNIT = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]


pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


class AnalyticPlaneField(nn.Module):
    """Truncation-normalised SDF of the plane z = 0 (surface seen from above), constant colour and class."""

    def __init__(self, color=(0.2, 0.6, 0.9), n_planes=4, cls=2):
        super().__init__()
        self.config = PlanarNeRFConfig(trunc=TR)
        self.block_plane_gradients = True
        self.color, self.n_planes, self.cls = torch.tensor(color), n_planes, cls

    def forward(self, x):
        logits = torch.full((*x.shape[:-1], self.n_planes), -10.0)
        logits[..., self.cls] = 10.0
        return {"sdf": x[..., 2] / TR, "rgb": self.color.expand(*x.shape[:-1], 3), "plane_logits": logits}


def test_weights_peak_at_surface_and_render_depth():
    z = torch.linspace(0.5, 3.0, 64)[None]
    spacing = float(z[0, 1] - z[0, 0])
    D = 1.73
    sdf = (D - z) / TR
    w = sdf_to_weights(sdf, z, TR)
    assert torch.allclose(w.sum(-1), torch.ones(1))
    assert int(w.argmax()) == int((z - D).abs().argmin())
    assert abs(float(composite(w, z)) - D) < spacing
    c = torch.tensor([0.1, 0.5, 0.7]).expand(1, 64, 3)
    torch.testing.assert_close(composite(w, c), c[:, 0])


def test_mask_behind_first_surface():
    z = torch.linspace(0.5, 3.0, 101)[None]
    # a thin wall at 1.0 … 1.4: the SDF crosses zero at 1.0 and again at 1.4
    sdf = torch.maximum(1.01 - z, z - 1.41) / TR
    w = sdf_to_weights(sdf, z, TR)
    assert float(w[z > 1.01 + TR].sum()) == 0.0
    assert abs(float(composite(w, z)) - 1.01) < 0.03
    unmasked = sdf_to_weights(sdf, z, TR, mask_behind_surface=False)
    assert float(unmasked[z > 1.3].sum()) > 0.3
    # no crossing at all: the ray keeps its weights (deviation from Co-SLAM, documented)
    free = sdf_to_weights(torch.full_like(z, 0.5), z, TR)
    assert torch.allclose(free, torch.full_like(z, 1.0 / 101))


def test_render_rays_analytic_plane():
    R = 5
    origins = torch.tensor([[0.0, 0.0, 1.5]]).repeat(R, 1) + torch.randn(R, 3) * torch.tensor([1.0, 1.0, 0.0])
    dirs = torch.nn.functional.normalize(torch.tensor([[0.1, -0.2, -1.0]]).repeat(R, 1), dim=-1)
    true_depth = 1.5 / -dirs[:, 2]
    z = depth_guided_samples(R, 0.2, 3.0, 48, perturb=True, generator=torch.Generator().manual_seed(0))
    out = render_rays(AnalyticPlaneField(), origins, dirs, z)
    spacing = (3.0 - 0.2) / 47
    assert out["rgb"].shape == (R, 3) and out["depth"].shape == (R,) and out["plane_probs"].shape == (R, 4)
    assert bool(((out["depth"] - true_depth).abs() < spacing).all())
    torch.testing.assert_close(out["rgb"], torch.tensor([[0.2, 0.6, 0.9]]).expand(R, 3))
    assert bool((out["plane_probs"][:, 2] > 0.99).all())
    torch.testing.assert_close(out["acc"], torch.ones(R))


def test_depth_guided_samples():
    d = torch.tensor([1.0, -1.0, 2.5])
    z = depth_guided_samples(3, 0.0, 5.0, 32, target_depth=d, range_d=0.1, n_range_d=11, perturb=False)
    assert z.shape == (3, 43)
    assert bool((z[:, 1:] >= z[:, :-1]).all())
    assert int(((z[0] - 1.0).abs() <= 0.1 + 1e-6).sum()) >= 11
    zp = depth_guided_samples(3, 0.0, 5.0, 32, target_depth=d, generator=torch.Generator().manual_seed(1))
    assert bool((zp[:, 1:] >= zp[:, :-1]).all()) and float(zp.min()) >= 0.0 and float(zp.max()) <= 5.0


def test_field_outputs():
    f = PlanarNeRFField(UNIT, n_planes=5, config=SMALL)
    out = f(torch.rand(7, 9, 3))
    assert out["sdf"].shape == (7, 9) and out["geo"].shape == (7, 9, 15)
    assert out["rgb"].shape == (7, 9, 3) and out["plane_logits"].shape == (7, 9, 5)
    assert bool(((out["rgb"] > 0) & (out["rgb"] < 1)).all())


def _plane_loss_grads(block: bool):
    torch.manual_seed(0)
    f = PlanarNeRFField(UNIT, n_planes=4, config=SMALL)
    f.block_plane_gradients = block
    with torch.no_grad():  # a non-trivial grid, so the SDF varies along the rays
        f.grid.embeddings.normal_(0.0, 0.5)
    R = 32
    origins = torch.rand(R, 3) * 0.5 + 0.25
    dirs = torch.nn.functional.normalize(torch.randn(R, 3), dim=-1)
    z = depth_guided_samples(R, 0.0, 0.8, 16, generator=torch.Generator().manual_seed(0))
    out = render_rays(f, origins, dirs, z)
    plane_loss(out["plane_probs"], torch.randint(0, 4, (R,))).backward()
    return f


def test_plane_gradients_blocked():
    f = _plane_loss_grads(block=True)
    for p in f.geometry_parameters():
        assert p.grad is None or float(p.grad.abs().max()) == 0.0
    assert all(p.grad is not None and float(p.grad.abs().max()) > 0 for p in f.plane_net.parameters())


def test_plane_gradients_unblocked():
    f = _plane_loss_grads(block=False)
    assert f.grid.embeddings.grad is not None and float(f.grid.embeddings.grad.abs().max()) > 0
    for p in f.sdf_net.parameters():
        assert p.grad is not None and float(p.grad.abs().max()) > 0


def test_losses():
    z = torch.linspace(0.5, 3.0, 40).expand(3, 40)
    d = torch.tensor([1.0, 2.0, 0.0])  # last ray has no depth
    exact = ((d[:, None] - z) / TR).clamp(max=1.0)  # 1 in free space, (D − z)/tr in the band
    exact = torch.where(z > d[:, None] + TR, -1.0, exact)
    fs, sd = sdf_losses(z, d, exact, TR)
    assert float(fs) < 1e-10 and float(sd) < 1e-10
    fs2, sd2 = sdf_losses(z, d, exact + 0.5, TR)
    assert float(fs2) > 0 and float(sd2) > 0

    probs = torch.tensor([[0.7, 0.2, 0.1], [0.1, 0.1, 0.8]])
    assert torch.isclose(plane_loss(probs, torch.tensor([0, -1])), -torch.log(torch.tensor(0.7)))
    assert float(plane_loss(probs, torch.tensor([-1, -1]))) == 0.0

    out = {"rgb": torch.rand(3, 3), "depth": torch.tensor([1.0, 2.0, 5.0]), "plane_probs": torch.softmax(torch.randn(3, 3), -1)}
    L = planarnerf_losses(out, out["rgb"].clone(), d, z, exact, torch.tensor([1, -1, 2]), {"plane": 0.5})
    assert set(L) == {"rgb", "depth", "fs", "sdf", "plane", "total"}
    assert float(L["rgb"]) == 0.0 and float(L["depth"]) == 0.0
    assert torch.isclose(L["total"], 0.5 * L["plane"] + 1000 * L["sdf"] + 10 * L["fs"])


def test_fit_single_plane_sdf():
    """200 Adam steps on the SDF and free-space losses of rays looking at the plane z = 0.3."""
    torch.manual_seed(0)
    gen = torch.Generator().manual_seed(0)
    cfg = planarnerf_settings.field(levels=8, log2_table=12, base_resolution=4, voxel_sdf=64)
    f = PlanarNeRFField(UNIT, n_planes=2, config=cfg)
    opt = torch.optim.Adam(
        [{"params": f.grid.parameters(), "eps": 1e-15}, {"params": [*f.sdf_net.parameters(), *f.color_net.parameters()]}],
        lr=0.01, betas=(0.9, 0.99),
    )
    R = 64
    for _ in range(200):
        origins = torch.cat([torch.rand(R, 2, generator=gen) * 0.8 + 0.1, torch.full((R, 1), 0.9)], -1)
        tilt = (torch.rand(R, 2, generator=gen) - 0.5) * 0.3
        dirs = torch.nn.functional.normalize(torch.cat([tilt, -torch.ones(R, 1)], -1), dim=-1)
        depth = 0.6 / -dirs[:, 2]
        z = depth_guided_samples(R, 0.0, 1.0, 16, target_depth=depth, generator=gen)
        out = render_rays(f, origins, dirs, z)
        L = planarnerf_losses(out, torch.full((R, 3), 0.5), depth, z, out["sdf"], None)
        opt.zero_grad()
        L["total"].backward()
        opt.step()
    with torch.no_grad():
        pts = torch.rand(2000, 3) * torch.tensor([0.6, 0.6, 0.1]) + torch.tensor([0.2, 0.2, 0.25])
        err = (f.sdf(pts) * TR - (pts[:, 2] - 0.3)).abs()
    assert float(err.mean()) < 0.003
    assert float(err.max()) < 0.01
