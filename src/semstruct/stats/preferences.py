"""Preference models for the human wireframe ranking of §7.2.4.1.

Triplet rankings (see :mod:`semstruct.data.synth.raters`) are mapped to a single quality
factor per solution in two ways:

* the Bradley-Terry model, Eq. (7.10), ``P(i > j) = theta_i / (theta_i + theta_j)``,
  fitted by maximising the (optionally L2-regularised) likelihood whose gradient is
  Eq. (7.11) -- :func:`bradley_terry`, per rater in :func:`per_rater_bradley_terry`,
  and inter-rater / rater-consensus rank agreement in :func:`rater_agreement`;
* the SVD of the ratings matrix ``R`` (one row per solution, one column per rater,
  values in [-1, 1]), Eq. (7.12) ``R = U Sigma V^T``, with the variance explained per
  factor of Eq. (7.13) ``v_i = sigma_i^2 / sum_j sigma_j^2`` -- :func:`ratings_matrix`
  and :func:`svd_analysis` for a complete matrix, and for the sparse one that triplet
  rankings give (a rater sees only some solutions) :func:`ratings_observed` and
  :func:`sparse_factor_analysis`, a factorisation fitted on the observed entries only
  (the dissertation's "sparse matrix factorization approach based on the SVD"): filling the
  unseen entries with 0 would invent ratings and keep R far from rank 1 however well the
  raters agree.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.special import expit, log_expit

from semstruct.data.synth.raters import ordered_triplets
from semstruct.stats.rank_stats import spearman


def _win_counts(n_items: int, comparisons: Sequence[tuple[int, int]] | np.ndarray) -> np.ndarray:
    """(n_items, n_items) matrix W, W[i, j] = number of times i beat j, after validation."""
    if isinstance(n_items, bool) or not isinstance(n_items, (int, np.integer)) or n_items < 2:
        raise ValueError(f"n_items must be an integer >= 2, got {n_items!r}")
    pairs = np.asarray(comparisons)
    if pairs.size == 0:
        pairs = np.zeros((0, 2), dtype=np.int64)
    if pairs.ndim != 2 or pairs.shape[1] != 2:
        raise ValueError(f"comparisons must be (winner, loser) pairs of shape (K, 2), got shape {pairs.shape}")
    if not np.issubdtype(pairs.dtype, np.integer):
        raise ValueError(f"comparisons must hold integer item indices, got dtype {pairs.dtype}")
    bad = (pairs < 0) | (pairs >= n_items)
    if bad.any():
        k = int(np.argmax(bad.any(axis=1)))
        raise ValueError(
            f"comparison {k} = {tuple(int(v) for v in pairs[k])} has an item index outside [0, {n_items})"
        )
    self_pairs = pairs[:, 0] == pairs[:, 1]
    if self_pairs.any():
        k = int(np.argmax(self_pairs))
        raise ValueError(f"comparison {k} compares item {int(pairs[k, 0])} with itself")
    wins = np.zeros((n_items, n_items), dtype=np.float64)
    np.add.at(wins, (pairs[:, 0], pairs[:, 1]), 1.0)
    return wins


def _require_mle_exists(wins: np.ndarray) -> None:
    """Raise ValueError unless the unregularised BT maximum-likelihood estimate exists.

    The MLE exists (and is unique up to the centring) iff the directed "i beat j" graph
    is strongly connected (Zermelo 1929; Ford 1957). Items without comparisons and
    disconnected comparison graphs leave strengths undetermined; otherwise, if the graph
    is not strongly connected, some group of items never loses to any item outside it
    and the likelihood keeps increasing as that group's strengths go to infinity.
    """
    hint = "so the maximum-likelihood strengths diverge (the MLE does not exist); use reg > 0"
    played = wins + wins.T
    unplayed = np.flatnonzero(played.sum(axis=1) == 0)
    if len(unplayed):
        raise ValueError(
            f"item {int(unplayed[0])} appears in no comparison, so its strength is undetermined "
            "(the MLE does not exist); use reg > 0"
        )
    n_parts, _ = connected_components(csr_matrix(played), directed=False)
    if n_parts > 1:
        raise ValueError(
            f"the comparison graph has {n_parts} disconnected parts, so their relative strengths are "
            "undetermined (the MLE is not unique); use reg > 0"
        )
    n_comp, labels = connected_components(csr_matrix(wins), directed=True, connection="strong")
    if n_comp == 1:
        return
    beaten_from_outside = np.zeros(n_comp, dtype=bool)
    winners, losers = np.nonzero(wins)
    cross = labels[winners] != labels[losers]
    beaten_from_outside[labels[losers[cross]]] = True
    # Prefer reporting a single unbeaten item: the most common and most actionable case.
    groups = [np.flatnonzero(labels == c) for c in np.flatnonzero(~beaten_from_outside)]
    group = min(groups, key=len)
    if len(group) > 1:
        raise ValueError(f"items {group.tolist()} never lose to any item outside this group, {hint}")
    item = int(group[0])
    raise ValueError(f"item {item} never loses (it wins all {int(played[item].sum())} of its comparisons), {hint}")


def bradley_terry(
    n_items: int,
    comparisons: Sequence[tuple[int, int]] | np.ndarray,
    reg: float = 0.0,
    *,
    max_iter: int = 10000,
    tol: float = 1e-10,
) -> np.ndarray:
    """Bradley-Terry log-strengths from pairwise outcomes, Eqs. (7.10)-(7.11).

    With ``s_i = log theta_i`` the fitted objective is the penalised log-likelihood

        L(s) = sum_{i,j} w_ij log sigmoid(s_i - s_j) - reg * sum_i s_i^2,

    where ``w_ij`` counts wins of i over j. Its gradient is
    ``dL/ds_i = sum_j [w_ij - (w_ij + w_ji) theta_i / (theta_i + theta_j)] - 2 reg s_i``,
    which is how Eq. (7.11) is read here (see the comment in the body).

    The dissertation runs stochastic gradient ascent on random subsets of solutions.
    Since ``L`` is concave (strictly so for ``reg > 0``, and on the centred subspace
    when the MLE exists), every convergent ascent method reaches the same unique
    optimum; this function uses damped Newton steps with a backtracking (Armijo) line
    search, which converge deterministically and to high accuracy in a few dozen
    iterations, so results are reproducible to the last digits and do not depend on a
    learning rate or a sampling seed.

    Parameters
    ----------
    n_items : int
        number of items, >= 2; items are indexed 0 .. n_items - 1.
    comparisons : Sequence[tuple[int, int]] or np.ndarray
        (K, 2) integer ``(winner, loser)`` pairs; order does not matter.
    reg : float, optional
        L2 penalty ``lambda >= 0`` on the log-strengths. With ``reg = 0`` this is
        the maximum-likelihood estimate (equal to ``choix.ilsr_pairwise(n_items,
        comparisons, alpha=0)``). With ``reg > 0`` the optimum always exists, and
        items without comparisons get ``s_i = 0``.
    max_iter : int, optional
        maximum number of Newton iterations.
    tol : float, optional
        convergence threshold on the largest coordinate of the Newton step.

    Returns
    -------
    np.ndarray
        (n_items,) float64 log-strengths, centred to mean 0 (with ``reg > 0`` the
        penalised optimum is centred by itself: its gradient sums to ``-2 reg sum_i s_i``).

    Raises
    ------
    ValueError
        for ``n_items < 2``, ``reg < 0``, malformed comparisons, an index
        outside ``[0, n_items)``, a self-comparison, or, with ``reg = 0``, data for
        which the MLE does not exist (the message names the item that never loses,
        the group that never loses to outsiders, an item without comparisons, or a
        disconnected comparison graph, and suggests ``reg > 0``).
    RuntimeError
        if the iteration does not converge within ``max_iter`` steps.
    """
    if not (np.isfinite(reg) and reg >= 0):
        raise ValueError(f"reg must be finite and >= 0, got {reg}")
    wins = _win_counts(n_items, comparisons)
    if reg == 0:
        _require_mle_exists(wins)
    played = wins + wins.T
    winners, losers = np.nonzero(wins)
    counts = wins[winners, losers]
    total_wins = wins.sum(axis=1)
    eps = np.finfo(np.float64).eps

    def objective(s: np.ndarray) -> float:
        return float(counts @ log_expit(s[winners] - s[losers]) - reg * s @ s)

    s = np.zeros(n_items)
    f = objective(s)
    for _ in range(max_iter):
        p = expit(s[:, None] - s[None, :])
        # Eq. (7.11) differentiates w.r.t. theta_i, but its data term is exactly
        # dlogL/dlog(theta_i); its "-2 lambda theta_i" term is read as the gradient of an
        # L2 penalty lambda * sum_i s_i^2 on the log-strengths s = log(theta), the usual
        # regularised BT, which is also what keeps unbeaten items finite.
        grad = total_wins - (played * p).sum(axis=1) - 2.0 * reg * s
        curvature = played * p * p.T
        neg_hessian = np.diag(curvature.sum(axis=1)) - curvature + 2.0 * reg * np.eye(n_items)
        if reg == 0:
            # The likelihood is invariant to a common shift of s, so -H is singular along
            # the all-ones vector. Adding 11^T/n makes it positive definite without
            # changing the step, since the gradient is orthogonal to that direction.
            neg_hessian += 1.0 / n_items
        step = scipy.linalg.solve(neg_hessian, grad, assume_a="pos")
        if np.max(np.abs(step)) <= tol:
            s = s + step
            # Removes rounding drift only: the optimum is centred (see Returns).
            return s - s.mean()
        decrement = float(grad @ step)
        t = 1.0
        while True:
            candidate = s + t * step
            f_candidate = objective(candidate)
            if f_candidate >= f + 1e-4 * t * decrement:
                break
            # Below the rounding level of L the Armijo test is meaningless; the full
            # Newton step is then inside its quadratic-convergence region.
            if decrement <= 64 * eps * max(1.0, abs(f)):
                candidate, f_candidate = s + step, objective(s + step)
                break
            t *= 0.5
        s, f = candidate, f_candidate
    raise RuntimeError(f"bradley_terry did not converge within max_iter={max_iter} Newton iterations")


def triplets_to_pairs(rankings: Sequence[Sequence] | np.ndarray) -> np.ndarray:
    """Pairwise outcomes implied by triplets ranked best to worst.

    A triplet ``(a, b, c)`` with ``a`` best and ``c`` worst gives the ``(winner, loser)``
    pairs ``(a, b), (a, c), (b, c)``.

    Parameters
    ----------
    rankings : Sequence[Sequence] or np.ndarray
        (T, 3) items (indices or ids), each row ordered best to worst.

    Returns
    -------
    np.ndarray
        (3T, 2) array of the same dtype, the three pairs of triplet t in rows
        ``3t .. 3t + 2`` in the order above.
    """
    triplets = np.asarray(rankings)
    if triplets.size == 0:
        return np.zeros((0, 2), dtype=triplets.dtype)
    if triplets.ndim != 2 or triplets.shape[1] != 3:
        raise ValueError(f"rankings must have shape (T, 3), got {triplets.shape}")
    return triplets[:, [0, 1, 0, 2, 1, 2]].reshape(-1, 2)


def _indexed_pairs(triplets_df: pd.DataFrame, items: Sequence[str]) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Pairs of item positions in ``items`` from a ranking table.

    Returns ``(pairs, rater_index, raters)``: (3T, 2) int64 ``(winner, loser)`` indices
    into ``items``, (3T,) int64 column of each pair's rater in ``raters``, and the
    sorted unique rater ids.
    """
    position = {item: k for k, item in enumerate(items)}
    if len(position) != len(items):
        raise ValueError("items contains duplicated ids")
    ordered = ordered_triplets(triplets_df)
    unknown = sorted({i for i in ordered.ravel() if i not in position})
    if unknown:
        raise ValueError(f"rankings mention item(s) not in items: {unknown[:5]}")
    index = np.array([[position[i] for i in row] for row in ordered], dtype=np.int64).reshape(-1, 3)
    raters, rater_of_triplet = np.unique(triplets_df["rater"].to_numpy(dtype=object), return_inverse=True)
    return triplets_to_pairs(index), np.repeat(rater_of_triplet, 3), list(raters)


