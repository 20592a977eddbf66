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


def test_a_missing_column_is_named():
    with pytest.raises(KeyError, match="'end test'"):
        plot_table_6_1(_table().drop(columns="end test"), {})
