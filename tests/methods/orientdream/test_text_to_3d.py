import math

import numpy as np
import pytest
import torch

from orientdream_settings import DECOUPLED, SDS, decoupled_settings, sds_settings, unet_config

from semstruct.methods.orientdream.diffusion import NoiseSchedule, guided_eps, make_condition
from semstruct.methods.orientdream.orientation_encoding import OrientationEmbedding, view_suffix
from semstruct.methods.orientdream.text_to_3d import (
    DEFAULT_FOV,
    CameraRanges,
    DecoupledSettings,
    SDSSettings,
    anneal,
    camera_guidance,
    decoupled_target,
    flatten_pose,
    optimize_decoupled,
    optimize_sds,
    orientation_guidance,
    sample_cameras,
    text_guidance,
)
from semstruct.methods.orientdream.unet import ConditionalUNet
from semstruct.nn.object_field import ObjectField, ObjectFieldConfig, render_views
from semstruct.nn.text_encoder import CaptionTokenizer, TextEncoder
from semstruct.render.raycast import default_intrinsics

pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


SIZE = 16
FIELD = ObjectFieldConfig(levels=4, log2_table=12, base_resolution=8, finest_resolution=32, hidden_dim=16)
COMMON = dict(batch=2, width=SIZE, height=SIZE, n_samples=16)
RANGES = CameraRanges()


def disc_target() -> torch.Tensor:
    """(3, H, W) in [−1, 1]: a red disc on white, what a sphere of radius 0.6 at the origin looks like from every orbit camera."""
    focal = default_intrinsics(SIZE, SIZE)[0, 0]
    radius_px = focal * math.tan(math.asin(0.6 / 2.5))
    v, u = np.mgrid[0:SIZE, 0:SIZE]
    c = (SIZE - 1) / 2
    image = np.ones((3, SIZE, SIZE), np.float32)
    image[:, (u - c) ** 2 + (v - c) ** 2 <= radius_px**2] = np.array([0.9, 0.3, 0.2], np.float32)[:, None]
    return torch.from_numpy(image) * 2 - 1


class TargetGuidance:
    """A prior whose clean-image estimate is always ``target``: ε̂ inverts the forward process of ``target``."""

    def __init__(self, target):
        self.schedule, self.target, self.calls = NoiseSchedule(), target, 0

    def eps(self, x_t, t, poses, azimuths, elevations):
        self.calls += 1
        ab = self.schedule.alpha_bar(t).float().reshape(-1, 1, 1, 1)
        return (x_t - ab.sqrt() * self.target) / (1 - ab).sqrt()


class RecordingSchedule(NoiseSchedule):
    """Keeps the noise of the last forward process, so that an oracle can predict it exactly."""

    def q_sample(self, x0, t, noise):
        self.last_noise = noise
        return super().q_sample(x0, t, noise)


class OracleGuidance:
    """A perfect model of the current rendering: ε̂ is exactly the noise that was added."""

    def __init__(self):
        self.schedule = RecordingSchedule()

    def eps(self, x_t, t, poses, azimuths, elevations):
        return self.schedule.last_noise.clone()


def rendering_mse(field, target) -> float:
    cams = sample_cameras(RANGES, 6, torch.Generator().manual_seed(123), width=SIZE, height=SIZE)
    with torch.no_grad():
        x = render_views(field, cams.poses, cams.K, SIZE, SIZE, n_samples=16) * 2 - 1
    return float(((x - target) ** 2).mean())


# ----------------------------------------------------------------------------- cameras


