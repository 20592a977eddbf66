"""Tests for semstruct.nn.losses: Eq. (6.1) against a loop implementation, invariances."""

import math

import pytest
import torch
from torch.nn import functional as F

from semstruct.nn.losses import soft_cross_entropy, supcon_loss


def loop_supcon(features, labels, temperature, base_temperature):
    """Eq. (6.1) written term by term over (sample, view) anchors, in Python floats.

    L_i = −1/|P(i)| Σ_{p∈P(i)} log(exp(z_i·z_p/τ) / Σ_{a≠i} exp(z_i·z_a/τ)), L_i = 0 when
    P(i) is empty, scaled by τ/τ_base and averaged over all anchors. The log of the
    denominator is taken as m + log Σ exp(s − m) with m the largest *non-self* logit, a
    different shift from the implementation's, so that tiny τ stays finite here too.
    """
    z = features.double().tolist()
    batch, n_views = len(z), len(z[0])
    if labels is None:
        labels = list(range(batch))
    else:
        labels = [int(v) for v in labels]
    anchors = [(b, v) for b in range(batch) for v in range(n_views)]

    def logit(i, a):
        return sum(x * y for x, y in zip(z[i[0]][i[1]], z[a[0]][a[1]])) / temperature

    total = 0.0
    for i in anchors:
        others = [a for a in anchors if a != i]
        scores = [logit(i, a) for a in others]
        m = max(scores)
        log_denominator = m + math.log(sum(math.exp(s - m) for s in scores))
        positives = [s for a, s in zip(others, scores) if labels[a[0]] == labels[i[0]]]
        if positives:
            total += -sum(s - log_denominator for s in positives) / len(positives)
    return temperature / base_temperature * total / len(anchors)


