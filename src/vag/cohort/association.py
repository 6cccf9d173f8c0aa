"""Tests of association between crepitus and age group (a 2 x g table).

The table has one column per age group: ``n_positive[j]`` subjects with crepitus out of
``n_total[j]``. Empty groups carry no information and are left out of every test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special, stats

from vag.errors import ParameterError

#: Relative tolerance when comparing table probabilities in the exact test (as R does),
#: so that tables as probable as the observed one are not lost to rounding.
_REL_TOL = 1e-7


@dataclass(frozen=True)
class ChiSquareTest:
    """Pearson's chi-square test of independence (no continuity correction)."""

    statistic: float
    dof: int
    p_value: float
    min_expected: float
    n_groups: int


@dataclass(frozen=True)
class ExactTest:
    """Fisher's exact test (2 groups) or its Freeman-Halton extension (2 x g).

    ``method`` is ``"fisher"`` (2 x 2, with the sample odds ratio), ``"freeman-halton"``
    (every table with the observed margins enumerated) or ``"monte-carlo"`` (too many
    tables to enumerate: ``n_resamples`` random tables with those margins, seeded).
    """

    p_value: float
    method: str
    n_groups: int
    odds_ratio: float | None = None
    n_tables: int | None = None
    n_resamples: int | None = None


@dataclass(frozen=True)
class TrendTest:
    """Cochran-Armitage test for a linear trend of prevalence across ordered groups.

    ``z`` < 0 means prevalence falls with the score (age); ``p_decreasing`` is the
    one-sided p-value for that alternative, ``p_value`` the two-sided one.
    """

    z: float
    statistic: float
    p_value: float
    p_decreasing: float
    scores: tuple[float, ...]
    n_groups: int


def format_p_value(p_value: float) -> str:
    """A p-value as printed by ``vag cohort`` and its report: 4 decimals below 0.01."""
    if p_value < 1e-4:
        return "< 0.0001"
    return f"{p_value:.4f}" if p_value < 0.01 else f"{p_value:.3f}"


def p_text(p_value: float) -> str:
    """``p = 0.012``, or ``p < 0.0001`` (`format_p_value` with its relation)."""
    text = format_p_value(p_value)
    return f"p {text}" if text.startswith("<") else f"p = {text}"


