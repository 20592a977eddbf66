"""Tests of semstruct.methods.orientdream.diffusion and diffusion_unet (schedule, DDIM Eqs. (4.6)–(4.7), guidance, Eq. (4.5), SDS)."""

import numpy as np
import pandas as pd
import pytest
import torch
from torch import nn

from orientdream_settings import diffusion_settings, unet_config

from semstruct.methods.orientdream.diffusion import (
    Condition,
    NoiseSchedule,
    ddim_sample,
    ddim_timesteps,
    guided_eps,
    images_to_tensor,
    make_condition,
    sds_grad,
    tensor_to_images,
    train_diffusion,
)
from semstruct.methods.orientdream.orientation_encoding import OrientationEmbedding
from semstruct.methods.orientdream.unet import ConditionalUNet
from semstruct.nn.text_encoder import CaptionTokenizer, TextEncoder
from semstruct.render.object_views import orbit_pose

TINY = unet_config(channels=(8, 16), attention_levels=(1,), context_dim=8, heads=2, groups=4)


pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


def _alphas_cumprod_np(kind="scaled_linear", t=1000):
    if kind == "scaled_linear":
        betas = np.linspace(0.00085**0.5, 0.012**0.5, t, dtype=np.float64) ** 2
    else:
        betas = np.linspace(1e-4, 0.02, t, dtype=np.float64)
    return np.cumprod(1.0 - betas)


def _randomize(module: nn.Module, std: float = 0.1) -> nn.Module:
    """Replace every parameter (including the zero-initialised ones) by Gaussian noise."""
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in module.parameters():
            p.copy_(torch.randn(p.shape, generator=gen) * std)
    return module


def _text(max_length=6, dim=8):
    tok = CaptionTokenizer.from_captions(["a red ball", "a blue cube"], max_length=max_length)
    return TextEncoder(tok, dim=dim, layers=1, heads=2)


# --- schedule -------------------------------------------------------------------------


def test_schedules_match_independent_computation():
    sd = NoiseSchedule()
    ab = _alphas_cumprod_np()
    assert float(sd.betas[0]) == pytest.approx(0.00085) and float(sd.betas[-1]) == pytest.approx(0.012)
    assert np.allclose(sd.alphas_cumprod.numpy(), ab, rtol=1e-12)
    assert float(sd.alphas_cumprod[-1]) == pytest.approx(0.00466, abs=1e-5)  # SD's terminal ᾱ
    assert float(sd.alpha_bar(-1)) == 1.0 and float(sd.alpha_bar(999)) == pytest.approx(ab[-1])
    lin = NoiseSchedule(kind="linear")
    assert np.allclose(lin.alphas_cumprod.numpy(), _alphas_cumprod_np("linear"), rtol=1e-12)


def test_q_sample_statistics():
    sched = NoiseSchedule()
    gen = torch.Generator().manual_seed(0)
    x0 = torch.full((4000, 3, 4, 4), 0.5)
    noise = torch.randn(x0.shape, generator=gen)
    t = 500
    x_t = sched.q_sample(x0, t, noise)
    ab = _alphas_cumprod_np()[t]
    assert float(x_t.mean()) == pytest.approx(0.5 * np.sqrt(ab), abs=0.01)
    assert float(x_t.std()) == pytest.approx(np.sqrt(1 - ab), rel=0.01)
    # Per-sample timesteps broadcast over the image.
    ts = torch.tensor([0, 999])
    x2 = sched.q_sample(x0[:2], ts, noise[:2])
    ab2 = _alphas_cumprod_np()[[0, 999]]
    expected = np.sqrt(ab2)[:, None, None, None] * 0.5 + np.sqrt(1 - ab2)[:, None, None, None] * noise[:2].numpy()
    assert np.allclose(x2.numpy(), expected, atol=1e-6)


def _ddim_numpy(x_t, eps, t, t_prev, ab):
    """Eqs. (4.6)–(4.7) written out in numpy, ᾱ_{−1} = 1."""
    a_t = ab[t]
    a_prev = 1.0 if t_prev < 0 else ab[t_prev]
    x0 = (x_t - np.sqrt(1 - a_t) * eps) / np.sqrt(a_t)
    return np.sqrt(a_prev) * x0 + np.sqrt(1 - a_prev) * eps


