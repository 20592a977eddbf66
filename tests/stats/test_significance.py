import math

import numpy as np
import pytest
from scipy import stats as sps

from semstruct.stats import Comparison, best_of, bootstrap, combine, decided, non_inferior, paired, rate, two_rates, verdict


def test_paired_is_scipys_paired_t_interval():
    rng = np.random.default_rng(0)
    a, b = rng.normal(1.0, 1.0, 12), rng.normal(0.0, 1.0, 12)
    c = paired(a, b, "higher", z=sps.norm.ppf(0.975))
    d = a - b
    interval = sps.ttest_rel(a, b).confidence_interval(0.95)
    assert c.effect == pytest.approx(d.mean())
    assert (c.low, c.high) == pytest.approx((interval.low, interval.high))
    assert c.margin == pytest.approx(sps.t.ppf(0.975, 11) * sps.sem(d))  # scipy's sem is ddof=1
    assert c.n == 12 and c.method == "paired" and c.detectable_effect == c.margin
    # z = 1 is the coverage of one normal standard error, about 68 %
    assert paired(a, b, "higher", z=1.0).margin == pytest.approx(sps.t.ppf(sps.norm.cdf(1.0), 11) * sps.sem(d))


def test_paired_small_samples_are_wider_than_normal_and_large_ones_agree():
    # three differences 0.5, 1.0, 1.5: the normal interval would call this decided, the t interval does not
    c = paired([0.5, 1.0, 1.5], 0.0, "higher")
    assert 1.96 * 0.5 / math.sqrt(3) < 1.0 < c.margin
    assert c.margin == pytest.approx(4.303 * 0.5 / math.sqrt(3), rel=1e-3) and c.verdict == "inconclusive"
    rng = np.random.default_rng(1)
    big = rng.normal(0.1, 1.0, 5000)
    assert paired(big, 0.0, "higher").margin == pytest.approx(1.96 * sps.sem(big), rel=1e-3)


def test_paired_over_items_is_narrower_than_two_rates():
    # two classifiers on the same 400 clips, right on mostly the same clips: the pairing is the information
    rng = np.random.default_rng(2)
    easy = rng.random(400) < 0.7
    a = easy | (rng.random(400) < 0.2)
    b = easy.copy()
    pairing = paired(a.astype(float), b.astype(float), "higher")
    unpaired = two_rates(a.sum(), 400, b.sum(), 400, "higher")
    assert pairing.margin < unpaired.margin / 1.5
    assert pairing.effect == pytest.approx(a.mean() - b.mean())


def test_paired_hand_computed():
    # differences 1, 2, 3: mean 2, sample std 1, SE 1/sqrt(3)
    c = paired([1.0, 2.0, 3.0], [0.0, 0.0, 0.0], +1)
    assert c.effect == 2.0 and c.margin == pytest.approx(sps.t.ppf(sps.norm.cdf(1.96), 2) / math.sqrt(3))
    assert c.margin == pytest.approx(2.4843, rel=1e-4) and c.verdict == "inconclusive"  # t(0.975, 2) = 4.303
    # differences 1.8, 2.0, 2.2: sample std 0.2, margin 0.497
    assert paired([1.8, 2.0, 2.2], 0.0, +1).verdict == "reproduced"
    assert paired([1.8, 2.0, 2.2], 0.0, -1).verdict == "contradicted"
    assert paired([1.0, 2.0, 3.0], 0.0, "higher").effect == 2.0  # scalar reference


def test_paired_one_unit_is_always_inconclusive():
    for a, b in (([5.0], [0.0]), ([0.0], [5.0]), ([1.0], [1.0])):
        for direction in ("higher", "lower"):
            c = paired(a, b, direction)
            assert c.margin == math.inf and c.verdict == "inconclusive" and c.n == 1
            assert "no spread" in c.text() and "detectable |effect| > inf" in c.text()


def test_paired_identical_differences_have_zero_margin():
    c = paired([1.0, 1.0], [0.0, 0.0], "higher")
    assert c.margin == 0.0 and c.verdict == "reproduced"
    assert paired([0.0, 0.0], [0.0, 0.0], "higher").verdict == "inconclusive"


