"""Metric–human alignment of §7.2.4: score pools, derive a consensus, compare rankings.

Experts rank reconstructions of the same model, so every comparison here is made within a
ground-truth building: a metric's ranking of a building's items is compared with the
consensus ranking of the same items, and the correlations are averaged over buildings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.stats import kendalltau
from semstruct.core.progress import tqdm

from semstruct.metrics.wireframe import MetricSpec
from semstruct.stats.preferences import (
    RaterAgreement,
    SVDAnalysis,
    rater_agreement,
    ratings_matrix,
    ratings_observed,
    sparse_factor_analysis,
)
from semstruct.stats.rank_stats import spearman
from semstruct.types.wireframe_pool import WireframePool


def score_pool(pool: WireframePool, metrics: dict[str, MetricSpec], *, progress: bool = True) -> pd.DataFrame:
    """Every metric on every item against its ground truth: (n_items, n_metrics) raw values."""
    rows = {}
    for item in tqdm(pool.table.index, desc="scoring wireframes", disable=not progress):
        pred, gt = pool.wireframes[item], pool.gt_of(item)
        rows[item] = {name: float(spec.fn(pred, gt)) for name, spec in metrics.items()}
    return pd.DataFrame.from_dict(rows, orient="index", columns=list(metrics))


def oriented(scores: pd.DataFrame, metrics: dict[str, MetricSpec]) -> pd.DataFrame:
    """Scores with lower-is-better metrics negated, so that higher is better for every column."""
    signs = np.array([1.0 if metrics[name].higher_is_better else -1.0 for name in scores.columns])
    return scores * signs


def implied_ranks(values: pd.Series) -> pd.Series:
    """Rank 1 = best under a higher-is-better score; ties share the best rank of their group."""
    return values.rank(ascending=False, method="min").astype(int)


def order_breaks(values: pd.Series) -> pd.Series:
    """For items listed in their intended order (best first): True where the metric ranks an item elsewhere."""
    intended = pd.Series(np.arange(1, len(values) + 1), index=values.index)
    return implied_ranks(values) != intended


def intended_order_agreement(oriented_scores: pd.DataFrame, table: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """How each metric orders items whose intended order is known (Fig. 7.6: WF1 best … WF4 worst).

    Parameters
    ----------
    oriented_scores : pd.DataFrame
        (n_items, n_metrics) higher-is-better scores.
    table : pd.DataFrame
        pool table; items with ``corruption`` in ``order`` are compared within each building.
    order : list[str]
        the ``corruption`` labels from best to worst.

    Returns
    -------
    pd.DataFrame
        Rows = metrics; ``intended order (fraction of buildings)``: how often the metric's
        strict ordering is exactly the intended one; ``mean Kendall τ``: its mean rank
        correlation with the intended order (0 for a building it cannot tell apart).
    """
    intended = np.arange(len(order), 0, -1)
    rows = {}
    for metric in oriented_scores.columns:
        exact, taus = [], []
        for _, part in table[table["corruption"].isin(order)].groupby("building"):
            labels = part.reset_index().set_index("corruption").loc[order, "item"]
            v = oriented_scores.loc[labels, metric].to_numpy()
            exact.append(bool(np.all(np.diff(v) < 0)))
            taus.append(0.0 if np.ptp(v) == 0 else kendalltau(v, intended).statistic)
        rows[metric] = {"intended order (fraction of buildings)": np.mean(exact), "mean Kendall τ": np.mean(taus)}
    return pd.DataFrame(rows).T


def within_group_correlations(values: pd.Series, reference: pd.Series, groups: pd.Series, method: str = "spearman") -> pd.Series:
    """Per group (building), the rank correlation of ``values`` with ``reference`` over the group's items.

    Parameters
    ----------
    values : (n_items,) pd.Series
        One metric's higher-is-better scores.
    reference : pd.Series
        The consensus quality, indexed by item (a superset of ``values``' items is fine).
    groups : (n_items,) pd.Series
        The group (building) of each item of ``values``.
    method : str, optional
        ``"spearman"`` or ``"kendall"``.

    Returns
    -------
    pd.Series
        One correlation per group, indexed by group; 0 where the metric cannot tell the
        group's items apart (it has no ranking to agree with).
    """
    correlations = {}
    for name, members in groups.groupby(groups):
        x, y = values[members.index].to_numpy(), reference[members.index].to_numpy()
        if method == "spearman":
            rho = spearman(x, y)
        else:
            rho = np.nan if np.ptp(x) == 0 or np.ptp(y) == 0 else kendalltau(x, y).statistic
        # a metric that cannot tell a building's items apart has no ranking to agree with: 0
        correlations[name] = 0.0 if np.isnan(rho) else rho
    return pd.Series(correlations, dtype=float)


def _within_group(values: pd.Series, reference: pd.Series, groups: pd.Series, method: str) -> float:
    return float(np.mean(list(within_group_correlations(values, reference, groups, method))))


def alignment_table(oriented_scores: pd.DataFrame, consensus: pd.Series, table: pd.DataFrame) -> pd.DataFrame:
    """Mean within-building Spearman and Kendall of each metric against the consensus, per pool.

    Parameters
    ----------
    oriented_scores : pd.DataFrame
        (n_items, n_metrics) higher-is-better scores.
    consensus : pd.Series
        (n_items,) consensus quality (e.g. Bradley–Terry abilities).
    table : pd.DataFrame
        the pool table (columns ``pool`` and ``building``).

    Returns
    -------
    pd.DataFrame
        Rows = metrics, columns = MultiIndex (pool, ``spearman`` | ``kendall``).
    """
    out = {}
    for pool, part in table.groupby("pool"):
        groups = part["building"]
        for method in ("spearman", "kendall"):
            out[(pool, method)] = {
                metric: _within_group(oriented_scores.loc[part.index, metric], consensus, groups, method)
                for metric in oriented_scores.columns
            }
    frame = pd.DataFrame(out)
    frame.columns = pd.MultiIndex.from_tuples(frame.columns, names=["pool", "correlation"])
    return frame


@dataclass(frozen=True)
class ConsensusAnalysis:
    """The rankings of §7.2.4 reduced to one quality per item, two ways, and their agreement.

    Attributes
    ----------
    bt : pd.Series
        Bradley–Terry log-abilities of all raters' pooled pairs (Eqs. 7.10–7.11).
    svd : SVDAnalysis
        the factorisation of the ratings matrix (Eqs. 7.12–7.13) fitted on the observed
        entries only (:func:`semstruct.stats.preferences.sparse_factor_analysis`): a rater
        rates only the wireframes of the triplets they were shown, and a zero for every other
        one would be an invented rating.
    svd_scores : pd.Series
        the first item factor, per item.
    bt_svd_spearman : float
        Ω, the Spearman coefficient between the two rankings.
    agreement : RaterAgreement
        per-rater fits and their correlation with each other and the consensus.
    """

    bt: pd.Series
    svd: SVDAnalysis
    svd_scores: pd.Series
    bt_svd_spearman: float
    agreement: RaterAgreement
    ratings: np.ndarray | None = None
    observed: np.ndarray | None = None


def consensus_analysis(rankings: pd.DataFrame, items: list[str], reg: float) -> ConsensusAnalysis:
    """Bradley–Terry and SVD consensus of a triplet ranking table over ``items``.

    The ratings matrix and its observed-entry mask are kept (``ratings``, ``observed``) so
    that the factor analysis can be resampled over raters.
    """
    agreement = rater_agreement(rankings, items, reg)
    bt = pd.Series(agreement.consensus, index=items, name="bt")
    ratings, observed = ratings_matrix(rankings, items), ratings_observed(rankings, items)
    svd = sparse_factor_analysis(ratings, observed)
    svd_scores = pd.Series(svd.scores, index=items, name="svd")
    return ConsensusAnalysis(
        bt=bt,
        svd=svd,
        svd_scores=svd_scores,
        bt_svd_spearman=spearman(bt.to_numpy(), svd_scores.to_numpy()),
        agreement=agreement,
        ratings=ratings,
        observed=observed,
    )