def test_ddim_step_matches_numpy_equations():
    sched = NoiseSchedule()
    ab = _alphas_cumprod_np()
    gen = torch.Generator().manual_seed(1)
    x_t = torch.randn(3, 3, 8, 8, generator=gen, dtype=torch.float64)
    eps = torch.randn(3, 3, 8, 8, generator=gen, dtype=torch.float64)
    for t, t_prev in [(999, 949), (700, 300), (10, 9), (500, -1)]:
        got = sched.ddim_step(x_t, eps, t, t_prev).numpy()
        assert np.allclose(got, _ddim_numpy(x_t.numpy(), eps.numpy(), t, t_prev, ab), atol=1e-12)
    # Per-sample timesteps, each row its own jump.
    ts, tps = torch.tensor([999, 600, 20]), torch.tensor([500, -1, 0])
    got = sched.ddim_step(x_t, eps, ts, tps).numpy()
    for b in range(3):
        assert np.allclose(got[b], _ddim_numpy(x_t[b].numpy(), eps[b].numpy(), int(ts[b]), int(tps[b]), ab), atol=1e-12)
    assert np.allclose(
        sched.predict_x0(x_t, eps, 700).numpy(), (x_t.numpy() - np.sqrt(1 - ab[700]) * eps.numpy()) / np.sqrt(ab[700])
    )


def test_ddim_with_true_noise_recovers_x0_and_stays_on_the_forward_process():
    sched = NoiseSchedule()
    gen = torch.Generator().manual_seed(2)
    x0 = torch.rand(2, 3, 8, 8, generator=gen, dtype=torch.float64) * 2 - 1
    eps = torch.randn(x0.shape, generator=gen, dtype=torch.float64)
    x_t = sched.q_sample(x0, 900, eps)
    assert torch.allclose(sched.ddim_step(x_t, eps, 900, -1), x0, atol=1e-12)
    assert torch.allclose(sched.ddim_step(x_t, eps, 900, 400), sched.q_sample(x0, 400, eps), atol=1e-12)


def test_ddim_eta_adds_the_ddim_sigma():
    sched = NoiseSchedule()
    ab = _alphas_cumprod_np()
    x_t = torch.zeros(1, 3, 64, 64, dtype=torch.float64)
    eps = torch.full_like(x_t, 0.3)
    t, tp, eta = 600, 500, 1.0
    out = sched.ddim_step(x_t, eps, t, tp, eta=eta, generator=torch.Generator().manual_seed(0))
    sigma = eta * np.sqrt((1 - ab[tp]) / (1 - ab[t]) * (1 - ab[t] / ab[tp]))
    x0 = (0 - np.sqrt(1 - ab[t]) * 0.3) / np.sqrt(ab[t])
    mean = np.sqrt(ab[tp]) * x0 + np.sqrt(1 - ab[tp] - sigma**2) * 0.3
    z = (out.numpy() - mean) / sigma
    assert abs(z.mean()) < 0.05 and z.std() == pytest.approx(1.0, abs=0.05)