def test_two_rates_agresti_caffo_by_hand():
    c = two_rates(30, 50, 20, 50, "higher")
    pa, pb = 31 / 52, 21 / 52
    se = math.sqrt(pa * (1 - pa) / 52 + pb * (1 - pb) / 52)
    assert c.effect == pytest.approx(0.2) and c.margin == pytest.approx(1.96 * se) and c.n == 100
    assert (c.low, c.high) == pytest.approx((pa - pb - 1.96 * se, pa - pb + 1.96 * se))
    # close to the Wald interval at this size
    wald = math.sqrt(0.6 * 0.4 / 50 + 0.4 * 0.6 / 50)
    assert abs(se - wald) < 0.005


def test_two_rates_perfect_rates_keep_a_spread():
    c = two_rates(10, 10, 0, 10, "higher")
    assert c.effect == 1.0 and c.margin > 0
    pa, pb = 11 / 12, 1 / 12
    assert c.margin == pytest.approx(1.96 * math.sqrt(2 * pa * (1 - pa) / 12))
    assert c.verdict == "reproduced"
    assert two_rates(10, 10, 10, 10, "higher").verdict == "inconclusive"
    assert two_rates(10, 10, 10, 10, "higher").margin > 0
    assert two_rates(0, 10, 10, 10, "higher").verdict == "contradicted"
    small = two_rates(1, 1, 0, 1, "higher")  # one trial each: a difference of 1 is not enough
    assert small.effect == 1.0 and small.verdict == "inconclusive"


def test_two_rates_non_integer_successes_and_unequal_trials():
    c = two_rates(0.7 * 40, 40, 0.5 * 60, 60, "lower")
    assert c.effect == pytest.approx(0.2) and c.n == 100 and c.verdict in ("contradicted", "inconclusive")


def test_rate_against_chance_agrees_with_binomial_test():
    z = 1.96
    c = rate(70, 100, 0.5, "higher")
    p = (70 + z * z / 2) / (100 + z * z)
    assert c.effect == pytest.approx(0.2) and c.margin == pytest.approx(z * math.sqrt(p * (1 - p) / (100 + z * z)))
    assert c.low == pytest.approx(p - 0.5 - c.margin)
    assert c.verdict == "reproduced" and sps.binomtest(70, 100, 0.5).pvalue < 0.05
    assert rate(55, 100, 0.5, "higher").verdict == "inconclusive" and sps.binomtest(55, 100, 0.5).pvalue > 0.05
    assert rate(0, 20, 0.5, "higher").verdict == "contradicted" and rate(0, 20, 0.5, "higher").margin > 0


def test_bootstrap_is_seeded_and_matches_its_definition():
    rng = np.random.default_rng(1)
    x = rng.normal(0.3, 1.0, 40)
    c1 = bootstrap(np.mean, x, direction="higher", seed=3, n_resamples=500)
    c2 = bootstrap(np.mean, x, direction="higher", seed=3, n_resamples=500)
    assert c1 == c2
    assert bootstrap(np.mean, x, direction="higher", seed=4, n_resamples=500).low != c1.low
    r = np.random.default_rng(3)
    means = [x[r.integers(0, 40, 40)].mean() for _ in range(500)]
    assert (c1.low, c1.high) == pytest.approx(tuple(np.quantile(means, [sps.norm.cdf(-1.96), sps.norm.cdf(1.96)])))
    assert c1.effect == pytest.approx(x.mean()) and c1.margin == pytest.approx((c1.high - c1.low) / 2)


def test_bootstrap_same_indices_for_every_sample():
    x = np.arange(30.0)
    c = bootstrap(lambda a, b: float(np.mean(a - b)), x, x - 1.0, direction="higher", n_resamples=50)
    assert c.low == c.high == 1.0 and c.verdict == "reproduced"


def test_bootstrap_coverage_on_a_normal_mean():
    rng = np.random.default_rng(7)
    covered = 0
    trials = 200
    for t in range(trials):
        x = rng.normal(2.0, 1.0, 50)
        c = bootstrap(np.mean, x, direction="higher", seed=t, n_resamples=400)
        covered += c.low <= 2.0 <= c.high
    # nominal 95 %; the percentile interval runs a little narrow at n = 50
    assert 0.88 <= covered / trials <= 0.99