def ratings_matrix(triplets_df: pd.DataFrame, items: Sequence[str]) -> np.ndarray:
    """The ratings matrix R of Eq. (7.12): one row per solution, one column per rater.

    ``R[i, r] = (wins - losses) / comparisons`` of item i among the pairs implied by
    rater r's triplets (best of a triplet scores +1, middle 0, worst -1, averaged over
    the rater's triplets containing i), so ``R`` lies in [-1, 1]. The matrix is sparse:
    an item the rater never saw gets 0 here, which is indistinguishable from an item with
    as many wins as losses; :func:`ratings_observed` says which entries were rated, and
    :func:`sparse_factor_analysis` factors R on those entries only.

    Parameters
    ----------
    triplets_df : pd.DataFrame
        (T, 5) triplet ranking table (see :mod:`semstruct.data.synth.raters`).
    items : Sequence[str]
        (n_items,) unique item ids; they define the row order and must cover every
        item in the table.

    Returns
    -------
    np.ndarray
        (n_items, n_raters) float64; columns follow the sorted unique rater ids.
    """
    pairs, rater, raters = _indexed_pairs(triplets_df, items)
    shape = (len(items), len(raters))
    net = np.zeros(shape)
    seen = np.zeros(shape)
    np.add.at(net, (pairs[:, 0], rater), 1.0)
    np.add.at(net, (pairs[:, 1], rater), -1.0)
    np.add.at(seen, (pairs[:, 0], rater), 1.0)
    np.add.at(seen, (pairs[:, 1], rater), 1.0)
    return np.divide(net, seen, out=np.zeros(shape), where=seen > 0)


