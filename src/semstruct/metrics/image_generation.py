"""Image generation metrics of §4.4: FID, Inception Score, an LPIPS-style distance and A-LPIPS.

The formulas are those of the cited metrics; the networks that supply features are
whatever the caller passes. In this repository those are the in-domain stand-ins of
:mod:`semstruct.nn.view_classifier` (penultimate features and category probabilities
in place of Inception-v3's pool3 features and logits, convolutional stages in place of
AlexNet's), so values are comparable between methods evaluated with the same network,
never with the dissertation's numbers (Tables 4.1 and 4.4).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import scipy.linalg
import torch

__all__ = ["frechet_distance", "inception_score", "perceptual_distance", "adjacent_view_distance"]

FeaturesFn = Callable[[torch.Tensor], Sequence[torch.Tensor]]
"""Images ``(B, 3, H, W)`` in ``[0, 1]`` → feature maps ``[(B, C_l, H_l, W_l)]``, e.g.
:meth:`semstruct.nn.view_classifier.ViewClassifier.conv_features`."""


def _features_2d(feats, name: str) -> np.ndarray:
    x = np.asarray(feats, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"{name} must have shape (N, D) with N >= 2, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite")
    return x


def frechet_distance(feats_a, feats_b, eps: float = 1e-6) -> float:
    """Fréchet distance between Gaussians fitted to two feature sets (FID, Heusel et al.; Table 4.4).

    ``‖μ_a − μ_b‖² + tr(Σ_a + Σ_b − 2 (Σ_a Σ_b)^{1/2})``, with sample means and unbiased
    covariances. The matrix square root is ``scipy.linalg.sqrtm``; as in pytorch-fid,
    when it is not finite (singular product, e.g. fewer samples than dimensions) it is
    recomputed with ``eps · I`` added to both covariances, and its real part is used
    (rounding leaves a tiny imaginary part).

    Parameters
    ----------
    feats_a : (N_a, D)
    feats_b : (N_b, D)
        E.g. :func:`~semstruct.nn.view_classifier.predict_views` ``"features"`` of
        real and generated images.
    eps : float
        Diagonal offset of the fallback.

    Returns
    -------
    float, ``≥ 0`` up to rounding
    """
    a, b = _features_2d(feats_a, "feats_a"), _features_2d(feats_b, "feats_b")
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"feats_a and feats_b must have the same feature dimension, got {a.shape[1]} and {b.shape[1]}")
    mu_a, mu_b = a.mean(0), b.mean(0)
    sigma_a, sigma_b = np.atleast_2d(np.cov(a, rowvar=False)), np.atleast_2d(np.cov(b, rowvar=False))
    covmean = scipy.linalg.sqrtm(sigma_a @ sigma_b)
    if not np.all(np.isfinite(covmean)):
        offset = eps * np.eye(len(sigma_a))
        covmean = scipy.linalg.sqrtm((sigma_a + offset) @ (sigma_b + offset))
    diff = mu_a - mu_b
    return float(diff @ diff + np.trace(sigma_a) + np.trace(sigma_b) - 2.0 * np.trace(np.real(covmean)))


def inception_score(class_probs, splits: int = 10) -> tuple[float, float]:
    """Inception Score ``exp(E_x KL(p(y|x) ‖ p(y)))`` (Salimans et al.; Table 4.4), mean and std over splits.

    The images are cut into ``splits`` consecutive, nearly equal parts (as the reference
    implementation does); in each, ``p(y)`` is the mean of its rows and the score the
    exponentiated mean KL divergence. It is 1 when every prediction is the same and
    ``K`` when the predictions are confident and spread evenly over ``K`` classes.

    Parameters
    ----------
    class_probs : (N, K)
        Rows are class distributions (non-negative, summing to 1), e.g. the
        ``"category_probs"`` of :func:`~semstruct.nn.view_classifier.predict_views`.
    splits : int
        ``1 ≤ splits ≤ N`` (10 in the reference implementation).

    Returns
    -------
    (mean, std) : tuple of float
        Over splits; std 0 for one split.
    """
    p = np.asarray(class_probs, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] == 0:
        raise ValueError(f"class_probs must have shape (N, K) with N >= 1, got {p.shape}")
    if np.any(p < 0) or not np.allclose(p.sum(1), 1.0, atol=1e-6):
        raise ValueError("class_probs rows must be non-negative and sum to 1")
    if isinstance(splits, bool) or int(splits) != splits or not 1 <= splits <= len(p):
        raise ValueError(f"splits must be an integer in [1, N={len(p)}], got {splits!r}")
    scores = []
    for part in np.array_split(p, int(splits)):
        marginal = part.mean(0, keepdims=True)
        # 0 · log 0 = 0; where p > 0 the marginal is > 0 too.
        kl = np.where(part > 0, part * (np.log(np.where(part > 0, part, 1.0)) - np.log(np.where(marginal > 0, marginal, 1.0))), 0.0)
        scores.append(np.exp(kl.sum(1).mean()))
    return float(np.mean(scores)), float(np.std(scores))


def _unit_channels(x: torch.Tensor, eps: float = 1e-10) -> torch.Tensor:
    """Feature maps ``(B, C, H, W)`` divided by their channel norm at every pixel (LPIPS' ``normalize_tensor``)."""
    return x / (x.norm(dim=1, keepdim=True) + eps)


@torch.no_grad()
def perceptual_distance(model_features_fn: FeaturesFn, images_a, images_b) -> np.ndarray:
    """LPIPS-style distance of image pairs from a network's feature maps (Zhang et al.'s "baseline" variant).

    For each layer ``l`` of ``model_features_fn``, features are unit-normalised along
    channels at every pixel, and ``d_l = mean_{h,w} ‖f̂_l(a) − f̂_l(b)‖²``; the distance is
    the mean of ``d_l`` over layers. LPIPS proper weights the channels with learned
    linear heads (calibrated on human judgements for AlexNet/VGG) and sums the layers;
    with no heads for the stand-in network every channel counts once, and the mean keeps
    the value in ``[0, 4]`` whatever the number of layers.

    Parameters
    ----------
    model_features_fn : callable
        Images ``(B, 3, H, W)`` in ``[0, 1]`` → list of ``(B, C_l, H_l, W_l)``, e.g.
        ``view_classifier.conv_features`` (the model in eval mode).
    images_a, images_b : (B, 3, H, W) float tensors or arrays in [0, 1]
        Paired images.

    Returns
    -------
    (B,) float array
        0 for identical images.
    """
    a, b = (torch.as_tensor(x, dtype=torch.float32) for x in (images_a, images_b))
    if a.ndim != 4 or a.shape[1] != 3 or a.shape != b.shape:
        raise ValueError(f"images_a and images_b must both have shape (B, 3, H, W), got {tuple(a.shape)} and {tuple(b.shape)}")
    feats_a, feats_b = model_features_fn(a), model_features_fn(b)
    if len(feats_a) == 0:
        raise ValueError("model_features_fn must return at least one feature map")
    per_layer = [(_unit_channels(fa) - _unit_channels(fb)).pow(2).sum(1).mean((1, 2)) for fa, fb in zip(feats_a, feats_b)]
    return torch.stack(per_layer).mean(0).double().cpu().numpy()


def adjacent_view_distance(images_by_azimuth, model_features_fn: FeaturesFn, *, closed: bool = True) -> float:
    """A-LPIPS (Table 4.1, §4.4.4): mean :func:`perceptual_distance` between adjacent views of a camera ring.

    Parameters
    ----------
    images_by_azimuth : (V, 3, H, W) or (S, V, 3, H, W) in [0, 1]
        Views of one scene (or of ``S`` scenes) in azimuth order, ``V ≥ 2``.
    model_features_fn : callable
        As for :func:`perceptual_distance` (LPIPS uses AlexNet, "A-LPIPS_Alex").
    closed : bool
        The views go all round, so the last view is adjacent to the first (``V`` pairs per
        scene); otherwise ``V − 1`` pairs.

    Returns
    -------
    float
        Mean over all adjacent pairs of all scenes. Low when neighbouring views look
        alike, which §4.4.4 notes a Janus object identical from every side also achieves.
    """
    given = torch.as_tensor(images_by_azimuth, dtype=torch.float32)
    x = given[None] if given.ndim == 4 else given
    if x.ndim != 5 or x.shape[2] != 3 or x.shape[1] < 2:
        raise ValueError(f"images_by_azimuth must have shape (V, 3, H, W) or (S, V, 3, H, W) with V >= 2, got {tuple(given.shape)}")
    nxt = torch.roll(x, -1, dims=1) if closed else x[:, 1:]
    cur = x if closed else x[:, :-1]
    return float(perceptual_distance(model_features_fn, cur.flatten(0, 1), nxt.flatten(0, 1)).mean())