def test_sample_cameras_respect_the_ranges():
    ranges = CameraRanges(elevation_range=(5, 40), azimuth_range=(-90, 30), distance_range=(2.0, 3.0), fov_range=(40, 60))
    cams = sample_cameras(ranges, 300, torch.Generator().manual_seed(0), width=20, height=10)
    assert cams.poses.shape == (300, 4, 4) and cams.K.shape == (300, 3, 3)
    assert cams.azimuths.min() >= -90 and cams.azimuths.max() <= 30 and cams.azimuths.max() - cams.azimuths.min() > 100
    assert cams.elevations.min() >= 5 and cams.elevations.max() <= 40
    centres = cams.poses[:, :3, 3].double()
    distance = centres.norm(dim=1)
    assert distance.min() >= 2.0 - 1e-5 and distance.max() <= 3.0 + 1e-5
    torch.testing.assert_close(torch.rad2deg(torch.asin(centres[:, 2] / distance)).float(), cams.elevations, atol=1e-3, rtol=0)
    fov = torch.rad2deg(2 * torch.atan(10.0 / cams.K[:, 0, 0]))
    assert fov.min() >= 40 - 1e-3 and fov.max() <= 60 + 1e-3
    torch.testing.assert_close(cams.K[:, :2, 2], torch.tensor([9.5, 4.5]).expand(300, 2))
    # Every camera looks at the origin.
    torch.testing.assert_close(cams.poses[:, :3, 2], -(centres / distance[:, None]).float(), atol=1e-5, rtol=0)
    again = sample_cameras(ranges, 300, torch.Generator().manual_seed(0), width=20, height=10)
    assert torch.equal(again.poses, cams.poses)


def test_azimuth_zero_is_the_front_and_defaults_are_the_object_data_camera():
    cams = sample_cameras(CameraRanges(elevation_range=(0, 0), azimuth_range=(0, 0)), 1)
    torch.testing.assert_close(cams.poses[0, :3, 3], torch.tensor([0.0, 2.5, 0.0]))
    torch.testing.assert_close(cams.poses[0, :3, 2], torch.tensor([0.0, -1.0, 0.0]))
    torch.testing.assert_close(cams.K[0], torch.as_tensor(default_intrinsics(32, 32), dtype=torch.float32))
    assert DEFAULT_FOV == pytest.approx(57.95, abs=0.01)
    left = sample_cameras(CameraRanges(elevation_range=(0, 0), azimuth_range=(90, 90)), 1)
    torch.testing.assert_close(left.poses[0, :3, 3], torch.tensor([-2.5, 0.0, 0.0]))  # azimuth 90: the left side, −x


@pytest.mark.parametrize(
    "change, match",
    [
        ({"elevation_range": (-10, 90)}, "elevation_range"),
        ({"elevation_range": (30, 10)}, "elevation_range"),
        ({"azimuth_range": (0,)}, "azimuth_range"),
        ({"distance_range": (0.5, 2.0)}, "distance_range"),
        ({"fov_range": (0, 60)}, "fov_range"),
    ],
)
def test_camera_ranges_validation(change, match):
    with pytest.raises(ValueError, match=match):
        CameraRanges(**change)


# ----------------------------------------------------------------------------- guidance


@pytest.fixture(scope="module")
def prior():
    tokenizer = CaptionTokenizer.from_captions(["a red chair" + view_suffix(a, e) for a, e in [(0, 0), (90, 0), (180, 0), (0, 80)]])
    torch.manual_seed(0)
    encoder = TextEncoder(tokenizer, dim=16, layers=1, heads=2).eval()
    config = dict(channels=(8, 16), attention_levels=(1,), context_dim=16, heads=2, groups=4)
    unet, camera_unet = ConditionalUNet(unet_config(**config)), ConditionalUNet(unet_config(**config, camera_dim=16))
    with torch.no_grad():  # away from the zero initialisation, so that every input matters
        for p in [*unet.parameters(), *camera_unet.parameters()]:
            p.normal_(0.0, 0.2)
    return encoder, unet.eval(), camera_unet.eval()


