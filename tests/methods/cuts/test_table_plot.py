"""Tests of semstruct.methods.cuts.table_plot: Table 6.1 drawn against chance and the references."""

import numpy as np
import pandas as pd
import pytest

from semstruct.methods.cuts.table_plot import plot_table_6_1


def _table():
    return pd.DataFrame(
        {"start train": [0.9, 0.6], "start test": [0.55, 0.62], "end train": [0.8, 0.7], "end test": [0.51, 0.66]},
        index=["RGB XE", "flow XE"],
    )


def test_bars_are_the_test_accuracies_and_lines_mark_chance_and_each_reference():
    fig = plot_table_6_1(_table(), {"ceiling": {"start test": 0.8, "end test": 0.75}, "motion": {"start test": 0.68}})
    start, end = fig.axes
    np.testing.assert_allclose([p.get_width() for p in start.patches], [0.55, 0.62])
    np.testing.assert_allclose([p.get_width() for p in end.patches], [0.51, 0.66])
    np.testing.assert_allclose(start.lines[0].get_xdata(), [0.9, 0.6])  # train dots
    vertical = lambda ax: sorted(line.get_xdata()[0] for line in ax.lines[1:])  # noqa: E731
    assert vertical(start) == [0.5, 0.68, 0.8]
    assert vertical(end) == [0.5, 0.75]  # the motion reference gives no end value
    assert [t.get_text() for t in start.get_yticklabels()] == ["RGB XE", "flow XE"]


def test_each_seed_s_test_accuracy_is_a_tick_on_its_row():
    per_seed = pd.concat({0: _table(), 1: _table() + 0.02}, names=["seed", "row"])
    fig = plot_table_6_1((per_seed.xs(0) + per_seed.xs(1)) / 2, {}, per_seed=per_seed)
    start = fig.axes[0]
    ticks = [line for line in start.lines if line.get_marker() == "|"]
    np.testing.assert_allclose([t.get_xdata() for t in ticks], [[0.55, 0.62], [0.57, 0.64]])
    np.testing.assert_allclose([p.get_width() for p in start.patches], [0.56, 0.63])
    one_seed = plot_table_6_1(_table(), {}, per_seed=pd.concat({0: _table()}, names=["seed", "row"]))
    assert not [line for line in one_seed.axes[0].lines if line.get_marker() == "|"]


def test_a_missing_column_is_named():
    with pytest.raises(KeyError, match="'end test'"):
        plot_table_6_1(_table().drop(columns="end test"), {})
