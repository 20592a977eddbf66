"""Tests of semstruct.methods.orientdream.variants: the Chapter 4 diffusion variants built from one base model."""

import numpy as np
import pytest
import torch

from orientdream_settings import diffusion_settings, unet_config

from semstruct.methods.orientdream.variants import (
    ENCODINGS,
    caption_vocabulary,
    finetune_variant,
    load_diffusion_model,
    save_diffusion_model,
    train_base_model,
    with_view_suffixes,
)
from semstruct.render.object_views import orbit_pose

TINY = unet_config(channels=(8, 16), attention_levels=(1,), context_dim=16, heads=2, groups=4)
STEPS = diffusion_settings(steps=3, batch_size=4, seed=0)


pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (6, 8, 8, 3), dtype=np.uint8)
    captions = ["a red bunny", "a blue car", "a red bunny", "a wooden chair", "a blue car", "a wooden chair"]
    poses = np.stack([orbit_pose(a, e) for a, e in zip([0, 60, 120, 180, 240, 300], [0, 10, 20, 30, 40, 65])])
    return images, captions, poses


@pytest.fixture(scope="module")
def base(data):
    images, captions, _ = data
    model, history = train_base_model(images, captions, caption_vocabulary(captions), TINY, STEPS, text_layers=1, progress=False)
    assert len(history) == 3
    return model


def test_view_suffixes_follow_the_threestudio_buckets(data):
    _, _, poses = data
    assert with_view_suffixes(["x"] * 6, poses) == [
        "x, front view", "x, side view", "x, side view", "x, back view", "x, side view", "x, overhead view"
    ]
    tokenizer = caption_vocabulary(["a red bunny"])
    assert tokenizer.unk_id not in tokenizer.encode(["a red bunny, overhead view"]).tolist()[0]


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_every_variant_starts_at_the_base_model_and_keeps_it_unchanged(base, data, encoding):
    images, captions, poses = data
    before = {k: v.clone() for k, v in base.unet.state_dict().items()}
    zero = diffusion_settings(steps=1, batch_size=2, lr=1e-12, seed=0)  # a step too small to move any weight
    variant, _ = finetune_variant(base, encoding, images, captions, poses, zero, progress=False)
    assert variant.name == encoding and all(torch.equal(before[k], v) for k, v in base.unet.state_dict().items())
    x = torch.randn(2, 3, 8, 8)
    t = torch.tensor([500, 100])
    with torch.no_grad():
        cond_v, _ = variant.conditions(["a red bunny", "a blue car"], poses[:2])
        base_captions = with_view_suffixes(["a red bunny", "a blue car"], poses[:2]) if encoding == "text_suffix" else ["a red bunny", "a blue car"]
        ctx, mask = base.text_encoder.encode(base_captions)
        eps_base = base.unet(x, t, ctx, mask)
        eps_var = variant.unet(x, t, cond_v.context, cond_v.mask, cond_v.camera)
    # zero-initialised embeddings: the fine-tune starts exactly at the base model (rotary rotates the context, so not there)
    if encoding != "rotary":
        torch.testing.assert_close(eps_var, eps_base, atol=1e-5, rtol=1e-5)
    assert variant.uses_camera == (encoding == "camera_matrix") and (variant.orientation is not None) == (encoding not in ("text_suffix", "camera_matrix"))


def test_finetuned_orientation_makes_the_view_matter_and_survives_saving(base, data, tmp_path):
    images, captions, poses = data
    variant, _ = finetune_variant(base, "quaternion_sine", images, captions, poses, diffusion_settings(steps=20, batch_size=4, lr=1e-2), progress=False)
    front, back = variant.conditions(["a red bunny"], poses[:1])[0], variant.conditions(["a red bunny"], poses[3:4])[0]
    assert not torch.allclose(front.context, back.context)
    path = save_diffusion_model(variant, tmp_path / "m.pt")
    loaded = load_diffusion_model(path)
    a = variant.sample(["a red bunny"], poses[:1], size=8, guidance_scale=3.0, steps=4, generator=torch.Generator().manual_seed(1))
    b = loaded.sample(["a red bunny"], poses[:1], size=8, guidance_scale=3.0, steps=4, generator=torch.Generator().manual_seed(1))
    assert a.shape == (1, 8, 8, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)


def test_bad_inputs_are_named(base, data, tmp_path):
    images, captions, poses = data
    with pytest.raises(ValueError, match="encoding must be one of"):
        finetune_variant(base, "euler_angles", images, captions, poses, STEPS)
    with pytest.raises(ValueError, match=r"poses must have shape \(2, 4, 4\)"):
        base.conditions(["a", "b"], poses[:1])
    with pytest.raises(FileNotFoundError, match="diffusion model not found"):
        load_diffusion_model(tmp_path / "none.pt")
    torch.save({"x": 1}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a semstruct diffusion model file"):
        load_diffusion_model(tmp_path / "other.pt")


@pytest.mark.parametrize("encoding", ["base", "text_suffix", "quaternion_sine", "camera_matrix"])
def test_guidance_of_a_variant_conditions_like_its_sampler(base, data, encoding):
    images, captions, poses = data
    model = base if encoding == "base" else finetune_variant(base, encoding, images, captions, poses, STEPS, progress=False)[0]
    guidance = model.guidance("a blue car", scale=4.0)
    x, t = torch.randn(2, 3, 8, 8), torch.tensor([700, 300])
    pose_t = torch.as_tensor(poses[:2])
    cond, uncond = model.conditions(["a blue car"] * 2, poses[:2])
    with torch.no_grad():
        expected = model.unet(x, t, uncond.context, uncond.mask, uncond.camera)
        expected = expected + 4.0 * (model.unet(x, t, cond.context, cond.mask, cond.camera) - expected)
    az = torch.tensor([0.0, 60.0])
    el = torch.tensor([0.0, 10.0])
    torch.testing.assert_close(guidance.eps(x, t, pose_t, az, el), expected, atol=1e-5, rtol=1e-4)
