"""semstruct.chapters.ch4_orientdream: every parameter reaches its library setting, and only from there."""


import numpy as np
import pytest
import torch
from builder_checks import constructed_fields, fields_with_library_defaults

from semstruct.chapters.ch4_orientdream import (
    RING_SAMPLES,
    Ch4OrientdreamParams,
    clip_config,
    decoupled_settings,
    diffusion_train_settings,
    finetune_settings,
    log_progress,
    progress_frames,
    render_ring,
    sds_settings,
    to_uint8,
    unet_config,
    view_classifier_config,
)
from semstruct.methods.orientdream.diffusion import DiffusionTrainSettings
from semstruct.methods.orientdream.text_to_3d import DecoupledSettings, SDSSettings
from semstruct.methods.orientdream.unet import UNetConfig
from semstruct.nn.contrastive_clip import ClipConfig
from semstruct.nn.view_classifier import ViewClassifierConfig

SETTINGS_CLASSES = (
    "semstruct.nn.view_classifier:ViewClassifierConfig",
    "semstruct.nn.contrastive_clip:ClipConfig",
    "semstruct.methods.orientdream.unet:UNetConfig",
    "semstruct.methods.orientdream.diffusion:DiffusionTrainSettings",
    "semstruct.methods.orientdream.text_to_3d:SDSSettings",
    "semstruct.methods.orientdream.text_to_3d:DecoupledSettings",
)

#: Every value differs from its default, so a parameter that does not arrive shows.
CHANGED = Ch4OrientdreamParams(
    seed=4, evaluator_epochs=3, context_dim=48, unet_channels=[16, 32, 48], unet_heads=2, unet_groups=4, base_steps=50, batch_size=8,
    lr=0.002, p_uncond=0.2, prediction="epsilon", finetune_steps=20, finetune_lr=0.0005, sds_iterations=7, t3d_batch=3, t3d_lr=0.02,
    image_size=24, t3d_samples=10, decoupled_iterations=5, nerf_steps_per_eval=2, step_start=0.8, step_end=0.3,
)


def test_changed_values_differ_from_the_defaults():
    defaults = Ch4OrientdreamParams()
    assert not [k for k in CHANGED.model_fields_set if getattr(CHANGED, k) == getattr(defaults, k)]


def test_evaluator_configs_take_epochs_seed_and_the_text_width():
    v, c = view_classifier_config(CHANGED), clip_config(CHANGED)
    assert isinstance(v, ViewClassifierConfig) and (v.epochs, v.seed) == (3, 4)
    assert isinstance(c, ClipConfig) and (c.text_dim, c.epochs, c.seed) == (48, 3, 4)


def test_unet_config_takes_channels_context_heads_and_groups():
    u = unet_config(CHANGED)
    assert isinstance(u, UNetConfig)
    assert (u.channels, u.context_dim, u.heads, u.groups) == ((16, 32, 48), 48, 2, 4)


def test_the_unet_heads_and_groups_are_the_notebooks_former_literals():
    """``heads=4, groups=8`` were literals of the notebook before they were parameters."""
    u = unet_config(Ch4OrientdreamParams())
    assert (u.heads, u.groups) == (4, 8)


@pytest.mark.parametrize("profile", ["smoke", "default", "paper"])
def test_unet_heads_and_groups_are_the_same_in_every_profile(repo_root, profile):
    from semstruct.config import chapter_params, load_params_file

    _, params = chapter_params(load_params_file(repo_root / "params.yaml"), "ch4_orientdream", profile=profile, root=repo_root)
    assert (params["unet_heads"], params["unet_groups"]) == (4, 8)


def test_diffusion_settings_take_the_base_and_the_finetune_schedules():
    d = diffusion_train_settings(CHANGED)
    assert isinstance(d, DiffusionTrainSettings)
    assert (d.steps, d.batch_size, d.lr, d.p_uncond, d.prediction, d.seed) == (50, 8, 0.002, 0.2, "epsilon", 4)
    f = finetune_settings(CHANGED)
    assert (f.steps, f.lr) == (20, 0.0005) and (f.batch_size, f.p_uncond, f.prediction, f.seed) == (8, 0.2, "epsilon", 4)


def test_text_to_3d_settings_take_the_t3d_parameters():
    s = sds_settings(CHANGED)
    assert isinstance(s, SDSSettings)
    assert (s.iterations, s.batch, s.lr, s.width, s.height, s.n_samples, s.seed) == (7, 3, 0.02, 24, 24, 10, 4)
    d = decoupled_settings(CHANGED)
    assert isinstance(d, DecoupledSettings)
    assert (d.iterations, d.nerf_steps_per_eval, d.step_start, d.step_end) == (5, 2, 0.8, 0.3)
    assert (d.batch, d.lr, d.width, d.height, d.n_samples, d.seed) == (3, 0.02, 24, 24, 10, 4)


def test_render_ring_and_the_progress_frames(monkeypatch):
    import semstruct.nn.object_field as object_field

    seen = {}

    def fake_render(field, poses, K, width, height, n_samples):
        seen.update(K=K, size=(width, height), n_samples=n_samples)
        return torch.full((len(poses), 3, height, width), 1.5)

    monkeypatch.setattr(object_field, "render_views", fake_render)
    ring = render_ring(CHANGED, None, np.eye(4)[None].repeat(2, 0))
    assert ring.shape == (2, 3, 24, 24) and float(ring.max()) == 1.0
    assert seen["size"] == (24, 24) and seen["n_samples"] == RING_SAMPLES and seen["K"].shape == (2, 3, 3)
    assert to_uint8(ring).dtype == np.uint8 and to_uint8(ring).shape == (2, 24, 24, 3)

    class Rec:
        def __init__(self):
            self.steps, self.paths = [], []

        def set_time(self, timeline, sequence):
            self.steps.append(sequence)

        def log(self, path, entity):
            self.paths.append(path)

    on_step, frames = progress_frames(CHANGED, "OrientDream-SDS", np.eye(4)[None])
    for step in range(7):
        on_step(step, None)
    assert [step for step, _ in frames] == list(range(7))  # sds_iterations 7: a render every max(1, 7 // 10) = 1 steps
    assert all(image.dtype == np.uint8 and image.shape == (24, 24, 3) and (image == 255).all() for _, image in frames)
    rec = Rec()
    log_progress(rec, "OrientDream-SDS", frames)
    assert rec.steps == list(range(7)) and rec.paths == ["orientdream/progress/orientdream_sds/render"] * 7


def test_no_field_a_builder_sets_has_a_library_default():
    def build():
        view_classifier_config(CHANGED), clip_config(CHANGED), unet_config(CHANGED)
        finetune_settings(CHANGED), sds_settings(CHANGED), decoupled_settings(CHANGED)

    seen = constructed_fields(build, SETTINGS_CLASSES)
    assert set(seen) == {ViewClassifierConfig, ClipConfig, UNetConfig, DiffusionTrainSettings, SDSSettings, DecoupledSettings}
    assert fields_with_library_defaults(seen) == []
