"""Tests for the §7.2.4 triplet ranking table: simulated panel and CSV I/O."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from semstruct.data.synth.raters import (
    COLUMNS,
    ordered_triplets,
    read_rankings_csv,
    simulate_panel,
    validate_rankings,
    write_rankings_csv,
)
from semstruct.stats.preferences import bradley_terry, ratings_matrix, svd_analysis, triplets_to_pairs
from semstruct.stats.rank_stats import spearman


def quality(n: int = 15) -> pd.Series:
    rng = np.random.default_rng(42)
    return pd.Series(rng.normal(size=n), index=[f"wf{k:03d}" for k in range(n)])


def panel(**overrides) -> pd.DataFrame:
    kwargs = dict(n_raters=4, triplets_per_rater=25, noise=0.5, bias_scale=0.3, rng=9)
    kwargs.update(overrides)
    return simulate_panel(quality(), **kwargs)


def test_simulate_panel_format():
    df = panel()
    assert tuple(df.columns) == COLUMNS
    assert len(df) == 4 * 25
    assert df["rater"].value_counts().to_dict() == {"r00": 25, "r01": 25, "r02": 25, "r03": 25}
    assert set(df["ranking"]) <= {"abc", "acb", "bac", "bca", "cab", "cba"}
    shown = df[["item_a", "item_b", "item_c"]].to_numpy()
    assert all(len(set(row)) == 3 for row in shown)
    assert set(shown.ravel()) <= set(quality().index)
    validate_rankings(df)


def test_simulate_panel_deterministic_given_seed():
    features = pd.DataFrame({"deleted": np.arange(15) % 3, "added": np.arange(15) % 2}, index=quality().index)
    pd.testing.assert_frame_equal(panel(features=features), panel(features=features))
    pd.testing.assert_frame_equal(
        panel(rng=np.random.default_rng(5)), panel(rng=np.random.default_rng(5))
    )
    assert not panel(rng=1).equals(panel(rng=2))


def test_simulate_panel_draws_triplets_within_groups():
    q = quality()
    groups = pd.Series([f"g{k % 4}" for k in range(15)], index=q.index)  # groups of 4, 4, 4 and 3
    df = simulate_panel(q, n_raters=3, triplets_per_rater=60, noise=0.5, bias_scale=0.0, rng=3, groups=groups)
    for row in df[["item_a", "item_b", "item_c"]].to_numpy():
        assert len({groups[i] for i in row}) == 1
    assert {groups[i] for i in df["item_a"]} == {"g0", "g1", "g2", "g3"}
    with pytest.raises(ValueError, match="no group has the 3 items"):
        simulate_panel(q, n_raters=1, triplets_per_rater=1, noise=0.0, bias_scale=0.0, rng=0, groups=pd.Series(list(q.index), index=q.index))


def test_simulate_panel_noise_free_follows_quality():
    q = quality()
    features = pd.DataFrame({"deleted": np.arange(15) % 3}, index=q.index)
    df = simulate_panel(q, n_raters=3, triplets_per_rater=40, noise=0.0, bias_scale=0.0, rng=0, features=features)
    for best, middle, worst in ordered_triplets(df):
        assert q[best] > q[middle] > q[worst]


def test_simulate_panel_bias_shifts_rankings():
    q = pd.Series(np.zeros(10), index=[f"i{k}" for k in range(10)])
    features = pd.DataFrame({"f": np.arange(10, dtype=float)}, index=q.index)
    df = simulate_panel(q, n_raters=1, triplets_per_rater=30, noise=0.0, bias_scale=1.0, rng=3, features=features)
    f = features["f"]
    monotone = [f[b] > f[m] > f[w] for b, m, w in ordered_triplets(df)]
    decreasing = [f[b] < f[m] < f[w] for b, m, w in ordered_triplets(df)]
    # a single noise-free rater ranks purely by features @ beta: consistently one way
    assert all(monotone) or all(decreasing)


def test_simulate_panel_recovers_quality_through_bt_and_svd():
    q = quality()
    items = list(q.index)
    df = simulate_panel(q, n_raters=8, triplets_per_rater=150, noise=0.3, bias_scale=0.0, rng=4)
    index = {item: k for k, item in enumerate(items)}
    pairs = np.vectorize(index.__getitem__)(triplets_to_pairs(ordered_triplets(df)))
    assert spearman(bradley_terry(len(items), pairs, reg=0.01), q.to_numpy()) > 0.95
    assert spearman(svd_analysis(ratings_matrix(df, items)).scores, q.to_numpy()) > 0.95


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(n_raters=0), "n_raters and triplets_per_rater must be >= 1"),
        (dict(noise=-1.0), "noise must be finite and >= 0"),
        (dict(bias_scale=np.nan), "bias_scale must be finite"),
    ],
)
def test_simulate_panel_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        panel(**kwargs)


def test_simulate_panel_rejects_bad_quality_and_features():
    with pytest.raises(ValueError, match="string item ids"):
        simulate_panel(pd.Series([1.0, 2.0, 3.0]), n_raters=1, triplets_per_rater=1, noise=0, bias_scale=0, rng=0)
    with pytest.raises(ValueError, match="at least 3 items"):
        simulate_panel(
            pd.Series([1.0, 2.0], index=["a", "b"]), n_raters=1, triplets_per_rater=1, noise=0, bias_scale=0, rng=0
        )
    with pytest.raises(ValueError, match=r"features has no row for item\(s\) \['wf014'\]"):
        panel(features=pd.DataFrame({"f": np.zeros(14)}, index=quality().index[:14]))


def test_csv_round_trip(tmp_path):
    df = panel()
    path = tmp_path / "rankings.csv"
    write_rankings_csv(df, path)
    back = read_rankings_csv(path)
    pd.testing.assert_frame_equal(back, df, check_dtype=False)
    assert path.read_text().splitlines()[0] == ",".join(COLUMNS)


def test_csv_keeps_string_ids(tmp_path):
    path = tmp_path / "ids.csv"
    path.write_text("rater,item_a,item_b,item_c,ranking\nNA,007,1e3,NULL,cab\n")
    df = read_rankings_csv(path)
    assert df.iloc[0].tolist() == ["NA", "007", "1e3", "NULL", "cab"]


def write(tmp_path, text: str):
    path = tmp_path / "bad_rankings.csv"
    path.write_text(text)
    return path


def test_read_missing_file(tmp_path):
    path = tmp_path / "nowhere.csv"
    with pytest.raises(FileNotFoundError, match=r"nowhere\.csv.*not found"):
        read_rankings_csv(path)


def test_read_missing_column(tmp_path):
    path = write(tmp_path, "rater,item_a,item_b,ranking\nr1,x,y,ab\n")
    with pytest.raises(ValueError, match=r"bad_rankings\.csv: missing column\(s\) \['item_c'\]"):
        read_rankings_csv(path)


def test_read_unexpected_column(tmp_path):
    path = write(tmp_path, "rater,item_a,item_b,item_c,ranking,useful\nr1,x,y,z,abc,yes\n")
    with pytest.raises(ValueError, match=r"bad_rankings\.csv: unexpected column\(s\) \['useful'\]"):
        read_rankings_csv(path)


def test_read_repeated_column(tmp_path):
    path = write(tmp_path, "rater,item_a,item_b,item_c,ranking,rater\nr1,x,y,z,abc,r2\n")
    with pytest.raises(ValueError, match=r"bad_rankings\.csv: repeated column\(s\) \['rater'\]"):
        read_rankings_csv(path)


def test_read_bad_ranking(tmp_path):
    path = write(tmp_path, "rater,item_a,item_b,item_c,ranking\nr1,x,y,z,abc\n\nr1,x,y,z,aab\n")
    with pytest.raises(ValueError, match=r"bad_rankings\.csv, line 4: ranking 'aab' is not a permutation of 'abc'"):
        read_rankings_csv(path)


def test_read_repeated_item(tmp_path):
    path = write(tmp_path, "rater,item_a,item_b,item_c,ranking\nr1,x,y,x,bca\n")
    with pytest.raises(ValueError, match=r"bad_rankings\.csv, line 2: item repeated within the triplet"):
        read_rankings_csv(path)


def test_read_empty_value(tmp_path):
    path = write(tmp_path, "rater,item_a,item_b,item_c,ranking\n,x,y,z,bca\n")
    with pytest.raises(ValueError, match=r"bad_rankings\.csv, line 2: column 'rater' must be a non-empty string"):
        read_rankings_csv(path)


def test_read_wrong_field_count(tmp_path):
    path = write(tmp_path, "rater,item_a,item_b,item_c,ranking\nr1,x,y,z,abc,extra\n")
    with pytest.raises(ValueError, match=r"bad_rankings\.csv, line 2: expected 5 fields, got 6"):
        read_rankings_csv(path)


def test_read_empty_file(tmp_path):
    with pytest.raises(ValueError, match=r"bad_rankings\.csv: file is empty"):
        read_rankings_csv(write(tmp_path, ""))


def test_write_validates(tmp_path):
    df = pd.DataFrame([("r1", "x", "y", "z", "xyz")], columns=list(COLUMNS))
    with pytest.raises(ValueError, match="row 0: ranking 'xyz' is not a permutation"):
        write_rankings_csv(df, tmp_path / "out.csv")
    assert not (tmp_path / "out.csv").exists()


def test_ordered_triplets_hand_example():
    df = pd.DataFrame([("r1", "x", "y", "z", "bca"), ("r1", "x", "y", "z", "acb")], columns=list(COLUMNS))
    np.testing.assert_array_equal(ordered_triplets(df), [["y", "z", "x"], ["x", "z", "y"]])