def random_features(batch, n_views, dim, seed, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    return F.normalize(torch.randn(batch, n_views, dim, generator=g, dtype=dtype), dim=-1)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n_views", [1, 2])
@pytest.mark.parametrize("with_labels", [False, True])
def test_agrees_with_loop_implementation(seed, n_views, with_labels):
    features = random_features(9, n_views, 16, seed)
    # Class 3 has a single sample: with n_views == 1 that anchor has no positive.
    labels = torch.tensor([0, 1, 0, 2, 1, 0, 3, 2, 1]) if with_labels else None
    for temperature, base in [(0.07, 0.07), (0.1, 0.07), (0.5, 1.0)]:
        got = supcon_loss(features, labels, temperature, base).item()
        expected = loop_supcon(features, labels, temperature, base)
        assert got == pytest.approx(expected, abs=1e-6, rel=0)


def test_float32_agrees_with_loop_implementation():
    features = random_features(12, 2, 32, seed=5, dtype=torch.float32)
    labels = torch.tensor([0, 1, 2] * 4)
    got = supcon_loss(features, labels)
    assert got.dtype == torch.float32
    assert got.item() == pytest.approx(loop_supcon(features, labels, 0.07, 0.07), abs=1e-5)


def test_single_sample_classes_without_views_contribute_zero():
    # Every anchor lacks a positive: the loss is exactly 0, not NaN.
    features = random_features(5, 1, 8, seed=3)
    assert supcon_loss(features, torch.arange(5)).item() == 0.0
    # SimCLR with one view has no positives either.
    assert supcon_loss(features).item() == 0.0


def test_known_value_two_identical_samples_and_orthogonal_others():
    tau = 0.5
    e = torch.eye(4, dtype=torch.float64)
    features = torch.stack([e[0], e[0], e[1], e[2]])[:, None, :]
    labels = torch.tensor([0, 0, 1, 2])
    # Anchors 0, 1: one positive at similarity 1, two negatives at 0; anchors 2, 3: none.
    per_anchor = math.log(1 + 2 * math.exp(-1 / tau))
    expected = 2 * per_anchor / 4
    assert supcon_loss(features, labels, tau, tau).item() == pytest.approx(expected, abs=1e-12)
    # Scaling by τ / τ_base.
    assert supcon_loss(features, labels, tau, 0.25).item() == pytest.approx(2 * expected, abs=1e-12)


def test_known_value_simclr_aligned_views():
    tau, batch = 0.2, 4
    e = torch.eye(batch, dtype=torch.float64)
    features = torch.stack([e, e], dim=1)  # both views identical, samples orthogonal
    expected = math.log(1 + 2 * (batch - 1) * math.exp(-1 / tau))
    assert supcon_loss(features, None, tau, tau).item() == pytest.approx(expected, abs=1e-12)


def test_invariances():
    features = random_features(10, 2, 12, seed=7)
    labels = torch.tensor([0, 1, 2, 0, 1, 2, 0, 1, 4, 4])
    base = supcon_loss(features, labels)

    perm = torch.randperm(10, generator=torch.Generator().manual_seed(0))
    assert supcon_loss(features[perm], labels[perm]).item() == pytest.approx(base.item(), abs=1e-12)

    relabel = torch.tensor([7, -3, 11, 0, 5])  # a bijection of the class ids
    assert supcon_loss(features, relabel[labels]).item() == pytest.approx(base.item(), abs=1e-12)

    swapped_views = features.flip(1)
    assert supcon_loss(swapped_views, labels).item() == pytest.approx(base.item(), abs=1e-12)

    # labels=None is the special case "each sample its own class".
    assert supcon_loss(features).item() == pytest.approx(supcon_loss(features, torch.arange(10)).item(), abs=1e-12)


@pytest.mark.parametrize("temperature", [1e-2, 1e-3])
def test_numerically_stable_at_small_temperature(temperature):
    # Near-duplicate negatives and tiny τ: logits up to 1000, exp would overflow without the shift.
    g = torch.Generator().manual_seed(11)
    anchor = F.normalize(torch.randn(16, generator=g, dtype=torch.float64), dim=0)
    features = F.normalize(anchor + 0.05 * torch.randn(8, 2, 16, generator=g, dtype=torch.float64), dim=-1)
    labels = torch.tensor([0, 1, 0, 1, 0, 1, 2, 2])
    features.requires_grad_(True)
    loss = supcon_loss(features, labels, temperature, 0.07)
    assert torch.isfinite(loss)
    loss.backward()
    assert torch.isfinite(features.grad).all()
    expected = loop_supcon(features.detach(), labels, temperature, 0.07)
    assert loss.item() == pytest.approx(expected, rel=1e-9, abs=1e-6)


def test_gradient_matches_finite_differences():
    features = random_features(5, 2, 4, seed=2).requires_grad_(True)
    labels = torch.tensor([0, 1, 0, 1, 2])
    assert torch.autograd.gradcheck(lambda f: supcon_loss(f, labels, 0.3), (features,), atol=1e-6)


def test_rejects_bad_inputs():
    features = random_features(4, 2, 8, seed=0)
    with pytest.raises(ValueError, match="L2-normalised"):
        supcon_loss(2 * features)
    with pytest.raises(ValueError, match="L2-normalised"):
        supcon_loss(features * (1 + 2e-3))
    supcon_loss(features * (1 + 5e-4))  # within tolerance
    with pytest.raises(ValueError, match=r"\[batch, n_views, dim\]"):
        supcon_loss(features[:, 0])
    with pytest.raises(ValueError, match="labels"):
        supcon_loss(features, torch.tensor([0, 1, 0]))
    with pytest.raises(ValueError, match="two embeddings"):
        supcon_loss(features[:1, :1])


def test_soft_cross_entropy_equals_cross_entropy_for_one_hot():
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(6, 3, generator=g, dtype=torch.float64)
    targets = torch.tensor([0, 2, 1, 1, 0, 2])
    one_hot = F.one_hot(targets, 3).double()
    assert soft_cross_entropy(logits, one_hot).item() == pytest.approx(F.cross_entropy(logits, targets).item(), abs=1e-12)


def test_soft_cross_entropy_with_smoothed_cut_labels():
    # §6.4.1: positive-class probability 0.5, 0.25, 0.125 on the frames next to a cut.
    logits = torch.tensor([[0.3, -0.2], [1.0, 2.0], [0.0, 0.0]], dtype=torch.float64)
    p = torch.tensor([0.5, 0.25, 0.125], dtype=torch.float64)
    soft = torch.stack([1 - p, p], dim=1)
    log_q = torch.log_softmax(logits, dim=1)
    by_hand = -sum(soft[b, c] * log_q[b, c] for b in range(3) for c in range(2)) / 3
    got = soft_cross_entropy(logits, soft)
    assert got.item() == pytest.approx(by_hand.item(), abs=1e-12)
    assert got.item() == pytest.approx(F.cross_entropy(logits, soft).item(), abs=1e-12)


def test_soft_cross_entropy_rejects_non_distributions():
    logits = torch.zeros(2, 2)
    with pytest.raises(ValueError, match="sum to 1"):
        soft_cross_entropy(logits, torch.tensor([[0.5, 0.6], [1.0, 0.0]]))
    with pytest.raises(ValueError, match="sum to 1"):
        soft_cross_entropy(logits, torch.tensor([[1.5, -0.5], [1.0, 0.0]]))
    with pytest.raises(ValueError, match=r"\[B, C\]"):
        soft_cross_entropy(logits, torch.ones(2, 3) / 3)