def test_v_prediction_target_and_noise_estimate_invert_each_other():
    gen = torch.Generator().manual_seed(0)
    x0, noise = torch.randn(3, 3, 4, 4, generator=gen), torch.randn(3, 3, 4, 4, generator=gen)
    t = torch.tensor([0, 400, 999])
    ab = torch.as_tensor(_alphas_cumprod_np()[[0, 400, 999]], dtype=torch.float32)[:, None, None, None]
    v_sched, eps_sched = NoiseSchedule(prediction="v_prediction"), NoiseSchedule()
    v = v_sched.target(x0, noise, t)
    torch.testing.assert_close(v, ab.sqrt() * noise - (1 - ab).sqrt() * x0)  # v = √ᾱ ε − √(1 − ᾱ) x0
    x_t = v_sched.q_sample(x0, t, noise)
    torch.testing.assert_close(v_sched.eps_from_output(v, x_t, t), noise, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(v_sched.predict_x0(x_t, v_sched.eps_from_output(v, x_t, t), t), x0, atol=1e-4, rtol=1e-4)
    assert eps_sched.target(x0, noise, t) is noise and eps_sched.eps_from_output(v, x_t, t) is v
    # guidance converts each prediction before mixing them
    cond, uncond = Condition(torch.ones(3, 2, 8)), Condition(torch.zeros(3, 2, 8))
    model = lambda x, t, context, mask, camera: context.mean() * torch.ones_like(x)  # noqa: E731
    expected = v_sched.eps_from_output(torch.ones_like(x_t), x_t, t) * 2.0 - v_sched.eps_from_output(torch.zeros_like(x_t), x_t, t)
    torch.testing.assert_close(guided_eps(model, x_t, t, cond, uncond, 2.0, v_sched), expected)


def test_ddim_timesteps():
    assert ddim_timesteps(1) == [999]
    assert ddim_timesteps(5) == [999, 749, 500, 250, 0]
    ts = ddim_timesteps(50)
    assert len(set(ts)) == 50 and ts == sorted(ts, reverse=True)


# --- guidance and SDS -------------------------------------------------------------------


def test_guided_eps_formula():
    def model(x, t, context, mask, camera):
        return torch.ones_like(x) * context.mean(dim=(1, 2))[:, None, None, None]

    x = torch.zeros(2, 3, 4, 4)
    cond, uncond = Condition(torch.full((2, 1, 8), 2.0)), Condition(torch.full((2, 1, 8), 0.5))
    assert torch.allclose(guided_eps(model, x, 10, cond, uncond, 0.0), torch.full_like(x, 0.5))
    assert torch.allclose(guided_eps(model, x, 10, cond, uncond, 1.0), torch.full_like(x, 2.0))
    assert torch.allclose(guided_eps(model, x, 10, cond, uncond, 7.5), torch.full_like(x, 0.5 + 7.5 * 1.5))


def test_sds_grad_weighting_and_surrogate_loss():
    sched = NoiseSchedule()
    ab = _alphas_cumprod_np()
    gen = torch.Generator().manual_seed(3)
    x = torch.randn(2, 3, 8, 8, generator=gen, dtype=torch.float64, requires_grad=True)
    eps_pred = torch.randn(2, 3, 8, 8, generator=gen, dtype=torch.float64)
    noise = torch.randn(2, 3, 8, 8, generator=gen, dtype=torch.float64)
    t = torch.tensor([20, 980])
    grad, loss = sds_grad(x, eps_pred, noise, t, sched)
    w = 1 - ab[[20, 980]]
    assert np.allclose(grad.numpy(), w[:, None, None, None] * (eps_pred - noise).numpy(), atol=1e-12)
    loss.backward()
    assert torch.allclose(x.grad, grad / 2, atol=1e-12)  # d loss / d x = grad / B


# --- UNet -------------------------------------------------------------------------------


def test_default_unet_size_and_shapes():
    unet = ConditionalUNet(unet_config())
    n = sum(p.numel() for p in unet.parameters())
    assert 300_000 <= n <= 700_000
    context, mask = torch.randn(2, 16, 64), torch.zeros(2, 16, dtype=torch.bool)
    with torch.no_grad():
        for size in (32, 64):
            assert unet(torch.randn(2, 3, size, size), torch.tensor([0, 999]), context, mask).shape == (2, 3, size, size)
        assert unet(torch.randn(2, 3, 32, 32), 5, context).shape == (2, 3, 32, 32)


def test_cross_attention_ignores_masked_context_and_uses_the_rest():
    unet = _randomize(ConditionalUNet(TINY)).eval()
    x = torch.randn(2, 3, 16, 16, generator=torch.Generator().manual_seed(0))
    context = torch.randn(2, 5, 8, generator=torch.Generator().manual_seed(1))
    mask = torch.tensor([[False, False, True, True, True]] * 2)
    with torch.no_grad():
        out = unet(x, 100, context, mask)
        padded = context.clone()
        padded[:, 2:] = 7.0
        assert torch.allclose(unet(x, 100, padded, mask), out, atol=1e-5)
        other = context.clone()
        other[:, :2] += 1.0
        assert not torch.allclose(unet(x, 100, other, mask), out, atol=1e-3)


def test_camera_embedding_starts_neutral_and_then_changes_the_output():
    cfg = unet_config(channels=(8, 16), attention_levels=(1,), context_dim=8, heads=2, groups=4, camera_dim=16)
    unet = ConditionalUNet(cfg)
    _randomize(unet)
    nn.init.zeros_(unet.camera_embed.mlp[-1].weight)
    nn.init.zeros_(unet.camera_embed.mlp[-1].bias)
    x, context = torch.randn(1, 3, 16, 16), torch.randn(1, 3, 8)
    front = torch.tensor(orbit_pose(0.0, 10.0), dtype=torch.float32).reshape(1, 16)
    back = torch.tensor(orbit_pose(180.0, 10.0), dtype=torch.float32).reshape(1, 16)
    with torch.no_grad():
        assert torch.allclose(unet(x, 50, context, camera=front), unet(x, 50, context, camera=back))
        _randomize(unet.camera_embed, std=0.3)
        assert not torch.allclose(unet(x, 50, context, camera=front), unet(x, 50, context, camera=back), atol=1e-3)


def test_unet_validation_messages():
    with pytest.raises(ValueError, match=r"UNetConfig.channels must be divisible by groups=8, got \(32, 20\)"):
        unet_config(channels=(32, 20))
    with pytest.raises(ValueError, match=r"UNetConfig.attention_levels must index channels \(0 … 2\), got \(3,\)"):
        unet_config(attention_levels=(3,))
    unet = ConditionalUNet(TINY)
    with pytest.raises(ValueError, match=r"x must have shape \(B, 3, H, W\) with H and W divisible by 2, got \(1, 3, 15, 16\)"):
        unet(torch.zeros(1, 3, 15, 16), 0, torch.zeros(1, 2, 8))
    with pytest.raises(ValueError, match=r"context must have shape \(1, L, 8\), got \(1, 2, 6\)"):
        unet(torch.zeros(1, 3, 16, 16), 0, torch.zeros(1, 2, 6))
    with pytest.raises(ValueError, match=r"camera must be given exactly when UNetConfig.camera_dim is set \(camera_dim=None\)"):
        unet(torch.zeros(1, 3, 16, 16), 0, torch.zeros(1, 2, 8), camera=torch.zeros(1, 16))


# --- training ---------------------------------------------------------------------------


def test_image_conversion_round_trip():
    img = np.random.default_rng(0).integers(0, 256, (2, 8, 8, 4), dtype=np.uint8)
    x = images_to_tensor(img)
    assert x.shape == (2, 3, 8, 8) and float(x.min()) >= -1 and float(x.max()) <= 1
    assert np.array_equal(tensor_to_images(x), img[..., :3])


def test_overfit_one_image_then_sample_it():
    """A tiny UNet learns one 16×16 image: the ε loss falls ~50× and DDIM draws the image back.

    The image is on a mid-grey background on purpose: with SD's schedule the last step keeps
    √ᾱ_T ≈ 0.07 of the signal, so a model that has not memorised the image's mean colour
    carries a wrong mean from x_T all the way down (the non-zero terminal SNR of Lin et al.
    2024); a mostly white image would test that limitation instead of the sampler.
    """
    yy, xx = np.mgrid[:16, :16]
    img = np.full((1, 16, 16, 3), 128, np.uint8)
    img[0, (yy - 8) ** 2 + (xx - 7) ** 2 < 25] = (220, 40, 40)
    img[0, 1:6, 10:15] = (40, 60, 220)
    x = images_to_tensor(img)
    torch.manual_seed(0)
    text = _text(max_length=4)
    unet = ConditionalUNet(unet_config(channels=(16, 32, 32), attention_levels=(2,), context_dim=8, heads=2, groups=4))
    settings = diffusion_settings(steps=500, batch_size=8, lr=2e-3, p_uncond=0.0, train_text_encoder=False, seed=0)
    history = train_diffusion(unet, text, x, ["a red ball"], settings, progress=False)
    assert list(history.columns) == ["step", "loss", "seconds"] and len(history) == 500
    assert history.loss.iloc[:20].mean() > 20 * history.loss.iloc[-50:].mean()
    cond = make_condition(text, ["a red ball"] * 4)
    baseline = float((x - x.mean(dim=(2, 3), keepdim=True)).abs().mean())  # the image's mean colour: 0.33
    stochastic = ddim_sample(unet, (4, 3, 16, 16), cond, None, 1.0, steps=50, generator=torch.Generator().manual_seed(0), eta=1.0)
    # 0.21 of the baseline under the default, AVX2 and AVX-512 kernels of one CPU, 0.31 on another;
    # the same UNet untrained draws samples 38-52x the baseline away.
    assert float((stochastic - x).abs().mean()) < 0.4 * baseline
    deterministic = ddim_sample(unet, (4, 3, 16, 16), cond, None, 1.0, steps=20, generator=torch.Generator().manual_seed(0))
    assert float((deterministic - x).abs().mean()) < baseline


def test_v_prediction_model_overfits_one_image_and_needs_its_own_schedule_to_sample_it():
    yy, xx = np.mgrid[:16, :16]
    img = np.full((1, 16, 16, 3), 128, np.uint8)
    img[0, (yy - 8) ** 2 + (xx - 7) ** 2 < 25] = (220, 40, 40)
    x = images_to_tensor(img)
    torch.manual_seed(0)
    text = _text(max_length=4)
    unet = ConditionalUNet(unet_config(channels=(16, 32, 32), attention_levels=(2,), context_dim=8, heads=2, groups=4))
    settings = diffusion_settings(steps=300, batch_size=8, lr=2e-3, p_uncond=0.0, train_text_encoder=False, prediction="v_prediction", seed=0)
    train_diffusion(unet, text, x, ["a red ball"], settings, progress=False)
    cond = make_condition(text, ["a red ball"] * 4)
    baseline = float((x - x.mean(dim=(2, 3), keepdim=True)).abs().mean())
    errors = {}
    for name, schedule in (("v", settings.noise_schedule()), ("read as ε", NoiseSchedule())):
        sample = ddim_sample(unet, (4, 3, 16, 16), cond, None, 1.0, steps=20, generator=torch.Generator().manual_seed(0), schedule=schedule)
        errors[name] = float((sample - x).abs().mean())
    assert errors["v"] < 0.5 * baseline < errors["read as ε"]


def test_orientation_fine_tune_trains_the_embedding_and_keeps_a_frozen_text_encoder():
    torch.manual_seed(0)
    text = _text()
    unet = ConditionalUNet(TINY)
    orientation = OrientationEmbedding("quaternion_sine", context_dim=8, hidden_dim=16)
    poses = np.stack([orbit_pose(a, 10.0) for a in (0.0, 90.0, 180.0, 270.0)])
    images = torch.rand(4, 3, 16, 16) * 2 - 1
    before = {k: v.clone() for k, v in text.state_dict().items()}
    settings = diffusion_settings(steps=3, batch_size=4, lr=1e-3, train_text_encoder=False)
    history = train_diffusion(unet, text, images, ["a red ball"] * 4, settings, poses=poses, orientation=orientation, progress=False)
    assert len(history) == 3 and np.isfinite(history.loss).all()
    assert orientation.mlp[-1].weight.abs().sum() > 0  # left its zero start: gradients reach p through c′ = c + p
    assert all(torch.equal(before[k], v) for k, v in text.state_dict().items())
    assert not unet.training and not orientation.training
    # Same seed, same modules at the start → same history.
    torch.manual_seed(0)
    text2, unet2 = _text(), ConditionalUNet(TINY)
    orientation2 = OrientationEmbedding("quaternion_sine", context_dim=8, hidden_dim=16)
    history2 = train_diffusion(unet2, text2, images, ["a red ball"] * 4, settings, poses=poses, orientation=orientation2, progress=False)
    pd.testing.assert_series_equal(history.loss, history2.loss)


def test_caption_dropout_replaces_captions_by_the_empty_prompt():
    """With p_uncond = 1 the caption words never reach the text encoder: their embeddings get no update."""
    torch.manual_seed(0)
    words = lambda enc: enc.token_embedding.weight[4:].clone()  # noqa: E731 (ids from 4 are words)
    for p_uncond, changes in ((1.0, False), (0.0, True)):
        text = _text()
        before = words(text)
        # Three steps: the zero-initialised output layers pass no gradient to the context before that.
        settings = diffusion_settings(steps=3, batch_size=2, lr=1e-2, p_uncond=p_uncond)
        train_diffusion(ConditionalUNet(TINY), text, torch.zeros(2, 3, 16, 16), ["a red ball", "a blue cube"], settings, progress=False)
        assert (not torch.equal(words(text), before)) == changes


def test_camera_input_training_and_validation_messages():
    cfg = unet_config(channels=(8, 16), attention_levels=(1,), context_dim=8, heads=2, groups=4, camera_dim=16)
    poses = np.stack([orbit_pose(a, 0.0) for a in (0.0, 180.0)])
    text, images = _text(), torch.zeros(2, 3, 16, 16)
    settings = diffusion_settings(steps=1, batch_size=2)
    history = train_diffusion(ConditionalUNet(cfg), text, images, ["a", "b"], settings, camera=poses.reshape(2, 16), progress=False)
    assert len(history) == 1
    with pytest.raises(ValueError, match=r"camera must be given exactly when the UNet has camera_dim \(camera_dim=16\)"):
        train_diffusion(ConditionalUNet(cfg), text, images, ["a", "b"], settings, progress=False)
    with pytest.raises(ValueError, match=r"images must be floats of shape .*\(see images_to_tensor\), got torch.uint8"):
        train_diffusion(ConditionalUNet(TINY), text, torch.zeros(2, 3, 16, 16, dtype=torch.uint8), ["a", "b"], settings, progress=False)
    with pytest.raises(ValueError, match=r"images must lie in \[-1, 1\], got values up to 255"):
        train_diffusion(ConditionalUNet(TINY), text, torch.full((2, 3, 16, 16), 255.0), ["a", "b"], settings, progress=False)
    with pytest.raises(ValueError, match="poses and orientation must be given together"):
        train_diffusion(ConditionalUNet(TINY), text, images, ["a", "b"], settings, poses=poses, progress=False)
    with pytest.raises(ValueError, match="got 2 images and 1 captions"):
        train_diffusion(ConditionalUNet(TINY), text, images, ["a"], settings, progress=False)


def test_schedule_and_settings_validation_messages():
    sched = NoiseSchedule()
    x = torch.zeros(1, 3, 4, 4)
    with pytest.raises(ValueError, match=r"t_prev must be smaller than t, got t=100, t_prev=100"):
        sched.ddim_step(x, x, 100, 100)
    with pytest.raises(ValueError, match=r"t must lie in \[0, 999\], got 1000"):
        sched.q_sample(x, 1000, x)
    with pytest.raises(ValueError, match="t must hold integer timesteps, got dtype torch.float32"):
        sched.predict_x0(x, x, torch.tensor(3.0))
    with pytest.raises(ValueError, match=r"kind must be one of \('scaled_linear', 'linear'\), got 'cosine'"):
        NoiseSchedule(kind="cosine")
    with pytest.raises(ValueError, match=r"prediction must be one of \('epsilon', 'v_prediction'\), got 'x0'"):
        NoiseSchedule(prediction="x0")
    with pytest.raises(ValueError, match=r"DiffusionTrainSettings.prediction must be one of \('epsilon', 'v_prediction'\), got 'sample'"):
        diffusion_settings(prediction="sample")
    with pytest.raises(ValueError, match=r"steps must be an integer in \[1, 1000\], got 0"):
        ddim_timesteps(0)
    with pytest.raises(ValueError, match=r"DiffusionTrainSettings.p_uncond must be in \[0, 1\], got 1.5"):
        diffusion_settings(p_uncond=1.5)
    with pytest.raises(ValueError, match="DiffusionTrainSettings.steps must be a positive integer, got 0"):
        diffusion_settings(steps=0)
    with pytest.raises(ValueError, match="guidance_scale must be 1 without an unconditional input, got 7.5"):
        ddim_sample(ConditionalUNet(TINY), (1, 3, 16, 16), Condition(torch.zeros(1, 2, 8)), None, 7.5, steps=2)
