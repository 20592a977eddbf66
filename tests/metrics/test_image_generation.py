"""Tests of semstruct.metrics.image_generation (FID, IS, LPIPS-style distance, A-LPIPS) and the LpipsDistance adapter."""

import importlib.util

import numpy as np
import pytest
import torch

from orientdream_settings import view_classifier_config

from semstruct.data.synth.objects import make_object
from semstruct.metrics.image_generation import adjacent_view_distance, frechet_distance, inception_score, perceptual_distance
from semstruct.nn.pretrained_adapters import LpipsDistance
from semstruct.nn.view_classifier import ViewClassifier, unit_images
from semstruct.render.object_views import orbit_pose, render_object
from semstruct.render.raycast import default_intrinsics

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _with_moments(rng, n: int, mean: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """n samples whose sample mean and unbiased sample covariance are exactly ``mean`` and ``cov``."""
    z = rng.standard_normal((n, len(mean)))
    z -= z.mean(0)
    z = z @ np.linalg.inv(np.linalg.cholesky(np.cov(z, rowvar=False))).T  # sample covariance → I
    return mean + z @ np.linalg.cholesky(cov).T


def _sqrtm_psd(a: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eigh(a)
    return (v * np.sqrt(np.clip(w, 0, None))) @ v.T


def test_frechet_distance_of_identical_gaussians_is_zero():
    rng = np.random.default_rng(0)
    feats = rng.standard_normal((200, 6)) @ rng.standard_normal((6, 6))
    assert abs(frechet_distance(feats, feats)) < 1e-6
    cov = np.diag([1.0, 2.0, 0.5])
    a, b = _with_moments(rng, 50, np.zeros(3), cov), _with_moments(rng, 80, np.zeros(3), cov)
    assert abs(frechet_distance(a, b)) < 1e-6


def test_frechet_distance_equals_the_closed_form():
    rng = np.random.default_rng(1)
    mu_a, mu_b = np.array([0.0, 1.0, -2.0]), np.array([1.0, 0.5, 0.0])
    # Diagonal covariances: tr(Σa + Σb − 2 (Σa Σb)^½) = Σ (√a_i − √b_i)².
    a = _with_moments(rng, 40, mu_a, np.diag([1.0, 4.0, 9.0]))
    b = _with_moments(rng, 60, mu_b, np.diag([4.0, 1.0, 1.0]))
    expected = np.sum((mu_a - mu_b) ** 2) + (1 - 2) ** 2 + (2 - 1) ** 2 + (3 - 1) ** 2
    assert frechet_distance(a, b) == pytest.approx(expected, rel=1e-9)
    # General covariances, against the symmetric form tr((Σa^½ Σb Σa^½)^½) computed by eigendecomposition.
    ma, mb = rng.standard_normal((4, 4)), rng.standard_normal((4, 4))
    sa, sb = ma @ ma.T + 0.1 * np.eye(4), mb @ mb.T + 0.1 * np.eye(4)
    a, b = _with_moments(rng, 30, np.ones(4), sa), _with_moments(rng, 30, -np.ones(4), sb)
    root = _sqrtm_psd(sa)
    expected = 16.0 + np.trace(sa) + np.trace(sb) - 2 * np.trace(_sqrtm_psd(root @ sb @ root))
    assert frechet_distance(a, b) == pytest.approx(expected, rel=1e-8)


def test_frechet_distance_with_fewer_samples_than_dimensions_is_finite():
    rng = np.random.default_rng(2)
    value = frechet_distance(rng.standard_normal((5, 16)), rng.standard_normal((5, 16)) + 1.0)
    assert np.isfinite(value) and value > 0
    with pytest.raises(ValueError, match="feature dimension"):
        frechet_distance(np.zeros((3, 2)), np.zeros((3, 4)))
    with pytest.raises(ValueError, match="feats_a"):
        frechet_distance(np.zeros((1, 2)), np.zeros((3, 2)))


def test_inception_score_extremes_and_a_hand_computed_case():
    assert inception_score(np.full((40, 5), 0.2), splits=4) == pytest.approx((1.0, 0.0))
    confident = np.tile(np.eye(5), (8, 1))  # each split of 10 rows covers all 5 classes twice
    assert inception_score(confident, splits=4) == pytest.approx((5.0, 0.0))
    p = np.array([[0.9, 0.1], [0.2, 0.8]])
    marginal = p.mean(0)
    expected = np.exp(np.mean(np.sum(p * np.log(p / marginal), axis=1)))
    assert inception_score(p, splits=1) == pytest.approx((expected, 0.0))
    with pytest.raises(ValueError, match="splits"):
        inception_score(p, splits=3)
    with pytest.raises(ValueError, match="sum to 1"):
        inception_score(np.ones((2, 2)), splits=1)


def test_perceptual_distance_matches_an_independent_computation():
    rng = np.random.default_rng(3)
    a, b = rng.uniform(size=(2, 3, 4, 4)), rng.uniform(size=(2, 3, 4, 4))

    def layers(x):  # two "layers": the image and its 2×2 average pool
        return [x, torch.nn.functional.avg_pool2d(x, 2)]

    def by_hand(fa, fb):
        na = fa / (np.linalg.norm(fa, axis=1, keepdims=True) + 1e-10)
        nb = fb / (np.linalg.norm(fb, axis=1, keepdims=True) + 1e-10)
        return ((na - nb) ** 2).sum(1).mean((1, 2))

    pool = lambda x: x.reshape(2, 3, 2, 2, 2, 2).mean((3, 5))  # noqa: E731
    expected = (by_hand(a, b) + by_hand(pool(a), pool(b))) / 2
    np.testing.assert_allclose(perceptual_distance(layers, a, b), expected, rtol=1e-5)
    np.testing.assert_allclose(perceptual_distance(layers, a, a), 0.0, atol=1e-12)


def _ring(step_deg: float, views: int = 8) -> torch.Tensor:
    obj, K = make_object("dog", np.random.default_rng(5)), default_intrinsics(32, 32)
    images = np.stack([render_object(obj, K, orbit_pose(step_deg * v, 15.0), 32, 32)[0] for v in range(views)])
    return unit_images(images)


def test_adjacent_view_distance_is_zero_for_identical_views_and_grows_with_view_change():
    torch.manual_seed(0)
    features = ViewClassifier(view_classifier_config()).eval().conv_features
    same = _ring(0.0)
    assert adjacent_view_distance(same, features) == pytest.approx(0.0, abs=1e-9)
    small, large = adjacent_view_distance(_ring(5.0), features, closed=False), adjacent_view_distance(_ring(45.0), features)
    assert 0.0 < small < large
    scenes = torch.stack([_ring(5.0), _ring(45.0)])
    assert adjacent_view_distance(scenes, features, closed=False) == pytest.approx(
        (small + adjacent_view_distance(_ring(45.0), features, closed=False)) / 2, rel=1e-5
    )


def test_adjacent_view_distance_pairs_of_open_and_closed_rings():
    views = torch.zeros(3, 3, 2, 2)
    views[0, 0] = views[1, 0] = 1.0  # views 0 and 1 red, view 2 green
    views[2, 1] = 1.0
    identity = lambda x: [x]  # noqa: E731
    # With the image as its only layer, red vs green is |e_r − e_g|² = 2 at every pixel.
    # Open ring: pairs (0, 1) and (1, 2); closed ring adds (2, 0).
    assert adjacent_view_distance(views, identity, closed=False) == pytest.approx((0 + 2) / 2)
    assert adjacent_view_distance(views, identity, closed=True) == pytest.approx((0 + 2 + 2) / 3)
    with pytest.raises(ValueError, match="images_by_azimuth"):
        adjacent_view_distance(views[:1], identity)


def test_lpips_distance_errors_name_the_argument(tmp_path):
    with pytest.raises(ValueError, match="net"):
        LpipsDistance(tmp_path / "alexnet.pth", net="resnet")
    with pytest.raises(FileNotFoundError, match="no_alexnet.pth"):
        LpipsDistance(tmp_path / "no_alexnet.pth")


@pytest.mark.skipif(importlib.util.find_spec("torchvision") is not None, reason="torchvision is installed")
def test_lpips_distance_without_torchvision_says_so(tmp_path):
    weights = tmp_path / "alexnet.pth"
    weights.write_bytes(b"")
    with pytest.raises(ImportError, match="torchvision"):
        LpipsDistance(weights)


def test_lpips_distance_loads_a_local_backbone(tmp_path):
    torchvision = pytest.importorskip("torchvision")
    pytest.importorskip("lpips")
    weights = tmp_path / "alexnet.pth"
    torch.save(torchvision.models.alexnet(weights=None).state_dict(), weights)
    distance = LpipsDistance(weights)
    images = torch.rand(2, 3, 64, 64)
    np.testing.assert_allclose(distance(images, images), 0.0, atol=1e-6)
