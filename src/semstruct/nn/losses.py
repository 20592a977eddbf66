"""Losses of §6.4 (video cut prediction): supervised contrastive and soft cross-entropy.

:func:`supcon_loss` is the supervised contrastive loss of Eq. (6.1) (Khosla et al. 2020,
the dissertation's [212]) with the conventions of the public SupContrast ``SupConLoss``
(``contrast_mode="all"``): every view of every sample is an anchor, the loss is scaled by
``temperature / base_temperature`` and *averaged* over anchors. Eq. (6.1) writes a sum
over the 2N anchors; the mean differs from it only by the constant factor 1/2N and keeps
the loss scale independent of the batch size, which is what the released code (and so the
learning rate of §6.4.3) assumes.

:func:`soft_cross_entropy` is the cross-entropy against the smoothed labels of §6.4.1
(soft values 0.5, 0.25, 0.125 on the frames next to a cut).
"""

from __future__ import annotations

import torch
from torch.nn import functional as F

# Rows must have unit length within this tolerance; see `supcon_loss`.
_UNIT_NORM_TOL = 1e-3


def supcon_loss(
    features: torch.Tensor,
    labels: torch.Tensor | None = None,
    temperature: float = 0.07,
    base_temperature: float = 0.07,
) -> torch.Tensor:
    """Supervised contrastive loss, Eq. (6.1), averaged over all anchors.

    Flatten the views into A = batch · n_views embeddings z_1 … z_A (view-major, as the
    reference does; the order does not change the value). For an anchor i let
    P(i) = {p ≠ i : y_p = y_i} be its positives (the other views of the same sample and
    every view of the other samples of its class) and

        L_i = −1/|P(i)| · Σ_{p∈P(i)} log( exp(z_i·z_p/τ) / Σ_{a≠i} exp(z_i·z_a/τ) ).

    The result is (τ / τ_base) · (1/A) · Σ_i L_i. An anchor with no positive (a class with
    a single sample and ``n_views == 1``) has L_i = 0 and still counts in the mean, as in
    the current SupContrast ``SupConLoss`` (older versions returned NaN there). Logits are
    shifted by their row maximum before ``exp`` (the reference's trick), so small
    temperatures do not overflow; unlike an older reference version no 1e-9 is added
    inside the logarithm, so the value is Eq. (6.1) exactly.

    Parameters
    ----------
    features : torch.Tensor
        ``[batch, n_views, dim]`` embeddings, each row L2-normalised by the
        caller (e.g. by :class:`semstruct.nn.r3d.ProjectionHead`).
    labels : torch.Tensor, optional
        ``[batch]`` integer class labels, or ``None`` for the unsupervised SimCLR
        case where each sample's only positives are its own other views.
    temperature : float, optional
        τ in Eq. (6.1).
    base_temperature : float, optional
        τ_base; the loss is multiplied by τ / τ_base.

    Returns
    -------
    torch.Tensor
        A scalar tensor, differentiable with respect to ``features``.

    Raises
    ------
    ValueError
        if ``features`` is not 3-D or holds fewer than two embeddings, if ``labels`` does not have ``batch``
        entries, or if a row is not unit-norm within 1e-3 (unnormalised features make
        the reference silently produce NaN or a meaningless value).
    """
    if features.dim() != 3:
        raise ValueError(f"features must be [batch, n_views, dim], got shape {tuple(features.shape)}")
    batch, n_views, _ = features.shape
    if batch * n_views < 2:
        raise ValueError("supcon_loss needs at least two embeddings (batch · n_views ≥ 2)")
    norms = features.detach().norm(dim=-1)
    worst = (norms - 1).abs().max().item()
    if worst > _UNIT_NORM_TOL:
        raise ValueError(
            f"features must be L2-normalised along the last dimension; the largest deviation "
            f"of a row norm from 1 is {worst:.3g} (tolerance {_UNIT_NORM_TOL:g})"
        )
    if labels is None:
        # SimCLR: every sample is its own class.
        labels = torch.arange(batch, device=features.device)
    else:
        labels = labels.reshape(-1)
        if labels.shape[0] != batch:
            raise ValueError(f"labels has {labels.shape[0]} entries but features has batch {batch}")

    z = features.transpose(0, 1).reshape(batch * n_views, -1)  # [A, dim], view-major
    y = labels.repeat(n_views)  # [A]
    not_self = ~torch.eye(batch * n_views, dtype=torch.bool, device=z.device)
    positive = (y[:, None] == y[None, :]) & not_self

    logits = z @ z.T / temperature
    # The row maximum (the self-similarity 1/τ for unit rows) cancels in the ratio.
    logits = logits - logits.max(dim=1, keepdim=True).values.detach()
    log_denominator = torch.logsumexp(logits.masked_fill(~not_self, float("-inf")), dim=1, keepdim=True)
    log_prob = logits - log_denominator

    n_positive = positive.sum(dim=1)
    sum_log_prob_pos = torch.where(positive, log_prob, 0.0).sum(dim=1)
    # Anchors without positives: numerator 0, denominator clamped to 1, so L_i = 0.
    mean_log_prob_pos = sum_log_prob_pos / n_positive.clamp(min=1)
    return -(temperature / base_temperature) * mean_log_prob_pos.mean()


def soft_cross_entropy(logits: torch.Tensor, target_probs: torch.Tensor) -> torch.Tensor:
    """Cross-entropy against soft targets, averaged over the batch (§6.4.1).

    Computes −(1/B) Σ_b Σ_c q_bc · log softmax(s_b)_c for logits s and target
    distributions q. For one-hot q it equals the ordinary cross-entropy. §6.4.1 uses it
    with the smoothed cut labels (positive-class probability 0.5, 0.25, 0.125 on the 3
    frames after, resp. before, a cut).

    Parameters
    ----------
    logits : torch.Tensor
        ``[B, C]`` unnormalised class scores.
    target_probs : torch.Tensor
        ``[B, C]`` target distributions (non-negative, rows summing to 1).

    Returns
    -------
    torch.Tensor
        A scalar tensor.

    Raises
    ------
    ValueError
        on mismatched shapes or rows that are not probability distributions
        (within 1e-4).
    """
    if logits.dim() != 2 or logits.shape != target_probs.shape:
        raise ValueError(
            f"logits and target_probs must both be [B, C]; got {tuple(logits.shape)} and {tuple(target_probs.shape)}"
        )
    if (target_probs < 0).any() or not torch.allclose(
        target_probs.sum(dim=1), torch.ones((), dtype=target_probs.dtype, device=target_probs.device), atol=1e-4
    ):
        raise ValueError("target_probs rows must be non-negative and sum to 1")
    return -(target_probs * F.log_softmax(logits, dim=1)).sum(dim=1).mean()
