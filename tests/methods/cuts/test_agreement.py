"""Tests for semstruct.methods.cuts.agreement (the §6.5.3 stand-in judged by ground-truth suitability)."""

import numpy as np
import pytest
from scipy.stats import binomtest

from semstruct.methods.cuts.agreement import agreement, editor_pairs, model_pairs, peak_valley_frames


def test_peaks_and_valleys_of_a_hand_made_curve():
    curve = np.array([np.nan, 0.95, 0.5, 0.05, 0.5, 0.97, 0.98, 0.3, 0.02, np.nan])
    peaks, valleys = peak_valley_frames(curve, peak=0.9, valley=0.1)
    np.testing.assert_array_equal(peaks, [1, 6])
    np.testing.assert_array_equal(valleys, [3, 8])


def test_model_pairs_use_peaks_as_positives_and_valleys_as_negatives():
    fps = 4.0
    t = np.arange(80)
    start = 0.5 + 0.49 * np.cos(2 * np.pi * t / 20)  # peaks at 0, 20, 40, 60; valleys at 10, 30, …
    end = 0.5 + 0.49 * np.cos(2 * np.pi * (t - 5) / 20)
    pairs = model_pairs(start, end, fps, np.random.default_rng(0), n_pairs=50)
    assert all(start[p[0]] > 0.9 and start[n[0]] < 0.1 for p, n in pairs["start"])
    assert all(end[p[0]] > 0.9 and end[n[0]] < 0.1 for p, n in pairs["end"])
    for (ps, pe), (ns, ne) in pairs["clip"]:
        assert start[ps] > 0.9 and end[pe] > 0.9 and start[ns] < 0.1 and end[ne] < 0.1
        assert 2.0 <= (pe - ps + 1) / fps <= 15.0


def test_editor_pairs_take_the_editor_boundaries():
    sources = [(0, 10, 50), (0, 100, 160)]
    pairs = editor_pairs(sources, 200, 10.0, np.random.default_rng(0), n_pairs=5)
    assert {p for p, _ in pairs["start"]} == {(10,), (100,)}
    assert {p for p, _ in pairs["end"]} == {(49,), (159,)}
    assert {p for p, _ in pairs["clip"]} == {(10, 49), (100, 159)}
    assert all(0 <= n[0] <= n[-1] < 200 for _, n in pairs["clip"])


def test_agreement_rate_ties_and_binomial_p():
    suit = np.linspace(0, 1, 11)
    items = [(((10,), (0,)), suit)] * 7 + [(((0,), (10,)), suit)] * 2 + [(((5,), (5,)), suit)]
    a = agreement(items)
    assert a.n_pairs == 10 and a.rate == pytest.approx((7 + 0.5) / 10)
    assert a.p_value == pytest.approx(binomtest(7, 9, 0.5, alternative="greater").pvalue)
    clip = agreement([(((9, 10), (0, 10)), suit)])
    assert clip.rate == 1.0
    empty = agreement([])
    assert empty.n_pairs == 0 and np.isnan(empty.rate)
