"""Tests for the §7.2.4 preference models (Bradley-Terry, ratings matrix SVD, agreement)."""

from __future__ import annotations

import choix
import numpy as np
import pandas as pd
import pytest
from scipy.optimize import minimize
from scipy.stats import spearmanr

from semstruct.stats.preferences import (
    SVDAnalysis,
    bradley_terry,
    first_factor_share,
    per_rater_bradley_terry,
    rater_agreement,
    ratings_matrix,
    ratings_observed,
    sparse_factor_analysis,
    svd_analysis,
    triplets_to_pairs,
)
from semstruct.stats.rank_stats import spearman


def simulate_comparisons(strengths: np.ndarray, n_comparisons: int, seed: int) -> np.ndarray:
    """(K, 2) (winner, loser) pairs of random distinct items drawn from the BT model."""
    rng = np.random.default_rng(seed)
    n = len(strengths)
    i = rng.integers(0, n, n_comparisons)
    j = (i + rng.integers(1, n, n_comparisons)) % n
    i_wins = rng.random(n_comparisons) < 1.0 / (1.0 + np.exp(strengths[j] - strengths[i]))
    return np.where(i_wins[:, None], np.column_stack([i, j]), np.column_stack([j, i]))


def penalized_nll(s: np.ndarray, pairs: np.ndarray, reg: float) -> tuple[float, np.ndarray]:
    """Negative penalised BT log-likelihood and its gradient, written pair by pair."""
    diff = s[pairs[:, 1]] - s[pairs[:, 0]]
    value = np.logaddexp(0.0, diff).sum() + reg * s @ s
    weight = 1.0 / (1.0 + np.exp(-diff))
    grad = 2.0 * reg * s
    np.add.at(grad, pairs[:, 0], -weight)
    np.add.at(grad, pairs[:, 1], weight)
    return value, grad


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_bt_matches_choix_mle(seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(5, 15))
    pairs = simulate_comparisons(rng.normal(0.0, 1.0, n), 60 * n, seed)
    for item in range(n):  # the MLE exists only if every item wins and loses
        assert (pairs[:, 0] == item).any() and (pairs[:, 1] == item).any()
    expected = choix.ilsr_pairwise(n, [tuple(p) for p in pairs.tolist()], alpha=0.0, max_iter=10000, tol=1e-12)
    got = bradley_terry(n, pairs)
    assert got.shape == (n,)
    assert abs(got.mean()) < 1e-12
    np.testing.assert_allclose(got, expected, atol=1e-6)


@pytest.mark.parametrize("reg", [0.01, 0.3, 2.0])
def test_bt_regularized_matches_scipy_minimize(reg):
    rng = np.random.default_rng(7)
    n = 8
    pairs = simulate_comparisons(rng.normal(0.0, 1.5, n), 120, seed=11)
    pairs = pairs[pairs[:, 1] != 0]  # item 0 never loses: only the penalised optimum exists
    result = minimize(penalized_nll, np.zeros(n), args=(pairs, reg), jac=True, method="BFGS", options={"gtol": 1e-10})
    # BFGS may stop with "precision loss" at gtol=1e-10; what matters is a tiny gradient.
    assert np.max(np.abs(result.jac)) < 1e-8
    got = bradley_terry(n, pairs, reg=reg)
    np.testing.assert_allclose(got, result.x, atol=1e-6)
    assert abs(got.mean()) < 1e-12
    assert got[0] == got.max()


def test_bt_regularized_unseen_item_is_zero():
    got = bradley_terry(4, [(0, 1), (1, 2), (0, 2)], reg=0.1)
    assert got[3] == pytest.approx(0.0, abs=1e-12)
    assert got[0] > got[1] > got[2]


def test_bt_recovers_order_of_known_strengths():
    strengths = np.linspace(-2.0, 2.0, 20)
    pairs = simulate_comparisons(strengths, 6000, seed=5)
    assert spearmanr(bradley_terry(20, pairs), strengths).statistic > 0.95


