"""Intervals and tests, each checked against an independent computation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats
from statsmodels.stats.contingency_tables import Table
from statsmodels.stats.proportion import proportion_confint

from vag.cohort import (
    age_group_labels,
    assign_age_groups,
    check_age_bins,
    chi_square_test,
    cochran_armitage_test,
    exact_test,
    wilson_interval,
)
from vag.errors import ParameterError

# ---------------------------------------------------------------- Wilson interval


@pytest.mark.parametrize(("k", "n"), [(0, 1), (0, 7), (3, 7), (7, 7), (12, 40), (1, 100)])
@pytest.mark.parametrize("level", [0.90, 0.95, 0.99])
def test_wilson_matches_statsmodels(k, n, level):
    lo, hi = wilson_interval(k, n, confidence_level=level)
    ref = proportion_confint(k, n, alpha=1 - level, method="wilson")
    assert lo == pytest.approx(ref[0], abs=1e-12) and hi == pytest.approx(ref[1], abs=1e-12)
    assert 0 <= lo <= k / n <= hi <= 1


def test_wilson_by_hand():
    # k = 3, n = 10, z = 1.959964: centre (0.3 + z^2/20) / (1 + z^2/10) = 0.38146...
    z = 1.959963984540054
    centre = (0.3 + z * z / 20) / (1 + z * z / 10)
    half = z / (1 + z * z / 10) * math.sqrt(0.3 * 0.7 / 10 + z * z / 400)
    assert wilson_interval(3, 10) == pytest.approx((centre - half, centre + half), abs=1e-12)
    assert wilson_interval(3, 10) == pytest.approx((0.1078, 0.6032), abs=1e-4)


def test_wilson_empty_group_is_nan_and_errors():
    assert all(math.isnan(v) for v in wilson_interval(0, 0))
    with pytest.raises(ParameterError, match=r"n_positive \(4\) exceeds n_total \(3\)"):
        wilson_interval(4, 3)
    with pytest.raises(ParameterError, match="n_total must be a whole number >= 0, is -1"):
        wilson_interval(0, -1)
    with pytest.raises(ParameterError, match=r"n_positive must be a whole number >= 0, is 1\.5"):
        wilson_interval(1.5, 3)
    with pytest.raises(ParameterError, match=r"confidence_level must be in \(0, 1\), is 1"):
        wilson_interval(1, 3, confidence_level=1)


# ---------------------------------------------------------------- age groups


def test_default_labels_and_assignment():
    edges = [20, 30, 40, 50, 60, 70, 90]
    assert age_group_labels(edges) == ["20-29", "30-39", "40-49", "50-59", "60-69", "70-90"]
    ages = np.array([20, 29.99, 30, 69.5, 70, 90, 19.99, 90.01, np.nan])
    assert assign_age_groups(ages, age_bins=edges).tolist() == [0, 0, 1, 4, 5, 5, -1, -1, -1]
    assert age_group_labels([18.5, 40, 65.5]) == ["18.5-40", "40-65.5"]
    assert assign_age_groups(np.zeros(0), age_bins=edges).tolist() == []


@pytest.mark.parametrize(("bins", "message"), [
    ([20], "age_bins needs two or more edges, got 1"),
    ([30, 20], r"age_bins must increase strictly, got \[30.0, 20.0\]"),
    ([20, 20, 30], "age_bins must increase strictly"),
    ([-5, 20], r"age_bins must be finite ages >= 0, got \[-5.0, 20.0\]"),
    ([20, float("inf")], "age_bins must be finite ages >= 0"),
    (["x", 3], "age_bins must be numbers"),
])
def test_age_bins_errors(bins, message):
    with pytest.raises(ParameterError, match=message):
        check_age_bins(bins)


# ---------------------------------------------------------------- chi-square


def test_chi_square_by_hand():
    k, n = np.array([8, 5, 2]), np.array([10, 10, 10])
    # E(crepitus) = 15/30 x 10 = 5 per group; X^2 = sum (O - E)^2 / E over both rows.
    hand = 2 * ((8 - 5) ** 2 + 0 + (2 - 5) ** 2) / 5
    res = chi_square_test(k, n)
    assert res.statistic == pytest.approx(hand) and res.dof == 2
    assert res.p_value == pytest.approx(math.exp(-hand / 2))  # chi2 sf with 2 dof
    assert res.min_expected == 5 and res.n_groups == 3


def test_chi_square_drops_empty_groups():
    a = chi_square_test([8, 0, 5, 2], [10, 0, 10, 10])
    b = chi_square_test([8, 5, 2], [10, 10, 10])
    assert a == b


@pytest.mark.parametrize(("k", "n", "reason"), [
    ([], [], "fewer than two age groups have subjects"),
    ([3, 0], [5, 0], "fewer than two age groups have subjects"),
    ([0, 0], [4, 5], "no subject has crepitus"),
    ([4, 5], [4, 5], "every subject has crepitus"),
])
def test_tests_say_why_not_computed(k, n, reason):
    assert chi_square_test(k, n) == reason
    assert exact_test(k, n) == reason
    assert cochran_armitage_test(k, n, scores=np.arange(len(k))) == reason


def test_count_errors():
    with pytest.raises(ParameterError, match="n_positive has 2 groups but n_total has 3"):
        chi_square_test([1, 2], [3, 3, 3])
    with pytest.raises(ParameterError, match="counts must be whole numbers with 0 <= n_positive"):
        exact_test([4, 1], [3, 3])
    with pytest.raises(ParameterError, match="scores has 2 values for 3 groups"):
        cochran_armitage_test([1, 2, 1], [3, 3, 3], scores=[1, 2])


# ---------------------------------------------------------------- exact test


def _brute_force_p(k, n):
    """Freeman-Halton by listing every table with math.comb (independent of the code)."""
    big_k = sum(k)
    weight = [math.prod(math.comb(nj, xj) for nj, xj in zip(n, x, strict=True))
              for x in itertools.product(*(range(nj + 1) for nj in n)) if sum(x) == big_k]
    observed = math.prod(math.comb(nj, kj) for nj, kj in zip(n, k, strict=True))
    return sum(w for w in weight if w <= observed * (1 + 1e-7)) / math.comb(sum(n), big_k)


@pytest.mark.parametrize(("k", "n"), [
    ([3, 4, 2, 1, 0, 1], [5, 7, 7, 7, 7, 5]),
    ([5, 1, 0], [6, 5, 4]),
    ([2, 2, 2], [4, 4, 4]),  # the observed table is the most probable: p = 1
    ([1, 3, 4, 2], [3, 5, 6, 8]),
])
def test_freeman_halton_equals_brute_force(k, n):
    res = exact_test(k, n)
    assert res.method == "freeman-halton" and res.n_groups == len(k)
    assert res.p_value == pytest.approx(_brute_force_p(k, n), rel=1e-9)


def test_two_groups_is_fishers_test():
    res = exact_test([6, 1], [8, 5])
    ref = stats.fisher_exact([[6, 2], [1, 4]])
    assert res.method == "fisher" and res.p_value == pytest.approx(ref.pvalue)
    assert res.p_value == pytest.approx(0.10256410256410257)  # scipy's documented example
    assert res.odds_ratio == pytest.approx(12.0) and res.n_tables == 6


def test_monte_carlo_when_too_many_tables():
    k, n = [3, 4, 2, 1, 0, 1], [5, 7, 7, 7, 7, 5]
    mc = exact_test(k, n, max_tables=100, n_resamples=20000, seed=1)
    assert mc.method == "monte-carlo" and mc.n_resamples == 20000
    assert mc.p_value == pytest.approx(_brute_force_p(k, n), abs=0.01)  # ~4 SE
    assert exact_test(k, n, max_tables=100, n_resamples=20000, seed=1) == mc  # seeded


# ---------------------------------------------------------------- Cochran-Armitage


def test_trend_reproduces_r_prop_trend_test():
    # R: prop.trend.test(c(83, 90, 129, 70), c(86, 93, 136, 82)) gives
    # X-squared = 8.2249, df = 1, p-value = 0.004132 (R's documented example).
    res = cochran_armitage_test([83, 90, 129, 70], [86, 93, 136, 82])
    assert res.statistic == pytest.approx(8.2249, abs=5e-5)
    assert res.p_value == pytest.approx(0.004132, abs=5e-7)
    assert res.z < 0 and res.p_decreasing == pytest.approx(res.p_value / 2)


def test_trend_by_hand():
    k, n, t = np.array([9, 6, 3]), np.array([10, 10, 10]), np.array([25.0, 35.0, 45.0])
    p = 18 / 30
    trend = 25 * (9 - 6) + 35 * (6 - 6) + 45 * (3 - 6)  # sum t (k - n p) = -60
    var = p * (1 - p) * (10 * (25**2 + 35**2 + 45**2) - (10 * 105) ** 2 / 30)  # 0.24 x 2000
    res = cochran_armitage_test(k, n, scores=t)
    assert res.z == pytest.approx(trend / math.sqrt(var)) and res.z == pytest.approx(-60 / 480**0.5)
    assert res.p_value == pytest.approx(2 * stats.norm.cdf(-60 / 480**0.5))


@pytest.mark.parametrize(("k", "n"), [([9, 6, 3], [10, 10, 10]),
                                      ([5, 4, 4, 1, 1], [6, 8, 9, 7, 5])])
def test_trend_against_statsmodels_linear_by_linear(k, n):
    k, n = np.array(k), np.array(n)
    scores = np.arange(len(k), dtype=float) * 10 + 25
    table = Table(np.vstack([k, n - k]).T)  # groups as rows, outcome as columns
    ref = table.test_ordinal_association(row_scores=scores, col_scores=np.array([1.0, 0.0]))
    res = cochran_armitage_test(k, n, scores=scores)
    big_n = n.sum()
    # Mantel's statistic uses the hypergeometric variance: z_MH^2 = (N - 1) / N x z_CA^2.
    assert ref.zscore**2 == pytest.approx(res.z**2 * (big_n - 1) / big_n, rel=1e-10)
    assert np.sign(ref.zscore) == np.sign(res.z)


def test_trend_is_unchanged_by_linear_scores_and_needs_distinct_scores():
    a = cochran_armitage_test([9, 6, 3], [10, 12, 10], scores=[25, 35, 45])
    b = cochran_armitage_test([9, 6, 3], [10, 12, 10])
    assert a.z == pytest.approx(b.z) and a.p_value == pytest.approx(b.p_value)
    assert cochran_armitage_test([9, 6, 3], [10, 12, 10], scores=[1, 1, 1]) == \
        "every non-empty group has the same score"


def test_a_large_cohort_falls_back_to_monte_carlo_without_building_the_tables():
    """720 subjects in 6 groups: ~10^9 tables. Counting them must not expand them all.

    (The first version expanded every surviving partial table by all n_j + 1 counts
    before pruning: about 6.5 GB here.) numpy's allocations are traced by tracemalloc.
    """
    import tracemalloc

    tracemalloc.start()
    try:
        result = exact_test(np.array([100, 80, 60, 40, 20, 10]), np.full(6, 120),
                            n_resamples=2000)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert result.method == "monte-carlo" and result.n_resamples == 2000
    assert peak < 200e6, f"{peak / 1e6:.0f} MB"


def test_p_values_are_printed_with_their_relation():
    from vag.cohort.association import format_p_value, p_text

    assert [p_text(p) for p in (0.5, 0.0123, 0.0034, 0.00012, 0.00001)] == \
        ["p = 0.500", "p = 0.012", "p = 0.0034", "p = 0.0001", "p < 0.0001"]
    assert format_p_value(0.00001) == "< 0.0001"  # for a table column headed "p"