def test_bootstrap_one_unit_and_a_statistic_that_is_not_a_mean():
    assert bootstrap(np.median, [3.0], direction="higher").verdict == "inconclusive"
    c = bootstrap(np.median, np.arange(1.0, 102.0), direction="lower", n_resamples=200)
    assert c.effect == 51.0 and c.verdict == "contradicted"


def test_verdict_three_ways_and_boundary():
    assert verdict(0.5, 0.1, "higher") == "reproduced"
    assert verdict(-0.5, 0.1, "higher") == "contradicted"
    assert verdict(0.05, 0.1, "higher") == "inconclusive"
    assert verdict(-0.5, 0.1, "lower") == "reproduced"
    assert verdict(0.5, 0.1, -1) == "contradicted"
    assert verdict(0.1, 0.1, 1) == "inconclusive"  # exactly at the margin is not beyond it
    assert verdict(1e9, math.inf, 1) == "inconclusive"


def test_combine():
    assert combine(["reproduced", "reproduced"]) == "reproduced"
    assert combine(["reproduced", "inconclusive"]) == "inconclusive"
    assert combine(["reproduced", "contradicted", "inconclusive"]) == "contradicted"
    assert combine(["reproduced", "reproduced", "inconclusive"], require="majority") == "reproduced"
    assert combine(["reproduced", "contradicted", "inconclusive"], require="majority") == "inconclusive"
    assert combine(["reproduced", "contradicted"], require="majority") == "contradicted"
    assert combine(["contradicted", "contradicted"], require="unanimous") == "contradicted"
    assert combine(["contradicted", "inconclusive"], require="unanimous") == "inconclusive"  # "all" says contradicted
    assert combine(["reproduced", "reproduced"], require="unanimous") == "reproduced"
    assert combine([paired([1.9, 2.0, 2.1], [0.0, 0.0, 0.0], 1)]) == "reproduced"
    assert decided(True) == "reproduced" and decided(np.bool_(False)) == "contradicted"


def test_text_reports_interval_and_detectable_effect():
    c = paired([0.1, -0.1, 0.2], [0.0, 0.0, 0.0], "higher")
    assert c.verdict == "inconclusive"
    assert c.text().startswith("+0.067 [") and "n=3" in c.text() and f"detectable |effect| > {c.margin:.3f}" in c.text()
    assert "detectable" not in paired([1.8, 2.0, 2.2], 0.0, 1).text()
    assert isinstance(c, Comparison) and c.as_dict()["verdict"] == "inconclusive"


@pytest.mark.parametrize(
    "call, error, message",
    [
        (lambda: paired([1.0, 2.0], [1.0], 1), ValueError, "a and b must have one value per unit each, got lengths 2 and 1"),
        (lambda: paired([1.0, float("nan")], [1.0, 2.0], 1), ValueError, "a has 1 NaN or infinite"),
        (lambda: paired([], [], 1), ValueError, "a is empty"),
        (lambda: paired([1.0], [1.0], 0), ValueError, "direction must be \\+1, -1, 'higher' or 'lower', got 0"),
        (lambda: paired([1.0], [1.0], "up"), ValueError, "direction must be .* got 'up'"),
        (lambda: paired([1.0], [1.0], True), ValueError, "direction must be"),
        (lambda: paired([1.0], [1.0], 1, z=0), ValueError, "z must be a finite positive number"),
        (lambda: two_rates(3, 0, 1, 10, 1), ValueError, "trials_a must be > 0, got 0"),
        (lambda: two_rates(3, 10, 11, 10, 1), ValueError, "successes_b must lie in \\[0, trials_b\\]"),
        (lambda: two_rates(float("nan"), 10, 1, 10, 1), ValueError, "successes_a must be finite"),
        (lambda: rate(3, 10, 1.5, 1), ValueError, "reference must be a rate in \\[0, 1\\]"),
        (lambda: rate(3, -1, 0.5, 1), ValueError, "trials must be > 0"),
        (lambda: bootstrap(np.mean, [1.0, 2.0], [1.0], direction=1), ValueError, "same number of units, got lengths \\[2, 1\\]"),
        (lambda: bootstrap(np.mean, direction=1), ValueError, "samples: need at least one array"),
        (lambda: bootstrap(np.mean, [1.0, np.nan], direction=1), ValueError, "samples\\[0\\] has NaN"),
        (lambda: bootstrap(np.mean, [1.0, 2.0], direction=1, n_resamples=1), ValueError, "n_resamples must be an integer >= 2"),
        (lambda: verdict(float("nan"), 0.1, 1), ValueError, "effect must be finite"),
        (lambda: verdict(0.1, -1.0, 1), ValueError, "margin must be a number >= 0"),
        (lambda: combine([]), ValueError, "verdicts is empty"),
        (lambda: combine(["yes"]), ValueError, "verdicts must be among"),
        (lambda: combine(["reproduced"], require="any"), ValueError, "require must be 'all', 'majority' or 'unanimous'"),
        (lambda: decided(1), TypeError, "holds must be a boolean"),
    ],
)
def test_errors_name_the_argument(call, error, message):
    with pytest.raises(error, match=message):
        call()


