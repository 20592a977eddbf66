"""Tests for semstruct.nn.r3d: shapes, parameter count, gradients, heads (§6.4.1)."""

import pytest
import torch
from torch.nn import functional as F

from semstruct.nn.losses import supcon_loss
from semstruct.nn.r3d import R3D18, MaskProjection, ProjectionHead


def n_params(module):
    return sum(p.numel() for p in module.parameters())


def r3d18_body_params_by_hand(in_channels):
    """Parameters of the R3D-18 layer list without the head, counted from the architecture."""

    def conv(cin, cout, k):
        return cin * cout * k

    def bn(c):
        return 2 * c

    total = conv(in_channels, 64, 3 * 7 * 7) + bn(64)
    previous = 64
    for c in (64, 128, 256, 512):
        for block in range(2):
            cin = previous if block == 0 else c
            total += conv(cin, c, 27) + bn(c) + conv(c, c, 27) + bn(c)
            if block == 0 and cin != c:
                total += conv(cin, c, 1) + bn(c)
        previous = c
    return total


def test_parameter_count_matches_torchvision_r3d_18():
    model = R3D18(in_channels=3, width=1.0, n_outputs=400)
    head = 512 * 400 + 400
    body = n_params(model) - head
    assert body == r3d18_body_params_by_hand(3) == 33_166_272
    assert abs(body - 33.2e6) / 33.2e6 < 0.02
    # torchvision's r3d_18 with its 400-class Kinetics head has 33,371,472 parameters.
    assert n_params(model) == 33_371_472


def test_eight_channel_model_adds_only_stem_weights():
    assert n_params(R3D18(8, 1.0, 2)) == r3d18_body_params_by_hand(8) + 512 * 2 + 2 == 33_214_338


@pytest.mark.parametrize("width", [0.25, 1.0])
def test_output_shapes(width):
    torch.manual_seed(0)
    model = R3D18(in_channels=8, width=width, n_outputs=2).eval()
    x = torch.randn(1, 8, 16, 64, 64)
    with torch.no_grad():
        assert model(x).shape == (1, 2)
        assert model.embed(x).shape == (1, int(512 * width))
    assert model.feat_dim == int(512 * width)


def test_feature_map_sizes_follow_fig_6_2_with_stem_pool():
    model = R3D18(8, width=0.25, stem_pool=True).eval()
    with torch.no_grad():
        maps = model.feature_maps(torch.zeros(1, 8, 16, 112, 112))
    sizes = [tuple(m.shape[2:]) for m in maps]
    assert sizes == [(16, 56, 56), (8, 28, 28), (4, 14, 14), (2, 7, 7), (1, 4, 4)]
    assert [m.shape[1] for m in maps] == [16, 16, 32, 64, 128]
    # Without the pool (torchvision's R3D) stage 1 keeps the stem's resolution.
    with torch.no_grad():
        plain = R3D18(8, width=0.25).eval().feature_maps(torch.zeros(1, 8, 16, 64, 64))
    assert [tuple(m.shape[2:]) for m in plain] == [(16, 32, 32), (16, 32, 32), (8, 16, 16), (4, 8, 8), (2, 4, 4)]


def test_embed_is_pooled_last_stage_and_forward_is_its_linear_head():
    torch.manual_seed(1)
    model = R3D18(8, width=0.25).eval()
    x = torch.randn(2, 8, 8, 32, 32)
    with torch.no_grad():
        pooled = model.feature_maps(x)[-1].mean(dim=(2, 3, 4))
        torch.testing.assert_close(model.embed(x), pooled)
        torch.testing.assert_close(model(x), model.fc(pooled))


def test_gradients_reach_the_stem():
    torch.manual_seed(2)
    model = R3D18(8, width=0.25).train()
    x = torch.randn(2, 8, 8, 32, 32)
    loss = F.cross_entropy(model(x), torch.tensor([0, 1]))
    loss.backward()
    stem_conv = model.stem[0]
    assert stem_conv.weight.grad is not None
    assert stem_conv.weight.grad.abs().sum() > 0
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in model.parameters())


def test_projection_head_is_unit_norm():
    torch.manual_seed(3)
    head = ProjectionHead(128, 32)
    out = head(10 * torch.randn(5, 128))
    assert out.shape == (5, 32)
    torch.testing.assert_close(out.norm(dim=1), torch.ones(5))
    assert head.mlp[0].out_features == 128
    assert ProjectionHead(128, 32, hidden_dim=64).mlp[0].out_features == 64


def test_mask_projection_equals_one_hot_then_1x1_convolution():
    torch.manual_seed(4)
    proj = MaskProjection(n_classes=81, out_channels=3)
    labels = torch.randint(0, 81, (2, 4, 6, 5))
    out = proj(labels)
    assert out.shape == (2, 3, 4, 6, 5)

    one_hot = F.one_hot(labels, 81).double()  # [B, T, H, W, 81]
    weight = proj.conv.weight.detach().reshape(3, 81).double()
    manual = (one_hot @ weight.T + proj.conv.bias.detach().double()).permute(0, 4, 1, 2, 3)
    torch.testing.assert_close(out.double(), manual, rtol=0, atol=1e-6)

    # Same values and gradients as the literal convolution of the one-hot volume.
    conv_out = proj.conv(F.one_hot(labels, 81).permute(0, 4, 1, 2, 3).float())
    torch.testing.assert_close(out, conv_out)
    g = torch.randn_like(out)
    (grad_gather,) = torch.autograd.grad((out * g).sum(), proj.conv.weight)
    (grad_conv,) = torch.autograd.grad((conv_out * g).sum(), proj.conv.weight)
    torch.testing.assert_close(grad_gather, grad_conv)


def test_mask_projection_rejects_bad_labels():
    proj = MaskProjection()
    with pytest.raises(ValueError, match=r"\[0, 81\)"):
        proj(torch.full((1, 2, 3, 3), 81))
    with pytest.raises(ValueError, match="integer"):
        proj(torch.zeros(1, 2, 3, 3))
    with pytest.raises(ValueError, match="integer"):
        proj(torch.zeros(1, 81, 2, 3, 3, dtype=torch.long))


def test_rgb_flow_mask_clip_through_network_and_contrastive_loss():
    # Fig. 6.2 wiring at CPU size: 3 RGB + 2 flow + 3 projected mask channels → R3D → head → Eq. (6.1).
    torch.manual_seed(5)
    mask_proj, model = MaskProjection(), R3D18(8, width=0.25).train()
    head = ProjectionHead(model.feat_dim, 16)
    batch, t, h, w = 4, 8, 32, 32
    rgb, flow = torch.rand(batch, 3, t, h, w), torch.randn(batch, 2, t, h, w)
    labels_map = torch.randint(0, 81, (batch, t, h, w))
    x = torch.cat([rgb, flow, mask_proj(labels_map)], dim=1)
    z = head(model.embed(x))
    loss = supcon_loss(z[:, None, :], torch.tensor([0, 1, 0, 1]))
    loss.backward()
    assert torch.isfinite(loss)
    assert mask_proj.conv.weight.grad.abs().sum() > 0
    assert model.stem[0].weight.grad.abs().sum() > 0
