"""Tests of semstruct.nn.contrastive_clip (in-domain CLIP) and the OpenClipScorer adapter."""

import importlib.util

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from orientdream_settings import clip_config

from semstruct.data.synth.objects import random_object
from semstruct.nn.contrastive_clip import clip_score, contrastive_loss, r_precision, train_clip
from semstruct.nn.pretrained_adapters import OpenClipScorer
from semstruct.nn.text_encoder import CaptionTokenizer
from semstruct.render.object_views import render_object, sample_orbit
from semstruct.render.raycast import default_intrinsics

SIZE = 32


pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


def _renders(objects, views: int, seed: int):
    rng, K = np.random.default_rng(seed), default_intrinsics(SIZE, SIZE)
    images, captions = [], []
    for obj in objects:
        poses, _, _ = sample_orbit(rng, views, (0.0, 40.0))
        images += [render_object(obj, K, p, SIZE, SIZE)[0] for p in poses]
        captions += [obj.caption] * views
    return np.stack(images), captions


@pytest.fixture(scope="module")
def trained():
    """12 random objects, 32 training and 8 held-out views each; trained once per module.

    16 epochs: after 8 the held-out R-Precision was 0.90 and 0.94 under the default and AVX2
    kernels but 0.48 under AVX-512 (the BatchNorm statistics of a model still moving fast);
    after 16 it is 0.82-0.85 under all three, far from the 0.5 the test asks.
    """
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    objects = [random_object(np.random.default_rng(200 + i)) for i in range(12)]
    images, captions = _renders(objects, 32, seed=0)
    tokenizer = CaptionTokenizer.from_captions(captions)
    model, history = train_clip(images, captions, tokenizer, clip_config(epochs=16, batch_size=32), progress=False)
    torch.set_num_threads(n)
    return model, history, _renders(objects, 8, seed=1)


class _FixedEmbeddings:
    """A scorer with given unit-norm image and text embeddings (the interface clip_score and r_precision use)."""

    def __init__(self, images: dict, texts: dict):
        self.images, self.texts = images, texts

    def encode_images(self, keys):
        return F.normalize(torch.tensor([self.images[k] for k in keys], dtype=torch.float64), dim=-1)

    def encode_texts(self, keys):
        return F.normalize(torch.tensor([self.texts[k] for k in keys], dtype=torch.float64), dim=-1)


def test_contrastive_loss_is_clip_loss_for_distinct_captions():
    g = torch.Generator().manual_seed(0)
    img, txt = (F.normalize(torch.randn(5, 8, generator=g), dim=-1) for _ in range(2))
    scale = torch.tensor(np.log(1 / 0.07))
    logits = scale.exp() * img @ txt.T
    expected = (F.cross_entropy(logits, torch.arange(5)) + F.cross_entropy(logits.T, torch.arange(5))) / 2
    torch.testing.assert_close(contrastive_loss(img, txt, torch.tensor([4, 0, 2, 1, 3]), scale), expected)


def test_contrastive_loss_merges_repeated_captions():
    g = torch.Generator().manual_seed(1)
    img = F.normalize(torch.randn(3, 4, generator=g), dim=-1)
    t0, t1 = F.normalize(torch.randn(2, 4, generator=g), dim=-1)
    txt = torch.stack([t0, t1, t0])  # images 0 and 2 share caption 0
    scale = torch.tensor(2.0)
    s = scale.exp() * img @ torch.stack([t0, t1]).T  # (3 images, 2 distinct captions)
    i2t = -(torch.log_softmax(s, 1)[[0, 1, 2], [0, 1, 0]]).mean()
    lt = torch.log_softmax(s.T, 1)  # each caption over the 3 images
    t2i = (-(lt[0, 0] + lt[0, 2]) / 2 - lt[1, 1]) / 2
    torch.testing.assert_close(contrastive_loss(img, txt, torch.tensor([7, 3, 7]), scale), (i2t + t2i) / 2)


