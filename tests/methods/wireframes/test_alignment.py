import numpy as np
import pandas as pd
import pytest

from semstruct.data.synth.raters import simulate_panel
from semstruct.methods.wireframes.alignment import (
    alignment_table,
    consensus_analysis,
    implied_ranks,
    order_breaks,
    within_group_correlations,
)


def test_order_breaks_marks_items_out_of_intended_place():
    assert not order_breaks(pd.Series([4.0, 3.0, 2.0, 1.0])).any()
    assert list(order_breaks(pd.Series([3.0, 4.0, 2.0, 1.0]))) == [True, True, False, False]
    assert list(implied_ranks(pd.Series([1.0, 1.0, 0.0]))) == [1, 1, 3]


def _table(n_groups=4, per_group=5):
    items = [f"g{g}/i{i}" for g in range(n_groups) for i in range(per_group)]
    table = pd.DataFrame({"pool": "p", "building": [i.split("/")[0] for i in items]}, index=items)
    return items, table


def test_alignment_table_within_group_correlations():
    items, table = _table()
    rng = np.random.default_rng(0)
    consensus = pd.Series(rng.normal(size=len(items)), index=items)
    scores = pd.DataFrame({"same": consensus * 3 + 1, "reversed": -consensus, "constant": 0.0}, index=items)
    # an offset per group must not matter: only within-group rankings are compared
    scores["same_shifted"] = scores["same"] + np.repeat(np.arange(4) * 100.0, 5)
    out = alignment_table(scores, consensus, table)
    assert out.loc["same", ("p", "spearman")] == pytest.approx(1.0)
    assert out.loc["same_shifted", ("p", "kendall")] == pytest.approx(1.0)
    assert out.loc["reversed", ("p", "spearman")] == pytest.approx(-1.0)
    assert out.loc["constant", ("p", "spearman")] == 0.0
    per_group = within_group_correlations(scores["reversed"], consensus, table["building"])
    assert list(per_group.index) == ["g0", "g1", "g2", "g3"] and per_group.to_numpy() == pytest.approx(-1.0)
    mixed = within_group_correlations(scores["same"].where(table["building"] != "g1", 0.0), consensus, table["building"], "kendall")
    assert mixed["g1"] == 0.0 and mixed.drop("g1").to_numpy() == pytest.approx(1.0)
    assert out.loc["same", ("p", "spearman")] == float(np.mean(list(within_group_correlations(scores["same"], consensus, table["building"]))))


def test_consensus_of_a_noise_free_panel_recovers_the_quality_order():
    items, table = _table(n_groups=3, per_group=6)
    quality = pd.Series(np.tile(np.linspace(0, -1, 6), 3), index=items)
    panel = simulate_panel(quality, n_raters=5, triplets_per_rater=80, noise=0.0, bias_scale=0.0, rng=4, groups=table["building"])
    result = consensus_analysis(panel, items, reg=0.01)
    aligned = alignment_table(result.bt.to_frame("bt"), quality, table)
    assert aligned.loc["bt", ("p", "spearman")] == pytest.approx(1.0)
    assert result.bt_svd_spearman > 0.8
    assert result.svd.method == "observed-entries ALS"
    assert result.svd.variance_explained.sum() <= 1.0 + 1e-12
    # noise-free raters agree: one factor explains most of the observed ratings, at least as much as the zero-filled SVD says
    from semstruct.stats.preferences import svd_analysis

    assert result.svd.variance_explained[0] > 0.9
    assert result.svd.variance_explained[0] >= svd_analysis(result.ratings).variance_explained[0] - 1e-9


def test_intended_order_agreement_counts_exact_orders_and_kendall():
    from semstruct.methods.wireframes.alignment import intended_order_agreement

    order = ["WF1", "WF2", "WF3", "WF4"]
    items = [f"b{b}/{w}" for b in range(2) for w in order]
    table = pd.DataFrame({"building": [i.split("/")[0] for i in items], "corruption": [i.split("/")[1] for i in items]},
                         index=pd.Index(items, name="item"))
    scores = pd.DataFrame(
        {
            "right": [4, 3, 2, 1, 8, 6, 4, 2],
            "reversed": [1, 2, 3, 4, 1, 2, 3, 4],
            "half": [4, 3, 2, 1, 3, 4, 2, 1],  # building b1 swaps WF1 and WF2
            "flat": [1, 1, 1, 1, 1, 1, 1, 1],
        },
        index=items,
    )
    out = intended_order_agreement(scores, table, order)
    col, tau = "intended order (fraction of buildings)", "mean Kendall τ"
    assert out.loc["right", col] == 1.0 and out.loc["right", tau] == pytest.approx(1.0)
    assert out.loc["reversed", col] == 0.0 and out.loc["reversed", tau] == pytest.approx(-1.0)
    assert out.loc["half", col] == 0.5 and out.loc["half", tau] == pytest.approx((1.0 + 4 / 6) / 2)
    assert out.loc["flat", col] == 0.0 and out.loc["flat", tau] == 0.0