def test_bt_invariant_to_comparison_order():
    rng = np.random.default_rng(3)
    pairs = simulate_comparisons(rng.normal(size=9), 400, seed=3)
    shuffled = pairs[rng.permutation(len(pairs))]
    np.testing.assert_allclose(bradley_terry(9, shuffled), bradley_terry(9, pairs), atol=1e-12)
    np.testing.assert_allclose(bradley_terry(9, shuffled, reg=0.2), bradley_terry(9, pairs, reg=0.2), atol=1e-12)


def test_bt_hand_example_closed_form():
    # 0 beats 1 twice, 1 beats 0 once: theta_0 / theta_1 = 2 at the MLE.
    got = bradley_terry(2, [(0, 1), (0, 1), (1, 0)])
    np.testing.assert_allclose(got, [np.log(2) / 2, -np.log(2) / 2], atol=1e-12)


@pytest.mark.parametrize(
    ("n_items", "comparisons", "reg", "match"),
    [
        (3, [(0, 3)], 0.1, r"comparison 0 = \(0, 3\) has an item index outside \[0, 3\)"),
        (3, [(0, 1), (-1, 2)], 0.1, r"comparison 1 = \(-1, 2\) has an item index outside"),
        (3, [(1, 1)], 0.1, "compares item 1 with itself"),
        (1, [], 0.1, "n_items must be an integer >= 2"),
        (3, [(0, 1)], -0.5, "reg must be finite and >= 0"),
        (3, [(0, 1, 2)], 0.1, r"shape \(K, 2\)"),
        (3, [(0.0, 1.0)], 0.1, "integer item indices"),
    ],
)
def test_bt_rejects_bad_input(n_items, comparisons, reg, match):
    with pytest.raises(ValueError, match=match):
        bradley_terry(n_items, comparisons, reg)


def test_bt_mle_nonexistence_names_unbeaten_item():
    pairs = [(0, 1), (1, 2), (2, 1), (0, 2), (1, 2)]
    with pytest.raises(ValueError, match=r"item 0 never loses.*reg > 0"):
        bradley_terry(3, pairs)
    assert np.all(np.isfinite(bradley_terry(3, pairs, reg=0.1)))


def test_bt_mle_nonexistence_other_cases():
    with pytest.raises(ValueError, match=r"items \[0, 1\] never lose to any item outside.*reg > 0"):
        bradley_terry(4, [(0, 1), (1, 0), (2, 3), (3, 2), (0, 2)])
    with pytest.raises(ValueError, match=r"2 disconnected parts.*reg > 0"):
        bradley_terry(4, [(0, 1), (1, 0), (2, 3), (3, 2)])
    with pytest.raises(ValueError, match=r"item 2 appears in no comparison.*reg > 0"):
        bradley_terry(3, [(0, 1), (1, 0)])


def test_triplets_to_pairs_hand_example():
    got = triplets_to_pairs([(4, 2, 7), (1, 0, 3)])
    np.testing.assert_array_equal(got, [[4, 2], [4, 7], [2, 7], [1, 0], [1, 3], [0, 3]])
    np.testing.assert_array_equal(triplets_to_pairs(np.array([["x", "y", "z"]])), [["x", "y"], ["x", "z"], ["y", "z"]])
    assert triplets_to_pairs([]).shape == (0, 2)


def table(rows: list[tuple[str, str, str, str, str]]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=["rater", "item_a", "item_b", "item_c", "ranking"])


def test_ratings_matrix_hand_example():
    df = table(
        [
            ("r2", "A", "B", "C", "abc"),  # A > B > C
            ("r2", "A", "B", "D", "cab"),  # D > A > B
            ("r1", "B", "C", "D", "bca"),  # C > D > B
        ]
    )
    R = ratings_matrix(df, ["A", "B", "C", "D", "E"])
    # columns follow sorted rater ids: r1, r2
    expected = np.array(
        [
            [0.0, (3 - 1) / 4],  # A for r2: beats B, C, B; loses to D
            [-1.0, (1 - 3) / 4],  # B for r2: beats C; loses to A, A, D
            [1.0, -1.0],  # C
            [0.0, 1.0],  # D
            [0.0, 0.0],  # E never seen
        ]
    )
    np.testing.assert_allclose(R, expected)
    assert R.min() >= -1 and R.max() <= 1