def test_text_guidance_prompts_each_view_with_its_suffix(prior):
    encoder, unet, _ = prior
    cams = sample_cameras(CameraRanges(elevation_range=(0, 0), azimuth_range=(0, 180)), 3, torch.Generator().manual_seed(0))
    guidance = text_guidance(unet, encoder, "a red chair", scale=7.5)
    cond, uncond = guidance.conditions(cams.poses, cams.azimuths, cams.elevations)
    captions = ["a red chair" + view_suffix(a, e) for a, e in zip(cams.azimuths.tolist(), cams.elevations.tolist())]
    torch.testing.assert_close(cond.context, make_condition(encoder, captions).context)
    torch.testing.assert_close(uncond.context, make_condition(encoder, [""] * 3).context)
    x_t, t = torch.randn(3, 3, 32, 32), torch.tensor([100, 500, 900])
    eps = guidance.eps(x_t, t, cams.poses, cams.azimuths, cams.elevations)
    torch.testing.assert_close(eps, guided_eps(unet, x_t, t, cond, uncond, 7.5))
    assert not eps.requires_grad
    plain = text_guidance(unet, encoder, "a red chair", suffix=False).conditions(cams.poses, cams.azimuths, cams.elevations)[0]
    torch.testing.assert_close(plain.context, make_condition(encoder, ["a red chair"] * 3).context)
    assert guidance.scale == 7.5 and text_guidance(unet, encoder, "a red chair").scale == 100.0


def test_orientation_guidance_conditions_on_the_pose(prior):
    encoder, unet, _ = prior
    torch.manual_seed(0)
    orientation = OrientationEmbedding(context_dim=16, zero_init=False)
    cams = sample_cameras(CameraRanges(elevation_range=(10, 10), azimuth_range=(0, 0)), 1)
    back = sample_cameras(CameraRanges(elevation_range=(10, 10), azimuth_range=(180, 180)), 1)
    guidance = orientation_guidance(unet, encoder, orientation, "a red chair", scale=3.0)
    cond, uncond = guidance.conditions(cams.poses, cams.azimuths, cams.elevations)
    expected = make_condition(encoder, ["a red chair"], orientation=orientation, poses=cams.poses)
    torch.testing.assert_close(cond.context, expected.context)
    torch.testing.assert_close(uncond.context, make_condition(encoder, [""], orientation=orientation, poses=cams.poses).context)
    x_t, t = torch.randn(1, 3, 16, 16), torch.tensor([400])
    front_eps = guidance.eps(x_t, t, cams.poses, cams.azimuths, cams.elevations)
    back_eps = guidance.eps(x_t, t, back.poses, back.azimuths, back.elevations)
    assert (front_eps - back_eps).abs().max() > 1e-4


def test_camera_guidance_feeds_the_flattened_pose(prior):
    encoder, unet, camera_unet = prior
    cams = sample_cameras(RANGES, 2, torch.Generator().manual_seed(0))
    guidance = camera_guidance(camera_unet, encoder, None, "a red chair", scale=5.0)
    cond, uncond = guidance.conditions(cams.poses, cams.azimuths, cams.elevations)
    torch.testing.assert_close(cond.camera, cams.poses.reshape(2, 16))
    torch.testing.assert_close(uncond.camera, flatten_pose(cams.poses))
    custom = camera_guidance(camera_unet, encoder, lambda p: 2 * flatten_pose(p), "a red chair")
    torch.testing.assert_close(custom.conditions(cams.poses, cams.azimuths, cams.elevations)[0].camera, 2 * cams.poses.reshape(2, 16))
    with pytest.raises(ValueError, match="camera_dim"):
        camera_guidance(unet, encoder, None, "a red chair")
    with pytest.raises(ValueError, match="camera_dim"):
        text_guidance(camera_unet, encoder, "a red chair")


# ----------------------------------------------------------------------------- SDS


def test_sds_with_a_perfect_model_leaves_the_field_unchanged():
    field = ObjectField(FIELD)
    before = [p.detach().clone() for p in field.parameters()]
    history = optimize_sds(field, OracleGuidance(), RANGES, sds_settings(iterations=5, **COMMON), progress=False)
    assert (history.grad_norm == 0).all() and (history.loss == 0).all()
    for a, b in zip(before, field.parameters()):
        assert torch.equal(a, b)