def _check_counts(n_positive: np.ndarray, n_total: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    k = np.asarray(n_positive, dtype=float).reshape(-1)
    n = np.asarray(n_total, dtype=float).reshape(-1)
    if k.shape != n.shape:
        raise ParameterError(f"n_positive has {k.size} groups but n_total has {n.size}")
    if np.any(k < 0) or np.any(k != np.round(k)) or np.any(n != np.round(n)) or np.any(k > n):
        raise ParameterError("counts must be whole numbers with 0 <= n_positive <= n_total")
    return k.astype(np.int64), n.astype(np.int64)


def _informative(k: np.ndarray, n: np.ndarray) -> str | None:
    """Why a 2 x g test cannot be computed, or None when it can."""
    if np.count_nonzero(n) < 2:
        return "fewer than two age groups have subjects"
    if k.sum() == 0:
        return "no subject has crepitus"
    if k.sum() == n.sum():
        return "every subject has crepitus"
    return None


def chi_square_test(n_positive: np.ndarray, n_total: np.ndarray) -> ChiSquareTest | str:
    """Pearson's chi-square test of independence of crepitus and age group.

    :math:`X^2 = \\sum (O - E)^2 / E` over the 2 x g table of non-empty groups, with
    :math:`E = \\text{row total} \\times \\text{column total} / N` and g - 1 degrees of
    freedom (``scipy.stats.chi2_contingency`` with ``correction=False``).

    Parameters
    ----------
    n_positive, n_total : np.ndarray [shape=(g,)]
        Subjects with crepitus and subjects, per group.

    Returns
    -------
    ChiSquareTest or str
        The test, or the reason it cannot be computed.
    """
    k, n = _check_counts(n_positive, n_total)
    reason = _informative(k, n)
    if reason:
        return reason
    keep = n > 0
    table = np.vstack([k[keep], n[keep] - k[keep]])
    res = stats.chi2_contingency(table, correction=False)
    return ChiSquareTest(statistic=float(res.statistic), dof=int(res.dof),
                         p_value=float(res.pvalue), min_expected=float(res.expected_freq.min()),
                         n_groups=int(keep.sum()))


def _log_weights(n: np.ndarray, total_positive: int, max_tables: int) -> np.ndarray | None:
    """log prod_j C(n_j, x_j) of every 2 x g table with column totals n and row total K.

    None when there are more than `max_tables` tables. Group by group, each partial table
    is extended only by the counts x_j that still lead to a full table (the sum stays
    within K and the groups left can make up the rest), so every array is as long as
    the partial tables that survive, never more than `max_tables` (their number is known
    before any is built).
    """
    remaining = np.concatenate([np.cumsum(n[::-1])[::-1][1:], [0]])
    sums = np.zeros(1, dtype=np.int64)
    logw = np.zeros(1)
    for nj, rest in zip(n, remaining, strict=True):
        lo = np.maximum(0, total_positive - rest - sums)
        hi = np.minimum(nj, total_positive - sums)
        counts = np.maximum(hi - lo + 1, 0)
        size = int(counts.sum())
        if size > max_tables:
            return None
        parent = np.repeat(np.arange(sums.size), counts)
        x = lo[parent] + (np.arange(size) - np.repeat(np.cumsum(counts) - counts, counts))
        sums = sums[parent] + x
        logw = logw[parent] + _log_comb(int(nj), x)
    return logw


def _log_comb(n: int | np.ndarray, x: np.ndarray) -> np.ndarray:
    return special.gammaln(n + 1) - special.gammaln(x + 1) - special.gammaln(n - x + 1)


def exact_test(
    n_positive: np.ndarray,
    n_total: np.ndarray,
    *,
    max_tables: int = 2_000_000,
    n_resamples: int = 100_000,
    seed: int = 0,
) -> ExactTest | str:
    """Fisher's exact test of independence, for 2 or more groups.

    Conditional on the margins, the crepitus counts follow the multivariate
    hypergeometric law :math:`P(x) = \\prod_j \\binom{n_j}{x_j} / \\binom{N}{K}`. The
    p-value is the total probability of the tables no more probable than the observed
    one (Freeman and Halton 1951; for two groups this is Fisher's two-sided test and
    equals ``scipy.stats.fisher_exact``).

    Parameters
    ----------
    n_positive, n_total : np.ndarray [shape=(g,)]
        Subjects with crepitus and subjects, per group.
    max_tables : int
        Enumerate every table up to this many; beyond it, estimate by Monte Carlo.
    n_resamples : int
        Random tables of the Monte Carlo estimate.
    seed : int
        Seed of the Monte Carlo estimate (results are reproducible).

    Returns
    -------
    ExactTest or str
        The test, or the reason it cannot be computed.
    """
    k, n = _check_counts(n_positive, n_total)
    reason = _informative(k, n)
    if reason:
        return reason
    keep = n > 0
    k, n = k[keep], n[keep]
    groups = int(k.size)
    if groups == 2:
        table = np.array([[k[0], n[0] - k[0]], [k[1], n[1] - k[1]]])
        res = stats.fisher_exact(table)
        support = min(k.sum(), n[0]) - max(0, k.sum() - n[1]) + 1
        return ExactTest(p_value=float(res.pvalue), method="fisher", n_groups=2,
                         odds_ratio=float(res.statistic), n_tables=int(support))
    enumerated = _log_weights(n, int(k.sum()), max_tables)
    if enumerated is None:
        table = np.vstack([k, n - k])
        method = stats.MonteCarloMethod(n_resamples=n_resamples,
                                        rng=np.random.default_rng(seed))
        res = stats.fisher_exact(table, method=method)
        return ExactTest(p_value=float(res.pvalue), method="monte-carlo", n_groups=groups,
                         n_resamples=n_resamples)
    logw = enumerated
    observed = float(np.sum(_log_comb(n, k)))
    log_norm = special.gammaln(n.sum() + 1) - special.gammaln(k.sum() + 1) - \
        special.gammaln(n.sum() - k.sum() + 1)
    extreme = logw <= observed + math.log1p(_REL_TOL)
    p = float(np.exp(special.logsumexp(logw[extreme]) - log_norm))
    return ExactTest(p_value=min(p, 1.0), method="freeman-halton", n_groups=groups,
                     n_tables=int(logw.size))


def cochran_armitage_test(
    n_positive: np.ndarray, n_total: np.ndarray, *, scores: np.ndarray | None = None
) -> TrendTest | str:
    """Cochran-Armitage test for trend in proportions.

    With group scores :math:`t_j` (ages), :math:`\\bar p = K/N`,

    .. math::

        T = \\sum_j t_j (k_j - n_j \\bar p), \\quad
        \\operatorname{Var} T = \\bar p (1 - \\bar p)
            \\Big[\\sum_j n_j t_j^2 - \\big(\\sum_j n_j t_j\\big)^2 / N\\Big],
        \\quad z = T / \\sqrt{\\operatorname{Var} T}

    (Cochran 1954, Armitage 1955; z squared is R's ``prop.trend.test`` statistic and
    N/(N - 1) times the Mantel linear-by-linear statistic of statsmodels'
    ``Table.test_ordinal_association``). The test is unchanged by a linear change of
    scores.

    Parameters
    ----------
    n_positive, n_total : np.ndarray [shape=(g,)]
        Subjects with crepitus and subjects, per ordered group.
    scores : np.ndarray [shape=(g,)], optional
        Score of each group (e.g. mid-age in years); default 0, 1, ..., g-1.

    Returns
    -------
    TrendTest or str
        The test, or the reason it cannot be computed.
    """
    k, n = _check_counts(n_positive, n_total)
    t = np.arange(k.size, dtype=float) if scores is None else \
        np.asarray(scores, dtype=float).reshape(-1)
    if t.shape != k.shape:
        raise ParameterError(f"scores has {t.size} values for {k.size} groups")
    if not np.all(np.isfinite(t)):
        raise ParameterError("scores must be finite")
    reason = _informative(k, n)
    if reason:
        return reason
    keep = n > 0
    k, n, t = k[keep].astype(float), n[keep].astype(float), t[keep]
    if np.ptp(t) == 0:
        return "every non-empty group has the same score"
    big_n = n.sum()
    p_bar = k.sum() / big_n
    trend = float(np.sum(t * (k - n * p_bar)))
    var = p_bar * (1 - p_bar) * (np.sum(n * t * t) - np.sum(n * t) ** 2 / big_n)
    z = trend / math.sqrt(var)
    return TrendTest(z=z, statistic=z * z, p_value=float(2 * stats.norm.sf(abs(z))),
                     p_decreasing=float(stats.norm.cdf(z)), scores=tuple(float(s) for s in t),
                     n_groups=int(k.size))