def test_ratings_matrix_rejects_unknown_items():
    with pytest.raises(ValueError, match=r"not in items: \['C'\]"):
        ratings_matrix(table([("r1", "A", "B", "C", "abc")]), ["A", "B"])


def test_svd_rank_one():
    u = np.array([0.5, -1.0, 2.0, 0.25])
    v = np.array([1.0, 0.5, 2.0])
    for sign in (1.0, -1.0):
        result = svd_analysis(sign * np.outer(u, v))
        assert isinstance(result, SVDAnalysis)
        assert result.variance_explained[0] == 1.0
        assert np.all(result.variance_explained[1:] == 0.0)
        assert result.ratio_12 == np.inf
        np.testing.assert_allclose(result.scores, sign * u / np.linalg.norm(u), atol=1e-12)
        assert np.corrcoef(result.scores, (sign * np.outer(u, v)).mean(axis=1))[0, 1] > 0


def test_svd_hand_2x2():
    result = svd_analysis(np.array([[3.0, 0.0], [0.0, -1.0]]))
    np.testing.assert_allclose(result.singular_values, [3.0, 1.0])
    np.testing.assert_allclose(result.variance_explained, [0.9, 0.1])
    assert result.ratio_12 == pytest.approx(9.0)
    np.testing.assert_allclose(result.scores, [1.0, 0.0], atol=1e-12)


def test_svd_variance_explained_sums_to_one():
    R = np.random.default_rng(0).uniform(-1, 1, size=(12, 5))
    result = svd_analysis(R)
    assert result.variance_explained.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(result.singular_values, np.linalg.svd(R, compute_uv=False))
    assert result.ratio_12 == pytest.approx(result.singular_values[0] ** 2 / result.singular_values[1] ** 2)


def test_svd_rejects_zero_matrix():
    with pytest.raises(ValueError, match="all zeros"):
        svd_analysis(np.zeros((3, 2)))


def test_per_rater_bt_requires_positive_reg():
    df = table([("r1", "A", "B", "C", "abc")])
    with pytest.raises(ValueError, match="need reg > 0"):
        per_rater_bradley_terry(df, ["A", "B", "C"], 0.0)


def test_per_rater_bt_shapes_and_order():
    df = table([("r2", "A", "B", "C", "abc"), ("r1", "A", "B", "C", "cba")])
    scores = per_rater_bradley_terry(df, ["A", "B", "C", "D"], 0.1)
    assert scores.shape == (2, 4)
    assert scores[0, 2] > scores[0, 1] > scores[0, 0]  # r1 (sorted first): C > B > A
    assert scores[1, 0] > scores[1, 1] > scores[1, 2]
    assert scores[0, 3] == pytest.approx(0.0, abs=1e-12)


def test_rater_agreement_identical_raters():
    rng = np.random.default_rng(2)
    items = [f"w{k}" for k in range(8)]
    rows = []
    for _ in range(30):
        a, b, c = rng.choice(8, 3, replace=False)
        best_first = "".join("abc"[k] for k in np.argsort([-a, -b, -c]))  # higher index is better
        rows.append((items[a], items[b], items[c], best_first))
    df = pd.concat([table([(r, *row) for row in rows]) for r in ("x", "y", "z")], ignore_index=True)
    result = rater_agreement(df, items, 0.1)
    assert result.raters == ("x", "y", "z")
    np.testing.assert_allclose(result.pairwise, np.ones((3, 3)))
    np.testing.assert_allclose(result.with_consensus, np.ones(3))
    assert spearman(result.consensus, np.arange(8)) == pytest.approx(1.0)


