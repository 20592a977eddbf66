"""Tests of semstruct.nn.view_classifier (the in-domain azimuth / category classifier of Ch. 4)."""

import numpy as np
import pytest
import torch

from orientdream_settings import view_classifier_config

from semstruct.data.synth.objects import make_object
from semstruct.methods.orientdream.janus import count_janus
from semstruct.nn.view_classifier import (
    ViewClassifier,
    azimuth_bins,
    bin_centres_deg,
    predict_views,
    train_view_classifier,
    unit_images,
)
from semstruct.render.object_views import orbit_pose, render_object, sample_orbit
from semstruct.render.raycast import default_intrinsics
from semstruct.types.procedural_object import CATEGORIES

SIZE = 32


pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


def _renders(objects, views: int, seed: int):
    """Renders (N, H, W, 3) uint8, azimuths (N,), category names (N,) of random orbit views of each object."""
    rng, K = np.random.default_rng(seed), default_intrinsics(SIZE, SIZE)
    images, azimuths, categories = [], [], []
    for obj in objects:
        poses, a, _ = sample_orbit(rng, views, (0.0, 40.0))
        images += [render_object(obj, K, p, SIZE, SIZE)[0] for p in poses]
        azimuths.append(a)
        categories += [obj.category] * views
    return np.stack(images), np.concatenate(azimuths), np.array(categories)