def test_sds_pulls_the_rendering_towards_the_prior_image():
    field, target = ObjectField(FIELD), disc_target()
    before = rendering_mse(field, target)
    guidance = TargetGuidance(target)
    history = optimize_sds(field, guidance, RANGES, sds_settings(iterations=120, lr=3e-2, **COMMON), progress=False)
    assert rendering_mse(field, target) < before / 20
    assert guidance.calls == 120 and history.diffusion_evals.tolist() == list(range(1, 121))
    assert list(history.columns) == ["step", "loss", "grad_norm", "t_mean", "diffusion_evals", "nerf_updates", "seconds", "elapsed"]
    lo, hi = int(0.02 * 1000), int(0.98 * 1000)
    assert history.t_mean.between(lo, hi).all()
    assert history.grad_norm.iloc[-10:].mean() < history.grad_norm.iloc[:10].mean() / 5


def test_sds_is_deterministic_and_calls_back_every_step():
    target = disc_target()
    seen = []
    runs = []
    for _ in range(2):
        field = ObjectField(FIELD)
        history = optimize_sds(field, TargetGuidance(target), RANGES, sds_settings(iterations=4, **COMMON), progress=False,
                               on_step=lambda step, f: seen.append((step, f)))
        runs.append((history.loss.tolist(), [p.detach().clone() for p in field.parameters()]))
    assert runs[0][0] == runs[1][0]
    assert all(torch.equal(a, b) for a, b in zip(runs[0][1], runs[1][1]))
    assert [s for s, _ in seen] == [0, 1, 2, 3] * 2 and isinstance(seen[0][1], ObjectField)


# ----------------------------------------------------------------------------- decoupled


def test_decoupled_pulls_the_rendering_towards_the_prior_image():
    field, target = ObjectField(FIELD), disc_target()
    before = rendering_mse(field, target)
    settings = decoupled_settings(iterations=40, nerf_steps_per_eval=4, lr=3e-2, step_start=1.0, step_end=1.0, **COMMON)
    history = optimize_decoupled(field, TargetGuidance(target), RANGES, settings, progress=False)
    assert rendering_mse(field, target) < before / 20
    assert history.loss_last.iloc[-5:].mean() < history.loss.iloc[:5].mean() / 10


def test_decoupled_default_schedule_converges_through_noisy_ddim_targets():
    # Late in the default schedule t − step ≥ 0 for many views, so targets are x_{t−step} (noisy), not x̂_0.
    field, target = ObjectField(FIELD), disc_target()
    before = rendering_mse(field, target)
    settings = decoupled_settings(iterations=60, lr=3e-2, **COMMON)
    history = optimize_decoupled(field, TargetGuidance(target), RANGES, settings, progress=False)
    assert (history.t_mean > history.step_size).iloc[-20:].any()
    assert rendering_mse(field, target) < before / 10


def test_decoupled_makes_nerf_steps_per_eval_updates_per_diffusion_evaluation():
    field, guidance = ObjectField(FIELD), TargetGuidance(disc_target())
    backward_passes = []
    field.albedo_net[-1].bias.register_hook(lambda grad: backward_passes.append(1))
    settings = decoupled_settings(iterations=6, nerf_steps_per_eval=3, **COMMON)
    history = optimize_decoupled(field, guidance, RANGES, settings, progress=False)
    assert guidance.calls == 6 and len(backward_passes) == 18
    assert history.diffusion_evals.tolist() == [1, 2, 3, 4, 5, 6]
    assert history.nerf_updates.tolist() == [3, 6, 9, 12, 15, 18]
    assert list(history.columns) == [
        "step", "loss", "loss_last", "step_size", "t_mean", "diffusion_evals", "nerf_updates", "seconds", "elapsed"
    ]