def test_clip_score_and_r_precision_on_fixed_embeddings():
    model = _FixedEmbeddings(
        images={"i0": [1.0, 0.0], "i1": [0.0, 1.0], "i2": [1.0, 1.0]},
        texts={"cat": [1.0, 0.0], "dog": [0.0, 1.0], "car": [-1.0, 0.0]},
    )
    scores = clip_score(model, ["i0", "i1", "i2", "i0"], ["cat", "cat", "dog", "car"])
    np.testing.assert_allclose(scores, [100.0, 0.0, 100.0 / np.sqrt(2.0), 0.0], atol=1e-9)  # cos < 0 clamps to 0
    # i0 → cat (right), i1 → dog (wrong: its prompt is cat), i2 ties cat/dog → argmax takes cat (right).
    assert r_precision(model, ["i0", "i1", "i2"], ["cat", "cat", "cat"], ["cat", "dog", "car"]) == pytest.approx(2 / 3)
    with pytest.raises(ValueError, match="prompt_set"):
        r_precision(model, ["i0"], ["bird"], ["cat", "dog"])
    with pytest.raises(ValueError, match="distinct"):
        r_precision(model, ["i0"], ["cat"], ["cat", "cat"])
    with pytest.raises(ValueError, match="captions"):
        clip_score(model, ["i0", "i1"], ["cat"])


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="batch_size"):
        clip_config(batch_size=1)
    with pytest.raises(ValueError, match="init_temperature"):
        clip_config(init_temperature=5.0)


def test_trained_clip_retrieves_the_caption_of_held_out_renders(trained):
    model, history, (images, captions) = trained
    assert list(history.columns) == ["epoch", "loss", "temperature", "seconds"]
    assert history["loss"].iloc[-1] < history["loss"].iloc[0]
    prompt_set = sorted(set(captions))
    chance = 1.0 / len(prompt_set)
    # 0.82-0.85 measured across kernel sets; a model that ignores the image (or a retrieval that
    # scores the wrong axis) sits at chance, 1/11.
    assert r_precision(model, images, captions, prompt_set) > max(0.5, 3 * chance)


def test_clip_score_is_higher_for_matching_captions(trained):
    model, _, (images, captions) = trained
    prompts = sorted(set(captions))
    mismatched = [prompts[(prompts.index(c) + 1) % len(prompts)] for c in captions]  # another object's caption
    matching, wrong = clip_score(model, images, captions), clip_score(model, images, mismatched)
    assert np.all((0.0 <= matching) & (matching <= 100.0))
    assert matching.mean() > wrong.mean() + 20.0


def test_embeddings_are_unit_norm(trained):
    model, _, (images, captions) = trained
    torch.testing.assert_close(model.encode_images(images[:4]).norm(dim=1), torch.ones(4))
    torch.testing.assert_close(model.encode_texts(captions[:4]).norm(dim=1), torch.ones(4))


def test_open_clip_scorer_missing_checkpoint_names_the_file(tmp_path):
    missing = tmp_path / "no_such_clip.bin"
    with pytest.raises(FileNotFoundError, match="no_such_clip.bin"):
        OpenClipScorer("ViT-B-32", missing)


@pytest.mark.skipif(importlib.util.find_spec("open_clip") is not None, reason="open_clip is installed")
def test_open_clip_scorer_without_open_clip_names_the_package(tmp_path):
    checkpoint = tmp_path / "clip.bin"
    checkpoint.write_bytes(b"")
    with pytest.raises(ImportError, match="open_clip_torch"):
        OpenClipScorer("ViT-B-32", checkpoint)


def test_open_clip_scorer_loads_a_local_checkpoint(tmp_path):
    open_clip = pytest.importorskip("open_clip")
    model = open_clip.create_model("ViT-B-32")
    checkpoint = tmp_path / "random_vit_b_32.bin"
    torch.save(model.state_dict(), checkpoint)
    scorer = OpenClipScorer("ViT-B-32", checkpoint)
    images = np.random.default_rng(0).integers(0, 256, (2, 32, 32, 3), dtype=np.uint8)
    scores = clip_score(scorer, images, ["a red car", "a white cat"])
    assert scores.shape == (2,) and np.all(scores >= 0)