def ratings_observed(triplets_df: pd.DataFrame, items: Sequence[str]) -> np.ndarray:
    """Which entries of :func:`ratings_matrix` a rater actually rated.

    Returns
    -------
    np.ndarray
        (n_items, n_raters) bool, True where rater r ranked item i in at least one triplet;
        rows and columns as in :func:`ratings_matrix`.
    """
    pairs, rater, raters = _indexed_pairs(triplets_df, items)
    seen = np.zeros((len(items), len(raters)), dtype=bool)
    seen[pairs[:, 0], rater] = True
    seen[pairs[:, 1], rater] = True
    return seen


@dataclass(frozen=True)
class SVDAnalysis:
    """SVD of a ratings matrix, Eqs. (7.12)-(7.13).

    Attributes
    ----------
    singular_values : np.ndarray
        (k,) descending, ``k = min(n_items, n_raters)``; values below
        the numerical-rank tolerance ``sigma_1 * max(n, m) * eps`` are set to 0.
    variance_explained : np.ndarray
        (k,) ``v_i = sigma_i^2 / sum_j sigma_j^2`` (Eq. 7.13), sums to 1.
    ratio_12 : float
        ``sigma_1^2 / sigma_2^2``; ``inf`` if ``sigma_2 = 0`` or ``k = 1``.
    scores : np.ndarray
        (n_items,) first left singular vector (unit norm), signed so that it
        correlates positively with the row means of R; higher is better.
    method : str
        ``"svd"`` (complete matrix, :func:`svd_analysis`) or ``"observed-entries ALS"``
        (:func:`sparse_factor_analysis`).
    rows_used : int
        rows of R the factors were fitted on (all of them for ``"svd"``).
    """

    singular_values: np.ndarray
    variance_explained: np.ndarray
    ratio_12: float
    scores: np.ndarray
    method: str = "svd"
    rows_used: int = -1