@pytest.fixture(scope="module")
def trained():
    """One object per category, 48 training views and 16 held-out views each; trained once per module."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    objects = [make_object(c, np.random.default_rng(100 + i)) for i, c in enumerate(CATEGORIES)]
    train = _renders(objects, 48, seed=0)
    model, history = train_view_classifier(*train, view_classifier_config(epochs=10, batch_size=32), progress=False)
    torch.set_num_threads(n)
    return model, history, _renders(objects, 16, seed=1), objects


def test_azimuth_bins_centre_bin_zero_on_the_front():
    a = np.array([0.0, 22.4, 22.5, 45.0, 180.0, 337.4, 337.5, 359.0, -30.0, 720.0])
    assert azimuth_bins(a).tolist() == [0, 0, 1, 1, 4, 7, 0, 0, 7, 0]
    assert azimuth_bins([90.0], n_bins=4).tolist() == [1]
    np.testing.assert_allclose(bin_centres_deg(8), np.arange(8) * 45.0)
    with pytest.raises(ValueError, match="n_bins"):
        azimuth_bins([0.0], n_bins=0)


def test_unit_images_formats_and_errors():
    u8 = np.full((2, 4, 5, 4), 255, np.uint8)
    x = unit_images(u8)
    assert x.shape == (2, 3, 4, 5) and x.dtype == torch.float32 and float(x.max()) == 1.0
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        unit_images(torch.full((1, 3, 4, 4), 2.0))
    with pytest.raises(ValueError, match="images"):
        unit_images(np.zeros((2, 4, 4), np.uint8))


def test_config_validation_names_the_field():
    with pytest.raises(ValueError, match="n_bins"):
        view_classifier_config(n_bins=1)
    with pytest.raises(ValueError, match="lr"):
        view_classifier_config(lr=0.0)
    with pytest.raises(ValueError, match="channels"):
        view_classifier_config(channels=())


def test_shapes_of_heads_features_and_conv_layers():
    model = ViewClassifier(view_classifier_config(channels=(8, 16), feature_dim=24)).eval()
    az, cat, feats = model(torch.rand(3, 3, 16, 16))
    assert az.shape == (3, 8) and cat.shape == (3, len(CATEGORIES)) and feats.shape == (3, 24)
    maps = model.conv_features(torch.rand(3, 3, 16, 16))
    assert [tuple(m.shape) for m in maps] == [(3, 8, 16, 16), (3, 16, 8, 8)]


def test_azimuth_deg_is_the_circular_mean_of_bin_probabilities():
    model = ViewClassifier(view_classifier_config(channels=(4,), feature_dim=8))
    probs = np.array([0.4, 0.05, 0.0, 0.0, 0.0, 0.0, 0.05, 0.5]) + 1e-12
    with torch.no_grad():
        model.azimuth_head.weight.zero_()
        model.azimuth_head.bias.copy_(torch.tensor(np.log(probs)))
    out = predict_views(model, np.zeros((2, 8, 8, 3), np.uint8))
    p = probs / probs.sum()
    expected = np.degrees(np.angle((p * np.exp(1j * np.radians(np.arange(8) * 45.0))).sum())) % 360.0
    np.testing.assert_allclose(out["azimuth_probs"], np.tile(p, (2, 1)), atol=1e-6)
    np.testing.assert_allclose(out["azimuth_deg"], expected, atol=1e-4)
    assert 315.0 < expected < 360.0  # across the seam: neither 0 nor a linear mean of bin indices
    np.testing.assert_allclose(out["front_prob"], p[0], atol=1e-6)
    np.testing.assert_allclose(out["category_probs"].sum(1), 1.0)
    assert out["features"].shape == (2, 8)


def test_training_is_deterministic_and_logs_every_epoch():
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (12, 16, 16, 3), dtype=np.uint8)
    azimuths, categories = rng.uniform(0, 360, 12), rng.integers(0, len(CATEGORIES), 12)
    cfg = view_classifier_config(channels=(4, 8), feature_dim=16, epochs=2, batch_size=8, seed=3)
    _, h1 = train_view_classifier(images, azimuths, categories, cfg, progress=False)
    _, h2 = train_view_classifier(images, azimuths, categories, cfg, progress=False)
    assert list(h1.columns) == ["epoch", "loss", "azimuth_accuracy", "category_accuracy", "seconds"]
    assert h1["epoch"].tolist() == [0, 1]
    np.testing.assert_allclose(h1["loss"], h2["loss"])
    with pytest.raises(ValueError, match="categories"):
        train_view_classifier(images, azimuths, ["spaceship"] * 12, cfg, progress=False)
    with pytest.raises(ValueError, match="azimuth"):
        train_view_classifier(images, azimuths[:5], categories, cfg, progress=False)


def test_trained_classifier_reads_azimuth_and_category_of_held_out_views(trained):
    model, history, (images, azimuths, categories), _ = trained
    assert history["loss"].iloc[-1] < history["loss"].iloc[0]
    out = predict_views(model, images)
    chance = 1.0 / len(CATEGORIES)
    azimuth_accuracy = (out["azimuth_probs"].argmax(1) == azimuth_bins(azimuths)).mean()
    category_accuracy = (out["category_probs"].argmax(1) == [CATEGORIES.index(c) for c in categories]).mean()
    assert azimuth_accuracy > 3 * chance  # chance 1/8
    assert category_accuracy > 4 * chance
    error = np.abs(np.mod(out["azimuth_deg"] - azimuths + 180.0, 360.0) - 180.0)
    assert np.median(error) < 45.0  # a random guess has median error 90°


def test_janus_counter_on_classifier_predictions_of_constructed_rings(trained):
    """Rings of 16 cameras whose views are renders of the training objects at chosen source azimuths."""
    model, _, _, objects = trained
    cameras = np.arange(0.0, 360.0, 22.5)
    wrapped = np.mod(cameras + 180.0, 360.0) - 180.0
    sources = {
        "consistent": cameras,  # an ordinary object
        "two_faced": np.where(np.abs(wrapped) > 90.0, wrapped - 180.0 * np.sign(wrapped), wrapped),  # front on the back too
        "constant": np.zeros_like(cameras),  # shows its front to every camera
    }
    K = default_intrinsics(SIZE, SIZE)
    counts = {}
    for name, source in sources.items():
        views = np.stack([render_object(obj, K, orbit_pose(a, 20.0), SIZE, SIZE)[0] for obj in objects for a in source])
        out = predict_views(model, views)
        shape = (len(objects), len(cameras))
        counts[name] = count_janus(out["azimuth_deg"].reshape(shape), cameras, out["front_prob"].reshape(shape))
    assert counts["consistent"].count <= 3  # of 8: the classifier is small and briefly trained (1–2 seen over seeds)
    assert counts["two_faced"].count == counts["constant"].count == len(objects)
    assert all("does_not_turn" in r for r in counts["constant"].reasons)
    assert counts["two_faced"].n_front_ranges.mean() > counts["consistent"].n_front_ranges.mean()