def test_rater_agreement_restricted_to_seen_items():
    items = ["A", "B", "C", "D", "E", "F"]
    df = table(
        [
            ("p", "A", "B", "C", "abc"),
            ("p", "B", "C", "D", "abc"),
            ("q", "D", "E", "F", "abc"),
            ("q", "C", "D", "E", "cba"),
        ]
    )
    result = rater_agreement(df, items, 0.1)
    # p and q share only C and D: p ranks C > D, q ranks D > C.
    assert result.pairwise[0, 1] == pytest.approx(-1.0)
    assert result.pairwise[0, 1] == result.pairwise[1, 0]
    assert np.all(np.isfinite(result.with_consensus))


def _rank_one_with_holes(seed=0, n=40, m=7, keep=0.45):
    rng = np.random.default_rng(seed)
    u, v = rng.normal(size=n), rng.uniform(0.5, 2.0, size=m)
    observed = rng.random((n, m)) < keep
    observed[np.arange(n), rng.integers(0, m, n)] = True  # every row seen at least once
    return np.outer(u, v), observed, u


def test_sparse_factor_analysis_finds_rank_one_through_holes_where_zero_filling_does_not():
    R, observed, u = _rank_one_with_holes()
    zero_filled = svd_analysis(np.where(observed, R, 0.0))
    assert zero_filled.variance_explained[0] < 0.8  # the invented zeros hide the rank-1 structure
    result = sparse_factor_analysis(np.where(observed, R, 99.0), observed)  # unobserved values are ignored
    assert result.method == "observed-entries ALS"
    assert result.variance_explained[0] == pytest.approx(1.0, abs=1e-9)
    assert np.all(result.variance_explained[1:] < 1e-9)
    assert result.rows_used == int((observed.sum(axis=1) >= 2).sum())
    assert spearman(result.scores, u) == pytest.approx(1.0)  # every row, the single-rater ones by projection
    assert first_factor_share(R, observed) == pytest.approx(1.0, abs=1e-9)


def test_sparse_factor_analysis_of_a_complete_matrix_is_the_svd():
    R = np.random.default_rng(3).uniform(-1, 1, size=(25, 6))
    sparse, svd = sparse_factor_analysis(R, np.ones(R.shape, bool)), svd_analysis(R)
    np.testing.assert_allclose(sparse.variance_explained, svd.variance_explained, atol=1e-9)
    np.testing.assert_allclose(sparse.singular_values, svd.singular_values, atol=1e-9)
    np.testing.assert_allclose(sparse.scores, svd.scores, atol=1e-6)
    assert sparse.ratio_12 == pytest.approx(svd.ratio_12)


def test_sparse_factor_analysis_of_noise_is_far_from_rank_one():
    rng = np.random.default_rng(5)
    R = rng.uniform(-1, 1, size=(60, 8))
    observed = rng.random(R.shape) < 0.6
    result = sparse_factor_analysis(R, observed)
    assert result.variance_explained[0] < 0.5
    assert result.variance_explained.sum() <= 1.0 + 1e-12


def test_first_factor_share_counts_distinct_raters_of_a_resample():
    R, observed, _ = _rank_one_with_holes(seed=1)
    noisy = R + np.random.default_rng(2).normal(scale=0.5, size=R.shape)
    # the same raters twice: a row seen by one rater is still seen by one rater
    doubled, doubled_seen = np.hstack([noisy, noisy]), np.hstack([observed, observed])
    ids = np.tile(np.arange(R.shape[1]), 2)
    assert first_factor_share(doubled, doubled_seen, rater_ids=ids) == pytest.approx(first_factor_share(noisy, observed), abs=1e-6)


def test_ratings_observed_marks_rated_entries():
    df = table([("r2", "A", "B", "C", "abc"), ("r1", "B", "C", "D", "bca")])
    seen = ratings_observed(df, ["A", "B", "C", "D", "E"])
    np.testing.assert_array_equal(seen, [[False, True], [True, True], [True, True], [True, False], [False, False]])


def test_sparse_factor_analysis_rejects_unfittable_input():
    with pytest.raises(ValueError, match="at least 2 raters"):
        sparse_factor_analysis(np.ones((3, 2)), np.eye(3, 2, dtype=bool))
    with pytest.raises(ValueError, match="same|one shape"):
        sparse_factor_analysis(np.ones((3, 2)), np.ones((2, 3), bool))