def svd_analysis(R: np.ndarray) -> SVDAnalysis:
    """Factor a ratings matrix by SVD and read the dominant quality factor off it.

    Parameters
    ----------
    R : np.ndarray
        (n_items, n_raters) finite ratings, e.g. from :func:`ratings_matrix`.

    Returns
    -------
    SVDAnalysis
        The :class:`SVDAnalysis`. The SVD sign is arbitrary, so ``scores`` is flipped to
        have non-negative covariance with the row means of R; if that covariance is 0
        (e.g. constant row means), the entry of largest magnitude is made positive.

    Raises
    ------
    ValueError
        if R is not a non-empty finite 2-D array or is all zeros.
    """
    R = np.asarray(R, dtype=np.float64)
    if R.ndim != 2 or R.size == 0:
        raise ValueError(f"R must be a non-empty 2-D array, got shape {R.shape}")
    if not np.all(np.isfinite(R)):
        raise ValueError("R must be finite")
    U, sigma, _ = np.linalg.svd(R, full_matrices=False)
    if sigma[0] == 0:
        raise ValueError("R is all zeros; there is no factor to explain")
    sigma = np.where(sigma > sigma[0] * max(R.shape) * np.finfo(np.float64).eps, sigma, 0.0)
    energy = sigma**2
    ratio = float(energy[0] / energy[1]) if len(sigma) > 1 and sigma[1] > 0 else float("inf")
    u = U[:, 0]
    row_means = R.mean(axis=1)
    covariance = float(u @ (row_means - row_means.mean()))
    if covariance < 0 or (covariance == 0 and u[np.argmax(np.abs(u))] < 0):
        u = -u
    return SVDAnalysis(
        singular_values=sigma,
        variance_explained=energy / energy.sum(),
        ratio_12=ratio,
        scores=u,
        rows_used=R.shape[0],
    )