def test_best_of_needs_a_margin_against_every_row():
    rows = {"ours": [0.80, 0.82, 0.84, 0.86], "close": [0.79, 0.83, 0.82, 0.87], "far": [0.5, 0.52, 0.51, 0.55]}
    parts = best_of(rows, "ours", "higher")
    assert set(parts) == {"vs close", "vs far"}
    assert parts["vs far"].verdict == "reproduced" and parts["vs close"].verdict == "inconclusive"
    # the largest mean alone is not enough
    assert combine(list(parts.values())) == "inconclusive"
    assert combine(list(best_of(rows, "far", "higher").values())) == "contradicted"
    with pytest.raises(ValueError, match="best must be one of the rows"):
        best_of(rows, "theirs", "higher")
    with pytest.raises(ValueError, match="need at least one row besides"):
        best_of({"ours": [1.0, 2.0]}, "ours", "higher")


def test_non_inferior_reads_the_interval_against_the_tolerance():
    base = np.array([0.60, 0.62, 0.58, 0.61, 0.63, 0.59])
    same = non_inferior(paired(base - 0.005 + [0.002, -0.002, 0.001, -0.001, 0.0, 0.0], base, "higher"), 0.05)
    assert same.verdict == "reproduced" and same.method == "paired+non-inferior"
    worse = non_inferior(paired(base - 0.2 + [0.002, -0.002, 0.001, -0.001, 0.0, 0.0], base, "higher"), 0.05)
    assert worse.verdict == "contradicted"
    noisy = non_inferior(paired(base + [0.3, -0.3, 0.2, -0.2, 0.1, -0.1], base, "higher"), 0.05)
    assert noisy.verdict == "inconclusive"
    # "lower is better" reads the interval the other way
    assert non_inferior(paired(base + 0.005, base, "lower"), 0.05).verdict == "reproduced"
    with pytest.raises(ValueError, match="tolerance must be >= 0"):
        non_inferior(paired(base, base, "higher"), -0.1)


def test_units_for_a_paired_comparison_lets_the_t_quantile_fall_with_the_units():
    diffs = np.array([0.1, -0.1, 0.2, 0.0])
    c = paired(diffs, 0.0, "higher")
    assert c.units_for(c.margin) == 4

    def brute_force(effect):  # the smallest m with t_{0.975, m-1} s / sqrt(m) <= effect, s the sample std of the differences
        s = diffs.std(ddof=1)
        return next(m for m in range(4, 100_000) if sps.t.ppf(0.975, m - 1) * s / np.sqrt(m) <= effect)

    for effect in (c.margin / 2, c.margin / 5, 0.01, 0.5):
        assert c.units_for(effect) == brute_force(effect)
    # half the margin: 9 units (t_8 = 2.31), not the 16 that keeping t_3 = 3.18 would give
    assert c.units_for(c.margin / 2) == 9
    assert paired([1.0], 0.0, "higher").units_for(0.5) is None and c.units_for(0.0) is None
    # a non-inferiority test keeps the paired interval, so the same count
    assert non_inferior(c, 0.05).units_for(c.margin / 2) == 9


def test_units_for_a_rate_scales_with_the_square_of_margin_over_effect():
    c = two_rates(6, 16, 12, 16, "lower")
    assert c.units_for(c.margin) == 32 and c.units_for(c.margin / 2) == 128