@pytest.mark.parametrize("decay", ["linear", "cosine"])
def test_decoupled_step_and_timestep_schedules_decay(decay):
    settings = decoupled_settings(iterations=11, nerf_steps_per_eval=1, step_start=0.8, step_end=0.2, decay=decay, **COMMON)
    steps = [settings.step_size(i, 1000) for i in range(11)]
    assert steps[0] == 800 and steps[-1] == 200 and all(a >= b for a, b in zip(steps, steps[1:]))
    if decay == "linear":
        assert steps == [800 - 60 * i for i in range(11)]
    else:
        assert steps[5] == 500 and steps[1] > 800 - 60  # slow at the start
    assert settings.t_bounds(0) == pytest.approx((0.02, 0.98)) and settings.t_bounds(10) == pytest.approx((0.02, 0.5))
    history = optimize_decoupled(ObjectField(FIELD), TargetGuidance(disc_target()), RANGES, settings, progress=False)
    assert history.step_size.tolist() == steps
    assert history.t_mean.iloc[-1] <= 500


def test_decoupled_target_is_the_ddim_jump_or_the_clean_estimate():
    schedule = NoiseSchedule()
    gen = torch.Generator().manual_seed(0)
    x_t, eps = torch.randn(3, 3, 8, 8, generator=gen), torch.randn(3, 3, 8, 8, generator=gen)
    t = torch.tensor([100, 400, 900])
    target = decoupled_target(schedule, x_t, eps, t, 300)
    torch.testing.assert_close(target[0], schedule.predict_x0(x_t[:1], eps[:1], 100)[0])  # 100 − 300 < 0: x̂_0
    torch.testing.assert_close(target[1:], schedule.ddim_step(x_t[1:], eps[1:], t[1:], t[1:] - 300))
    ab = schedule.alpha_bar(600).float()
    x0 = schedule.predict_x0(x_t[2:], eps[2:], 900)
    torch.testing.assert_close(target[2:], ab.sqrt() * x0 + (1 - ab).sqrt() * eps[2:])  # Eq. (4.6)
    with pytest.raises(ValueError, match="step"):
        decoupled_target(schedule, x_t, eps, t, 0)


def test_anneal():
    assert anneal(1.0, 0.0, 0.25) == pytest.approx(0.75)
    assert anneal(1.0, 0.0, 0.25, "cosine") == pytest.approx(0.5 * (1 + math.cos(math.pi / 4)))
    assert anneal(0.3, 0.1, 1.0, "cosine") == pytest.approx(0.1)
    with pytest.raises(ValueError, match="decay"):
        anneal(1.0, 0.0, 0.5, "step")
    with pytest.raises(ValueError, match="progress"):
        anneal(1.0, 0.0, 1.5)


@pytest.mark.parametrize(
    "cls, change, match",
    [
        (SDSSettings, {"iterations": 0}, r"SDSSettings\.iterations must be a positive integer, got 0"),
        (SDSSettings, {"lr": -1.0}, r"SDSSettings\.lr"),
        (SDSSettings, {"t_range": (0.5, 0.2)}, r"SDSSettings\.t_range must satisfy low <= high inside \[0\.0, 1\.0\]"),
        (SDSSettings, {"t_range": (0.0, 1.2)}, r"SDSSettings\.t_range"),
        (SDSSettings, {"adam_eps": 0.0}, r"SDSSettings\.adam_eps"),
        (SDSSettings, {"background": 2.0}, r"SDSSettings\.background must be a grey level in \[0, 1\], got 2\.0"),
        (DecoupledSettings, {"nerf_steps_per_eval": 0}, r"DecoupledSettings\.nerf_steps_per_eval"),
        (DecoupledSettings, {"step_start": 0.0}, r"DecoupledSettings\.step_start must be a fraction of T in \(0, 1\], got 0\.0"),
        (DecoupledSettings, {"step_end": 1.5}, r"DecoupledSettings\.step_end"),
        (DecoupledSettings, {"decay": "exp"}, r"DecoupledSettings\.decay must be one of \('linear', 'cosine'\), got 'exp'"),
        (DecoupledSettings, {"t_range_end": (0.9, 0.1)}, r"DecoupledSettings\.t_range_end"),
        (DecoupledSettings, {"batch": 1.5}, r"DecoupledSettings\.batch"),
    ],
)
def test_settings_validation(cls, change, match):
    sized = SDS if cls is SDSSettings else DECOUPLED
    with pytest.raises(ValueError, match=match):
        cls(**{**sized, **change})