def _rank1_observed(R: np.ndarray, W: np.ndarray, max_iter: int = 1000, tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rank-1 fit ``u v^T`` of R on the entries where ``W`` is 1, by alternating least squares.

    Started from the first singular pair of the zero-filled matrix (for a complete matrix that
    is already the optimum, by Eckart--Young); each half-step is the exact least-squares
    solve for one factor given the other, so the observed residual never increases.
    """
    RW = R * W
    _, _, Vt = np.linalg.svd(RW, full_matrices=False)
    v = Vt[0].copy()
    previous = np.inf
    for _ in range(max_iter):
        u = np.divide(RW @ v, W @ (v * v), out=np.zeros(R.shape[0]), where=(W @ (v * v)) > 0)
        v = np.divide(RW.T @ u, W.T @ (u * u), out=np.zeros(R.shape[1]), where=(W.T @ (u * u)) > 0)
        residual = float(np.sum(W * (R - np.outer(u, v)) ** 2))
        if np.isfinite(previous) and previous - residual <= tol * max(previous, 1e-300):
            break
        previous = residual
    return u, v


def first_factor_share(R: np.ndarray, observed: np.ndarray, min_raters: int = 2, rater_ids: np.ndarray | None = None) -> float:
    """Share of the observed ratings' energy explained by one factor: ``v_1`` of :func:`sparse_factor_analysis`, alone.

    ``rater_ids`` (one per column) names the rater behind each column when columns repeat
    (a bootstrap resample of raters): a row counts the distinct raters that saw it.
    """
    R, W, _ = _observed_rows(R, observed, min_raters, rater_ids)
    u, v = _rank1_observed(R, W)
    total = float(np.sum(W * R * R))
    return 1.0 - float(np.sum(W * (R - np.outer(u, v)) ** 2)) / total


def _observed_rows(R, observed, min_raters, rater_ids=None):
    R = np.asarray(R, dtype=np.float64)
    W = np.asarray(observed, dtype=bool)
    if R.ndim != 2 or R.size == 0 or W.shape != R.shape:
        raise ValueError(f"R and observed must be non-empty 2-D arrays of one shape, got {R.shape} and {W.shape}")
    if not np.all(np.isfinite(R[W])):
        raise ValueError("R must be finite where observed")
    if rater_ids is None:
        distinct = W.sum(axis=1)
    else:
        ids = np.unique(np.asarray(rater_ids), return_inverse=True)[1]
        per_id = np.zeros((R.shape[0], ids.max() + 1), dtype=bool)
        for column, k in enumerate(ids):
            per_id[:, k] |= W[:, column]
        distinct = per_id.sum(axis=1)
    rows = distinct >= min_raters
    if not rows.any():
        raise ValueError(f"no row of R is observed by at least {min_raters} raters; there is no shared factor to fit")
    Wf = W[rows].astype(np.float64)
    Rf = np.where(W[rows], R[rows], 0.0)
    if not np.any(Wf * Rf):
        raise ValueError("R is all zeros where observed; there is no factor to explain")
    return Rf, Wf, rows


def sparse_factor_analysis(R: np.ndarray, observed: np.ndarray, min_raters: int = 2) -> SVDAnalysis:
    r"""Eqs. (7.12)--(7.13) on a ratings matrix with unobserved entries, fitted on the observed entries only.

    Factor ``j`` is the least-squares rank-1 fit :math:`u_j v_j^T` (alternating least
    squares, :func:`_rank1_observed`) of what factors ``1 .. j-1`` left of R on the observed
    entries :math:`\Omega`; its energy is the drop of the observed residual
    :math:`e_j = \lVert P_\Omega(E_{j-1})
Vert^2 - \lVert P_\Omega(E_j)
Vert^2` and its share
    :math:`v_j = e_j / \lVert P_\Omega(R)
Vert^2`, the analogue of Eq. (7.13). For a complete
    matrix this is the SVD exactly (:math:`e_j = \sigma_j^2`); for a rank-1 matrix with holes
    :math:`v_1 = 1` whatever the holes (as long as the observed pattern connects the rows), where
    the SVD of the zero-filled matrix gives less. The shares sum to the part of the observed
    energy that ``n_raters`` rank-1 terms explain (1 for a complete matrix).

    Rows observed by fewer than ``min_raters`` raters are left out of the fit: any factor fits
    a row with one entry exactly, so such rows would count as agreement they cannot show.
    Their score is the least-squares projection of their entries on the fitted rater factor
    (0 for a row nobody rated).

    Parameters
    ----------
    R : np.ndarray
        (n_items, n_raters) ratings (:func:`ratings_matrix`); values where ``observed`` is
        False are ignored.
    observed : np.ndarray
        (n_items, n_raters) bool, the entries actually rated (:func:`ratings_observed`).
    min_raters : int, optional
        Raters a row needs to enter the fit.

    Returns
    -------
    SVDAnalysis
        ``singular_values`` :math:`\sqrt{e_j}`, ``variance_explained`` :math:`v_j`,
        ``ratio_12`` :math:`e_1 / e_2`, ``scores`` the first item factor (unit norm, signed to
        correlate positively with the observed row means), ``method`` ``"observed-entries ALS"``
        and ``rows_used``.

    Raises
    ------
    ValueError
        mismatched shapes, non-finite observed ratings, no row with ``min_raters`` raters, or
        all observed ratings 0.
    """
    R = np.asarray(R, dtype=np.float64)
    Rf, Wf, rows = _observed_rows(R, observed, min_raters)
    total = float(np.sum(Wf * Rf * Rf))
    residual, energies, first = Rf.copy(), [], None
    for _ in range(min(Rf.shape)):
        before = float(np.sum(Wf * residual * residual))
        if before <= total * 1e-15:
            energies.append(0.0)
            continue
        u, v = _rank1_observed(residual, Wf)
        if first is None:
            first = (u, v)
        residual = residual - np.outer(u, v)
        energies.append(max(before - float(np.sum(Wf * residual * residual)), 0.0))
    energy = np.array(energies)
    u, v = first
    W = np.asarray(observed, dtype=bool)
    Rz = np.where(W, R, 0.0)
    denominator = W.astype(np.float64) @ (v * v)
    scores = np.divide(Rz @ v, denominator, out=np.zeros(R.shape[0]), where=denominator > 0)
    scores[rows] = u
    norm = np.linalg.norm(scores)
    scores = scores / norm if norm > 0 else scores
    counts = W.sum(axis=1)
    means = np.divide(Rz.sum(axis=1), counts, out=np.zeros(R.shape[0]), where=counts > 0)
    covariance = float(scores @ (means - means.mean()))
    if covariance < 0 or (covariance == 0 and scores[np.argmax(np.abs(scores))] < 0):
        scores = -scores
    ratio = float(energy[0] / energy[1]) if len(energy) > 1 and energy[1] > 0 else float("inf")
    return SVDAnalysis(
        singular_values=np.sqrt(energy),
        variance_explained=energy / total,
        ratio_12=ratio,
        scores=scores,
        method="observed-entries ALS",
        rows_used=int(rows.sum()),
    )


def per_rater_bradley_terry(triplets_df: pd.DataFrame, items: Sequence[str], reg: float) -> np.ndarray:
    """Separate Bradley-Terry fits per rater (§7.2.4.1, inter-rater agreement).

    A single rater sees few triplets, so some items are unbeaten (or unseen) and the
    unregularised MLE does not exist; ``reg > 0`` is therefore required. Items a rater
    never saw get log-strength 0 from the penalty and carry no information.

    Parameters
    ----------
    triplets_df : pd.DataFrame
        (T, 5) triplet ranking table.
    items : Sequence[str]
        (n_items,) unique item ids covering every item in the table.
    reg : float
        L2 penalty of :func:`bradley_terry`, > 0.

    Returns
    -------
    np.ndarray
        (n_raters, n_items) float64 log-strengths; rows follow the sorted unique rater
        ids, columns follow ``items``.

    Raises
    ------
    ValueError
        if ``reg <= 0`` or the table or items are invalid.
    """
    if not (np.isfinite(reg) and reg > 0):
        raise ValueError(f"per-rater Bradley-Terry fits need reg > 0 (single raters leave items unbeaten), got {reg}")
    pairs, rater, raters = _indexed_pairs(triplets_df, items)
    return np.stack([bradley_terry(len(items), pairs[rater == r], reg) for r in range(len(raters))])


@dataclass(frozen=True)
class RaterAgreement:
    """Rank agreement between raters and with the consensus (§7.2.4.1).

    Attributes
    ----------
    raters : tuple[str, ...]
        (m,) sorted unique rater ids, the order of all rater axes.
    pairwise : np.ndarray
        (m, m) symmetric Spearman correlations between the per-rater
        Bradley-Terry scores over the items both raters saw; 1 on the diagonal
        where defined, NaN where undefined (fewer than 2 common items or tied scores).
    with_consensus : np.ndarray
        (m,) Spearman correlation of each rater's scores with the
        consensus over the items that rater saw (NaN where undefined).
    consensus : np.ndarray
        (n_items,) Bradley-Terry log-strengths fitted to all raters' pairs.
    """

    raters: tuple[str, ...]
    pairwise: np.ndarray
    with_consensus: np.ndarray
    consensus: np.ndarray


def rater_agreement(triplets_df: pd.DataFrame, items: Sequence[str], reg: float) -> RaterAgreement:
    """Pairwise and rater-consensus Spearman agreement of per-rater Bradley-Terry fits.

    Parameters
    ----------
    triplets_df : pd.DataFrame
        (T, 5) triplet ranking table.
    items : Sequence[str]
        (n_items,) unique item ids covering every item in the table.
    reg : float
        L2 penalty, > 0, used both for the per-rater fits and for the consensus
        (Bradley-Terry on the pooled pairs of all raters).

    Returns
    -------
    RaterAgreement
        The :class:`RaterAgreement`.
    """
    per_rater = per_rater_bradley_terry(triplets_df, items, reg)
    pairs, rater, raters = _indexed_pairs(triplets_df, items)
    consensus = bradley_terry(len(items), pairs, reg)
    seen = np.zeros((len(raters), len(items)), dtype=bool)
    seen[rater, pairs[:, 0]] = True
    seen[rater, pairs[:, 1]] = True
    m = len(raters)
    pairwise = np.full((m, m), np.nan)
    for r in range(m):
        for q in range(r, m):
            common = seen[r] & seen[q]
            pairwise[r, q] = pairwise[q, r] = spearman(per_rater[r, common], per_rater[q, common])
    with_consensus = np.array([spearman(per_rater[r, seen[r]], consensus[seen[r]]) for r in range(m)])
    return RaterAgreement(
        raters=tuple(raters),
        pairwise=pairwise,
        with_consensus=with_consensus,
        consensus=consensus,
    )


